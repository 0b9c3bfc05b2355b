"""railbench: vertical vehicle-track coupled dynamics with single and double Timoshenko rails."""

__version__ = "0.1.0"


def open(path):  # noqa: A001 - the API name the docs use: workbench.open(path)
    """Any railbench result file (simulate, study, receptance, with or without /comparison) as an
    ``xarray.DataTree``, after the schema check (RailbenchInputError naming the file and the
    broken objects otherwise). Every variable has named dimensions and a ``units`` attribute."""
    import xarray as xr

    from .schema.check import require_valid
    tree = xr.open_datatree(require_valid(path), engine="h5netcdf")
    tree.attrs["railbench_path"] = str(path)        # what workbench.compare reads a tree's file by
    return tree


_API = ("simulate", "run_study", "compare", "receptance")


def __getattr__(name):
    """workbench.simulate / run_study / compare / receptance (workbench.api), imported on first use
    so that ``import workbench`` stays light."""
    if name in _API:
        from . import api
        return getattr(api, name)
    raise AttributeError(f"module 'workbench' has no attribute {name!r}")
