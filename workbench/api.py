"""Python API (docs/api.md): run, open and compare railbench results in-process, as xarray objects.

    import workbench
    tree = workbench.simulate("data/configs/seed_harmonic_single.toml")      # xarray.DataTree
    table = workbench.compare(tree)                                           # xarray.Dataset
    study = workbench.run_study("paper-harmonic", size="quick")               # xarray.DataTree
    rec = workbench.receptance("data/configs/seed_harmonic_single.toml")      # xarray.Dataset

Every variable carries its unit in ``attrs["units"]``. The trees are the HDF5 files the command
line writes, opened with ``xarray.open_datatree(engine="h5netcdf")`` (docs/hdf5_schema.md); the
path of the file behind a tree is ``tree.attrs["railbench_path"]``.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .errors import RailbenchInputError

_TMP: list[Path] = []


def _scratch() -> Path:
    """A folder for result files of API calls that name no output (removed at exit)."""
    if not _TMP:
        d = Path(tempfile.mkdtemp(prefix="railbench-"))
        _TMP.append(d)
        atexit.register(shutil.rmtree, d, True)
    return _TMP[0]


def _tree(path: Path):
    from . import open as open_tree
    tree = open_tree(path)
    tree.attrs["railbench_path"] = str(path)
    return tree


def simulate(config, out: str | Path | None = None, *, arch: str = "cpu", workers: int = 1,
             overwrite: bool = False, allow_large: bool = False):
    """Run every variant of a configuration (a TOML path, or a list of RunConfig) as one batch
    and return the result as an ``xarray.DataTree``. ``out``: where to keep the HDF5 file (default
    a scratch file removed when Python exits). Same checks and errors as ``railbench simulate``."""
    from .inputs.config import dumps_toml, load_config
    from .engine.runner import prepare, run_batch
    from .schema.files import check_target
    from .schema.store import write_result
    if isinstance(config, (str, Path)):
        variants, doc = load_config(config)
    elif isinstance(config, list) and config:
        variants, doc = _config_of_variants(config)
    else:
        raise RailbenchInputError("config", config, "must be a configuration file (path) or a list of RunConfig")
    path = Path(out) if out is not None else _scratch() / f"simulate-{len(list(_scratch().iterdir()))}.h5"
    check_target(path, overwrite)
    result = run_batch(prepare(variants, allow_large=allow_large), arch=arch, workers=workers)
    write_result(result, path, doc, dumps_toml(doc), overwrite=overwrite)
    return _tree(path)


def _diff_paths(a: dict, b: dict, prefix: str) -> dict | None:
    """Dotted paths -> values of ``b`` where it differs from ``a`` (plain dicts of to_dict); None
    where a difference is a whole table present on one side only (not a ``set`` override)."""
    out: dict = {}
    for k in sorted(set(a) | set(b)):
        va, vb = a.get(k), b.get(k)
        if va == vb:
            continue
        if isinstance(va, dict) and isinstance(vb, dict):
            sub = _diff_paths(va, vb, f"{prefix}.{k}")
            if sub is None:
                return None
            out.update(sub)
        elif isinstance(va, dict) or isinstance(vb, dict) or vb is None:
            return None
        else:
            out[f"{prefix}.{k}"] = vb
    return out


def _config_of_variants(config: list) -> tuple[list, dict]:
    """A list of RunConfig -> (variants, input document) checked as a configuration file is: the
    document is the first variant's sections plus one [[variants]] entry per variant (its label
    and the fields where it differs), read back by the configuration loader (every field's range,
    labels, the rail's consistency), and must give back the same variants. Variants that differ
    by whole tables are checked section by section instead (the document then lists them)."""
    from .inputs.config import check_label, dumps_toml, load_config_text
    from .inputs.params import SECTION_TYPES, RunConfig, build, to_dict
    for i, v in enumerate(config):
        if not isinstance(v, RunConfig):
            raise RailbenchInputError(f"config[{i}]", type(v).__name__, "must be a RunConfig")
        check_label(v.label, f"config[{i}].label")
    labels = [v.label for v in config]
    dup = next((lb for lb in labels if labels.count(lb) > 1), None)
    if dup is not None:
        raise RailbenchInputError("variants.label", dup, "labels must be unique")
    base = {s: to_dict(getattr(config[0], s)) for s in SECTION_TYPES}
    sets = [_diff_paths(base, {s: to_dict(getattr(v, s)) for s in SECTION_TYPES}, "") for v in config]
    if all(d is not None for d in sets):
        doc = {**base, "variants": [{"label": v.label, **({"set": {k[1:]: val for k, val in d.items()}} if d else {})}
                                    for v, d in zip(config, sets)]}
        variants, _ = load_config_text(dumps_toml(doc))
        if variants == list(config):
            return variants, doc
    for i, v in enumerate(config):             # not expressible as overrides: each section checked
        for s, cls in SECTION_TYPES.items():
            build(cls, to_dict(getattr(v, s)), f"config[{i}].{s}")
    return list(config), {"variants": [{"label": v.label, **{s: to_dict(getattr(v, s)) for s in SECTION_TYPES}}
                                       for v in config]}


def run_study(name_or_path, size: str = "quick", out: str | Path = "results", *, workers: int = 0,
              overwrite: bool = False, allow_large: bool = False):
    """Run (or resume) a study and return its file as an ``xarray.DataTree`` (``size``: 'quick'
    for the reduced [size.quick] or 'full')."""
    from .studies.study import load_study
    from .studies.study_run import run_study as _run
    res = _run(load_study(name_or_path, size), out, workers=workers, overwrite=overwrite, allow_large=allow_large)
    return _tree(res.path)


def _path_of(source) -> Path:
    if isinstance(source, (str, Path)):
        return Path(source)
    p = getattr(source, "attrs", {}).get("railbench_path")
    if p is None:
        raise RailbenchInputError("source", type(source).__name__, "must be a result file path or a tree returned "
                                  "by workbench.simulate / run_study / open")
    return Path(p)


def compare(source, baseline: str | None = None, output: str = "wheel_rail_force", wheel: int | None = None):
    """The model comparison of ``railbench compare`` as an ``xarray.Dataset``:

    * ``metric_value`` [variant, metric] time-domain metrics of the wheel (peak force, peak wheelset
      displacement, peak frame acceleration, force attenuation time), ``metric_change_percent``
      against each variant's baseline partner;
    * ``band_rms`` [variant, band] (0-200 Hz, 200-1000 Hz, pinned-pinned, the study's bands),
      ``band_difference_dB`` and ``band_change_percent`` against the baseline;
    * ``third_octave_level_dB`` and ``third_octave_difference_dB`` [variant, third_octave]
      (coordinate: nominal centre frequency, Hz).

    Units in ``attrs["units"]``; the baseline of every variant in the ``baseline`` coordinate."""
    from .analysis.compare import compare_file
    from .schema.results import load
    return compare_file(load(_path_of(source)), output, baseline, None if wheel is None else wheel - 1)


def receptance(config, models: str | list[str] = "all", fmin_Hz: float = 10.0, fmax_Hz: float = 2000.0,
               df_Hz: float = 5.0, bays: int = 120, points_per_decade: int = 0):
    """Point and transfer receptance of the track of a configuration's first variant for every
    rail model, as an ``xarray.Dataset`` (complex, m/N): ``point`` [model, drive, frequency] with
    drive = mid_span / above_sleeper, ``transfer`` [model, offset, frequency]; the detected
    resonances as variables over ``model`` (Hz). Same checks as ``railbench receptance``."""
    import xarray as xr

    from .inputs.config import load_config
    from .analysis.receptance import check_grid, frequency_grid, models_for, receptance_study, select_models
    check_grid(fmin_Hz, fmax_Hz, df_Hz, bays, ("fmin_Hz", "fmax_Hz", "df_Hz", "bays", "points_per_decade"),
               points_per_decade)
    variants, _ = load_config(config)
    cfg = variants[0]
    names = select_models(models, models_for(cfg.rail), "models")
    freqs = frequency_grid(fmin_Hz, fmax_Hz, df_Hz, points_per_decade)
    results, resonances, _, _ = receptance_study(cfg.rail, cfg.track, cfg.vehicle, names, freqs, bays,
                                                 residual=cfg.contact.residual_flexibility)
    r0 = results[0]
    data = {"point": (("model", "drive", "frequency"), np.stack([r.point_m_per_N for r in results]),
                      {"units": "m/N", "description": "rail head point receptance"}),
            "transfer": (("model", "offset", "frequency"), np.stack([r.transfer_m_per_N for r in results]),
                         {"units": "m/N", "description": "head transfer receptance from the mid-span drive"})}
    for key in resonances[0]:
        data[key] = (("model",), np.array([float(res[key]) for res in resonances]), {"units": "Hz"})
    return xr.Dataset(data, coords={"model": names, "drive": list(r0.drive_names),
                                    "frequency": ("frequency", freqs, {"units": "Hz"}),
                                    "offset": ("offset", r0.transfer_x_m, {"units": "m"})})
