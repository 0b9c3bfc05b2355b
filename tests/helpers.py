"""Shared test helpers: small configurations built from the bundled data files."""

from __future__ import annotations

from workbench.inputs.config import load_config_text

BASE = """
[run]
speed_km_per_h = {speed_kmh}
duration_s = {duration}
output_rate_Hz = {rate}
output_filter = "{filt}"
time_step_s = {dt}

[vehicle]
file = "data/vehicle/seed_table1.toml"

[track]
file = "data/track/zhai_ballasted.toml"

[rail]
file = "{rail_file}"
end_margin_m = {margin}
cutoff_frequency_Hz = {cutoff}

[contact]
tread = "worn"

[excitation]
kind = "{kind}"
wavelength_m = 0.1
depth_m = 0.2e-3
start_m = {start}
n_periods = {periods}
"""

RAIL_FILES = {
    "single": "data/rail/seed_table2_single.toml",
    "double": "data/rail/seed_table2_double.toml",
    "chn60": "data/rail/chn60_single.toml",
}


def config_text(rail: str = "single", speed_kmh: float = 300.0, duration: float = 0.01, rate: float = 20000.0,
                dt: float = 0.0, margin: float = 3.0, cutoff: float = 1500.0, kind: str = "harmonic",
                start: float = 0.3, periods: int = 2, extra: str = "", filt: str = "sample") -> str:
    """Tests default to instantaneous output samples (``filt``), which the NumPy twins reproduce."""
    return BASE.format(rail_file=RAIL_FILES.get(rail, rail), speed_kmh=speed_kmh, duration=duration, rate=rate,
                       dt=dt, margin=margin, cutoff=cutoff, kind=kind, start=start, periods=periods,
                       filt=filt) + extra


def configs(**kw):
    extra = kw.pop("extra", "")
    variants, _ = load_config_text(config_text(extra=extra, **kw))
    return variants


def track_static(cfg, L, ls, n_modes, x_load, P_N=1.0e5):
    """Track-only static solve (no vehicle) under a point load on layer 0, using the engine's
    assembled matrices (modes and static-correction shapes). Returns (model, x, load_row)."""
    import numpy as np

    from workbench.model.rail_modal import geometry
    from workbench.model.system import assemble_linear, build_variant_model

    g = geometry(L, ls, n_modes)
    m = build_variant_model(cfg, g, np.full(4, L / 2))
    _, K, _ = assemble_linear(m)
    free = m.free_mask()
    free[:10] = False
    phi = m.displacement_rows(0, np.array([x_load]))[0]
    phi[:10] = 0.0
    F = P_N * phi
    x = np.zeros(m.n_dof)
    x[free] = np.linalg.solve(K[np.ix_(free, free)], F[free])
    return m, x, phi


def rail_displacement(m, x, layer, x_m):
    """Displacement of a rail layer at positions x_m from the state x (modes and static-correction
    shapes; without the point load's own remaining residual c_rem)."""
    return m.displacement_rows(layer, x_m) @ x


def assert_netcdf_readable(path) -> None:
    """Oracle: the netCDF data model as xarray reads it (docs/hdf5_schema.md promises it):
    ``xarray.open_datatree(path, engine="h5netcdf")`` opens every group, no dimension is a
    ``phony_dim`` (every axis has a named scale), and every data variable carries its units."""
    import warnings

    import xarray as xr
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tree = xr.open_datatree(path, engine="h5netcdf")
    try:
        for node in tree.subtree:
            ds = node.to_dataset()
            phony = [d for d in ds.dims if str(d).startswith("phony_dim")]
            assert not phony, (node.path, phony)
            for name, var in ds.variables.items():
                assert "units" in var.attrs, (node.path, name)
    finally:
        tree.close()


def tiny_study_head(name: str, duration_s: float = 0.02, rate_Hz: float = 5000.0, cutoff_Hz: float = 300.0,
                    extra_set: str = "", double_extra: str = "") -> str:
    """[study], [set] and [axes.rail] (single and double Timoshenko rail of seed Table 2) of a tiny
    study file on the bundled seed configuration: ``duration_s`` of 300 km/h over one harmonic at
    0.3 m, output at ``rate_Hz``, modes to ``cutoff_Hz``, 3 m end margins. ``extra_set``: more
    [set] lines; ``double_extra``: more keys of the double level (', "path" = value')."""
    return f"""[study]
name = "{name}"
config = "data/configs/seed_harmonic_double.toml"
batch_size = 4
[set]
"run.duration_s" = {duration_s}
"run.output_rate_Hz" = {rate_Hz}
"rail.end_margin_m" = 3.0
"rail.cutoff_frequency_Hz" = {cutoff_Hz}
"excitation.start_m" = 0.3
{extra_set}[axes.rail]
single = {{ "rail.file" = "data/rail/seed_table2_single.toml", "rail.model" = "modal-timoshenko" }}
double = {{ "rail.file" = "data/rail/seed_table2_double.toml", "rail.model" = "modal-double-timoshenko"{double_extra} }}
"""


# the seed's harmonic claim (peak force double vs single, +9 %) as a tiny study's [[paper.claims]] entry
PEAK_FORCE_CLAIM = """[[paper.claims]]
claim = "Peak force"
metric = "peak_wheel_rail_force_N"
kind = "change"
model = "double"
baseline = "single"
paper = 9.0
"""
