"""HDF5 result files: the single source of truth for their layout (writer, reader, checker).

Layout (schema 1.0, documented in docs/hdf5_schema.md)::

    /                         attrs: schema_version, software_version, git_commit, created_utc,
                              input_toml, input_json, seeds_json, rail_model, web, arch, ...
    /time [T]                 s, dimension scale
    /variant [V]              variant labels, dimension scale
    /wheel [4]                wheel number 1..4 (1 = leading), dimension scale
    /vehicle_dof [10]         vehicle DOF names, dimension scale (attr units per DOF)
    /observation_point [2]    'mid_span', 'above_sleeper', dimension scale (attr x_m)
    /observation_sleeper [2]  sleeper indices, dimension scale
    /rail_layer [nL]          'rail' or 'head', 'foot', dimension scale
    /results/<name>           time histories [V, T, ...] and counters [V, 4], attrs units, dims
    /model/<name>             per-variant derived model data [V, ...] and batch scalars (attrs)
    /variant_table/<path>     one column per input field that differs between variants (units)
    /excitation/...           the sampled irregularity tables the kernel read

Every dataset carries a ``units`` attribute and a ``dims`` attribute naming its axes.
Files are written to a temporary name in the target folder and renamed (os.replace).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import subprocess
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from kernels import layout as LY

from . import __version__
from .errors import RailbenchInputError
from .params import field_unit, to_dict
from .rail_modal import pinned_pinned_estimate_Hz
from .vehicle import DOF_NAMES, DOF_UNITS

SCHEMA_VERSION = "1.0"

# name -> (dims, units, description); dims use the dimension-scale names above
RESULTS: dict[str, tuple[tuple[str, ...], str, str]] = {
    "wheel_rail_force": (("variant", "time", "wheel"), "N", "Hertz wheel-rail contact force"),
    "vehicle_displacement": (("variant", "time", "vehicle_dof"), "m|rad", "vehicle DOF displacement (units per DOF in /vehicle_dof)"),
    "vehicle_velocity": (("variant", "time", "vehicle_dof"), "m/s|rad/s", "vehicle DOF velocity"),
    "vehicle_acceleration": (("variant", "time", "vehicle_dof"), "m/s^2|rad/s^2", "vehicle DOF acceleration"),
    "rail_displacement_under_wheel": (("variant", "time", "wheel"), "m", "rail (head) displacement at the wheel position"),
    "rail_acceleration_under_wheel": (("variant", "time", "wheel"), "m/s^2", "rail (head) acceleration at the wheel position"),
    "head_foot_relative_displacement_under_wheel": (("variant", "time", "wheel"), "m", "rail head minus rail foot displacement at the wheel (0 for a single beam)"),
    "rail_displacement_at_observation": (("variant", "time", "rail_layer", "observation_point"), "m", "rail displacement at the observation points, per layer"),
    "rail_acceleration_at_observation": (("variant", "time", "rail_layer", "observation_point"), "m/s^2", "rail acceleration at the observation points, per layer"),
    "head_foot_relative_displacement_at_observation": (("variant", "time", "observation_point"), "m", "rail head minus rail foot at the observation points (0 for a single beam)"),
    "pad_force_at_observation_sleepers": (("variant", "time", "observation_sleeper"), "N", "rail pad force (compression positive)"),
    "contact_loss_steps": (("variant", "wheel"), "1", "time steps without wheel-rail contact"),
    "contact_loss_events": (("variant", "wheel"), "1", "number of separate losses of contact"),
}
MODEL: dict[str, tuple[tuple[str, ...], str, str]] = {
    "static_wheel_load": (("variant", "wheel"), "N", "static wheel load from the equilibrium solve"),
    "static_compression": (("variant", "wheel"), "m", "static Hertz compression delta"),
    "wheel_initial_position": (("variant", "wheel"), "m", "rail coordinate of each wheel at t = 0"),
    "speed": (("variant",), "m/s", "vehicle speed"),
    "stability_time_step_limit": (("variant",), "s", "stability limit of the time step"),
    "max_natural_frequency": (("variant",), "Hz", "highest natural frequency of the linearised system"),
    "pinned_pinned_estimate": (("variant",), "Hz", "first simply supported Timoshenko mode of one bay (wheel-side layer)"),
}
MODEL_ATTRS = {"time_step_s": "s", "rail_length_m": "m", "n_modes": "1", "n_sleepers": "1",
               "sleeper_spacing_m": "m", "decimation": "1", "output_rate_Hz": "Hz", "n_steps": "1"}
SCALES = ("time", "variant", "wheel", "vehicle_dof", "observation_point", "observation_sleeper", "rail_layer")


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent,
                             capture_output=True, text=True, timeout=5)
        sha = out.stdout.strip()
        if out.returncode != 0 or not sha:
            return "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=Path(__file__).resolve().parent, capture_output=True, text=True, timeout=5)
        return sha + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    out = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else k))
    else:
        out[prefix] = d
    return out


def variant_table(variants) -> dict[str, list]:
    """Columns (dotted input paths) whose values differ between variants."""
    flat = [_flatten({s: to_dict(getattr(v, s)) for s in ("vehicle", "track", "rail", "contact", "excitation", "run")})
            for v in variants]
    keys = sorted(set().union(*flat))
    cols = {}
    for k in keys:
        vals = [f.get(k) for f in flat]
        if any(val != vals[0] for val in vals):
            cols[k] = vals
    return cols


def check_target(path: str | Path, overwrite: bool) -> Path:
    path = Path(path)
    if path.exists() and not overwrite:
        raise RailbenchInputError("--out", str(path), "file exists; pass --overwrite to replace it")
    if path.is_dir():
        raise RailbenchInputError("--out", str(path), "must be a file name, not a folder")
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def _create(grp: h5py.Group, name: str, data: np.ndarray, dims: tuple[str, ...], units: str, desc: str,
            compress: bool = True) -> h5py.Dataset:
    data = np.asarray(data)
    kw = {}
    if compress and data.ndim >= 2 and data.size > 1024:
        chunks = (1,) + data.shape[1:]
        kw = dict(compression="gzip", compression_opts=4, shuffle=True, chunks=chunks)
    ds = grp.create_dataset(name, data=data, **kw)
    ds.attrs["units"] = units
    ds.attrs["dims"] = json.dumps(list(dims))
    ds.attrs["description"] = desc
    return ds


@contextlib.contextmanager
def _atomic_h5(path: Path, overwrite: bool):
    """Open a temporary HDF5 file beside ``path``; rename it into place only when the block
    finishes without error (and ``path`` did not appear meanwhile unless ``overwrite``)."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with h5py.File(tmp, "w") as h:
            yield h
        if path.exists() and not overwrite:
            raise RailbenchInputError("--out", str(path), "file appeared while running; pass --overwrite to replace it")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _provenance(h: h5py.File, input_doc: dict, input_toml: str, seeds: dict) -> None:
    h.attrs["schema_version"] = SCHEMA_VERSION
    h.attrs["software_version"] = __version__
    h.attrs["git_commit"] = git_commit()
    h.attrs["created_utc"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    h.attrs["input_toml"] = input_toml
    h.attrs["input_json"] = json.dumps(input_doc, sort_keys=True)
    h.attrs["seeds_json"] = json.dumps(seeds)


def _attach(ds: h5py.Dataset, dims: tuple[str, ...], scales: dict) -> None:
    for i, d in enumerate(dims):
        ds.dims[i].attach_scale(scales[d])
        ds.dims[i].label = d


def write_result(result, path: str | Path, input_doc: dict, input_toml: str, overwrite: bool = False) -> Path:
    """Write a RunResult atomically. Refuses to replace an existing file unless overwrite."""
    path = check_target(path, overwrite)
    b = result.batch
    a = result.arrays
    V, T = b.V, b.n_out
    with _atomic_h5(path, overwrite) as h:
        _provenance(h, input_doc, input_toml, {v.label: {"excitation.seed": v.excitation.seed} for v in b.variants})
        h.attrs["kind"] = "simulation"
        h.attrs["rail_model"] = b.variants[0].rail.model
        h.attrs["web"] = b.web
        h.attrs["arch"] = result.arch
        h.attrs["workers"] = result.workers
        h.attrs["wall_time_s"] = result.wall_s
        h.attrs["conventions"] = ("vertical displacements, forces on the rail and irregularities positive "
                                  "downward; pitch positive nose-up; x along travel")
        nl = b.models[0].n_layers
        scales = {
            "time": (np.arange(T) * b.decim * b.dt_s, "s", "time"),
            "variant": (np.array([v.label for v in b.variants], dtype=h5py.string_dtype()), "1", "variant label"),
            "wheel": (np.arange(1, 5), "1", "wheel number, 1 = leading"),
            "vehicle_dof": (np.array(DOF_NAMES, dtype=h5py.string_dtype()), "1", "vehicle degree of freedom"),
            "observation_point": (np.array(["mid_span", "above_sleeper"], dtype=h5py.string_dtype()), "1",
                                  "fixed rail observation point"),
            "observation_sleeper": (b.obs_sleepers.astype(np.int64), "1", "sleeper index (0 = first)"),
            "rail_layer": (np.array(["rail"] if nl == 1 else ["head", "foot"], dtype=h5py.string_dtype()), "1",
                           "beam layer"),
        }
        sc = {}
        for name, (data, units, desc) in scales.items():
            ds = _create(h, name, data, (name,), units, desc, compress=False)
            ds.make_scale(name)
            sc[name] = ds
        h["vehicle_dof"].attrs["dof_units"] = json.dumps(list(DOF_UNITS))
        h["observation_point"].attrs["x_m"] = b.obs_x_m
        h["observation_point"].attrs["x_units"] = "m"
        veh = a["o_veh"]
        wr = a["o_wr"]
        obs = a["o_obs"]                      # [V, T, 2, nL, n_obs]
        rel_obs = obs[:, :, 0, 0, :] - obs[:, :, 0, -1, :] if nl == 2 else np.zeros((V, T, obs.shape[-1]))
        data = {
            "wheel_rail_force": a["o_force"],
            "vehicle_displacement": veh[:, :, 0], "vehicle_velocity": veh[:, :, 1],
            "vehicle_acceleration": veh[:, :, 2],
            "rail_displacement_under_wheel": wr[:, :, LY.WR_DISP],
            "rail_acceleration_under_wheel": wr[:, :, LY.WR_ACC],
            "head_foot_relative_displacement_under_wheel": wr[:, :, LY.WR_REL],
            "rail_displacement_at_observation": obs[:, :, 0],
            "rail_acceleration_at_observation": obs[:, :, 1],
            "head_foot_relative_displacement_at_observation": rel_obs,
            "pad_force_at_observation_sleepers": a["o_pad"],
            "contact_loss_steps": a["diag"][:, LY.DG_LOSS_STEPS:LY.DG_LOSS_STEPS + 4].astype(np.int64),
            "contact_loss_events": a["diag"][:, LY.DG_LOSS_EVENTS:LY.DG_LOSS_EVENTS + 4].astype(np.int64),
        }
        g = h.create_group("results")
        for name, (dims, units, desc) in RESULTS.items():
            ds = _create(g, name, data[name], dims, units, desc)
            _attach(ds, dims, sc)
        m = h.create_group("model")
        mdata = {
            "static_wheel_load": np.array([s.wheel_load_N for s in b.statics]),
            "static_compression": np.array([s.compression_m for s in b.statics]),
            "wheel_initial_position": np.array([mm.wheel_x0_m for mm in b.models]),
            "speed": np.array([v.run.speed_m_per_s for v in b.variants]),
            "stability_time_step_limit": np.array([s.dt_limit_s for s in b.stab]),
            "max_natural_frequency": np.array([s.max_frequency_Hz for s in b.stab]),
            "pinned_pinned_estimate": np.array([pinned_pinned_estimate_Hz(v.rail.layers[0], b.geom.sleeper_spacing_m)
                                                for v in b.variants]),
        }
        for name, (dims, units, desc) in MODEL.items():
            ds = _create(m, name, mdata[name], dims, units, desc, compress=False)
            _attach(ds, dims, sc)
        attrs = {"time_step_s": b.dt_s, "rail_length_m": b.geom.length_m, "n_modes": b.geom.n_modes,
                 "n_sleepers": b.geom.n_sleepers, "sleeper_spacing_m": b.geom.sleeper_spacing_m,
                 "decimation": b.decim, "output_rate_Hz": 1.0 / (b.decim * b.dt_s), "n_steps": b.n_steps}
        for k, val in attrs.items():
            m.attrs[k] = val
        m.attrs["units_json"] = json.dumps(MODEL_ATTRS)
        vt = h.create_group("variant_table")
        vt.attrs["description"] = "input fields that differ between variants, one column each"
        for path_, vals in variant_table(b.variants).items():
            unit = field_unit(b.variants[0], path_) if "." in path_ else "-"
            if any(isinstance(x, (list, tuple)) for x in vals):
                arr = np.array([json.dumps(list(x)) if isinstance(x, (list, tuple)) else json.dumps(x) for x in vals],
                               dtype=h5py.string_dtype())
            elif any(isinstance(x, str) or x is None for x in vals):
                arr = np.array([str(x) for x in vals], dtype=h5py.string_dtype())
            else:
                arr = np.array(vals, dtype=float)
            ds = _create(vt, path_, arr, ("variant",), unit, f"input field {path_}", compress=False)
            _attach(ds, ("variant",), sc)
        cfgs = np.array([json.dumps({s: to_dict(getattr(v, s)) for s in
                                     ("vehicle", "track", "rail", "contact", "excitation", "run")}, sort_keys=True)
                         for v in b.variants], dtype=h5py.string_dtype())
        ds = _create(vt, "_config_json", cfgs, ("variant",), "-", "full resolved input of each variant (JSON)",
                     compress=False)
        ex = h.create_group("excitation")
        _create(ex, "rail_irregularity_table", b.tables.rail_m, ("variant", "sample"), "m",
                "rail irregularity samples (positive = depression)")
        _create(ex, "rail_table_origin", b.tables.rail_x0_m, ("variant",), "m", "rail coordinate of sample 0",
                compress=False)
        ex.attrs["rail_table_step_m"] = b.tables.dx_m
        _create(ex, "wheel_irregularity_table", b.tables.wheel_m, ("variant", "wheel", "sample"), "m",
                "wheel irregularity over one revolution of rolled distance (positive = radius deficit)")
        _create(ex, "wheel_table_step", b.tables.wheel_ds_m, ("variant",), "m",
                "rolled distance per wheel-table sample", compress=False)
    return path


def check_file(path: str | Path) -> list[str]:
    """Schema check: returns a list of problems (empty when the file conforms)."""
    problems = []
    try:
        h = h5py.File(path, "r")
    except OSError as exc:
        return [f"cannot open as HDF5: {exc}"]
    with h:
        for key in ("schema_version", "software_version", "git_commit", "created_utc", "input_toml", "seeds_json"):
            if key not in h.attrs:
                problems.append(f"root attribute {key!r} missing")
        if h.attrs.get("schema_version") not in (None, SCHEMA_VERSION):
            problems.append(f"schema_version {h.attrs.get('schema_version')!r} is not {SCHEMA_VERSION!r}")
        if h.attrs.get("kind") == "receptance":
            return problems + check_receptance_file(h)
        if h.attrs.get("kind") == "study":
            return problems + check_study_file(h)
        return problems + _check_simulation(h, "")


def _check_simulation(h: h5py.Group, where: str) -> list[str]:
    problems = []
    for s in SCALES:
        if s not in h:
            problems.append(f"dimension scale {where}/{s} missing")
    if problems:
        return problems
    sizes = {s: h[s].shape[0] for s in SCALES}
    for grp, table in (("results", RESULTS), ("model", MODEL)):
        if grp not in h:
            problems.append(f"group {where}/{grp} missing")
            continue
        for name, (dims, units, _) in table.items():
            if name not in h[grp]:
                problems.append(f"{where}/{grp}/{name} missing")
                continue
            ds = h[grp][name]
            want = tuple(sizes[d] for d in dims)
            if ds.shape != want:
                problems.append(f"{where}/{grp}/{name} has shape {ds.shape}, expected {want} for dims {dims}")
            if ds.attrs.get("units") != units:
                problems.append(f"{where}/{grp}/{name} units {ds.attrs.get('units')!r}, expected {units!r}")
            if ds.dtype.kind == "f" and not np.all(np.isfinite(ds[()])):
                problems.append(f"{where}/{grp}/{name} holds non-finite values")
    for name, ds in h.get("variant_table", {}).items():
        if "units" not in ds.attrs:
            problems.append(f"{where}/variant_table/{name} has no units")
    return problems


def check_study_file(h: h5py.File) -> list[str]:
    problems = []
    for key in ("study_name", "study_hash", "study_kind"):
        if key not in h.attrs:
            problems.append(f"root attribute {key!r} missing")
    if "study_variant" not in h or "variant_table" not in h:
        return problems + ["/study_variant or /variant_table missing"]
    n = h["study_variant"].shape[0]

    def col(name, ds):
        if isinstance(ds, h5py.Dataset):
            if "units" not in ds.attrs:
                problems.append(f"/variant_table/{name} has no units")
            if ds.shape != (n,):
                problems.append(f"/variant_table/{name} has shape {ds.shape}, expected ({n},)")
    h["variant_table"].visititems(col)
    if h.attrs.get("study_kind") == "simulation":
        batches = [x.decode() if isinstance(x, bytes) else x for x in h["variant_table/batch"][()]]
        for b in sorted(set(batches)):
            if f"batches/{b}" not in h:
                problems.append(f"/batches/{b} missing")
            else:
                problems += _check_simulation(h["batches"][b], f"/batches/{b}")
    if "receptance_study" in h:
        problems += check_receptance_file(h["receptance_study"])
    elif h.attrs.get("study_kind") == "receptance":
        problems.append("/receptance_study missing")
    return problems


def summary(path: str | Path) -> str:
    """Human-readable summary of a result file."""
    with h5py.File(path, "r") as h:
        if h.attrs.get("kind") == "study":
            return _study_summary(path, h)
        if h.attrs.get("kind") == "receptance":
            models = [x.decode() if isinstance(x, bytes) else x for x in h["model"][()]]
            f = h["frequency"][()]
            lines = [f"file            {path}", f"receptance      {len(models)} models, {f[0]:g}-{f[-1]:g} Hz "
                     f"({len(f)} frequencies), commit {h.attrs.get('git_commit')}"]
            for i, mname in enumerate(models):
                pp = h["resonances/pinned_pinned_peak_Hz"][i]
                ra = h["resonances/rail_on_pad_peak_Hz"][i]
                lines.append(f"  [{i}] {mname}: pinned-pinned {pp:.1f} Hz, rail on pad {ra:.1f} Hz")
            return "\n".join(lines)
        lines = [f"file            {path}",
                 f"schema          {h.attrs.get('schema_version')}  railbench {h.attrs.get('software_version')}  "
                 f"commit {h.attrs.get('git_commit')}",
                 f"created         {h.attrs.get('created_utc')}  arch {h.attrs.get('arch')}  "
                 f"workers {h.attrs.get('workers')}  wall {float(h.attrs.get('wall_time_s', 0)):.2f} s",
                 f"rail model      {h.attrs.get('rail_model')}  web {h.attrs.get('web')}"]
        m = h["model"].attrs
        lines.append(f"rail            L = {m['rail_length_m']:.2f} m, {m['n_sleepers']} sleepers at "
                     f"{m['sleeper_spacing_m']} m, {m['n_modes']} modes per layer")
        lines.append(f"time            dt = {m['time_step_s']:.3g} s, {m['n_steps']} steps, output "
                     f"{m['output_rate_Hz']:.0f} Hz ({h['time'].shape[0]} samples)")
        labels = [x.decode() if isinstance(x, bytes) else x for x in h["variant"][()]]
        F = h["results/wheel_rail_force"]
        loss = h["results/contact_loss_events"][()]
        P0 = h["model/static_wheel_load"][()]
        lines.append(f"variants        {len(labels)}")
        for i, lb in enumerate(labels):
            f = F[i]
            lines.append(f"  [{i}] {lb}: static {P0[i, 0] / 1e3:.2f} kN, force {f.min() / 1e3:.1f} .. "
                         f"{f.max() / 1e3:.1f} kN, contact losses {int(loss[i].sum())}")
        cols = [k for k in h["variant_table"] if not k.startswith("_")]
        if cols:
            lines.append("varied inputs   " + ", ".join(cols))
    return "\n".join(lines)


def _study_summary(path, h: h5py.File) -> str:
    def s_(x):
        return x.decode() if isinstance(x, bytes) else x
    labels = [s_(x) for x in h["study_variant"][()]]
    models = [s_(x) for x in h["variant_table/rail.model"][()]]
    lines = [f"file            {path}",
             f"study           {h.attrs['study_name']} ({h.attrs.get('study_kind')}, size {h.attrs.get('study_size')}): "
             f"{h.attrs.get('study_title')}",
             f"schema          {h.attrs.get('schema_version')}  railbench {h.attrs.get('software_version')}  "
             f"commit {h.attrs.get('git_commit')}  created {h.attrs.get('created_utc')}",
             f"variants        {len(labels)} in {len(h.get('batches', {}))} batch(es)"]
    batches = [s_(x) for x in h["variant_table/batch"][()]] if "variant_table/batch" in h else [""] * len(labels)
    rows = h["variant_table/batch_row"][()] if "variant_table/batch_row" in h else [0] * len(labels)
    for i, (lb, m, b) in enumerate(zip(labels, models, batches)):
        extra = ""
        if b:
            F = h[f"batches/{b}/results/wheel_rail_force"][int(rows[i])]
            dt = h[f"batches/{b}/model"].attrs["time_step_s"]
            extra = f", force {F.min() / 1e3:.1f} .. {F.max() / 1e3:.1f} kN, dt {dt:.3g} s"
        lines.append(f"  [{i}] {lb}: {m}{extra}")
    if "receptance_study" in h:
        g = h["receptance_study"]
        pp = g["resonances/pinned_pinned_peak_Hz"][()]
        lines.append("receptance      " + ", ".join(f"{s_(n)} pinned-pinned {p:.0f} Hz" for n, p in zip(g["model"][()], pp)))
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------
# Receptance files (root attribute kind = "receptance")
# ------------------------------------------------------------------------------------------
RECEPTANCE: dict[str, tuple[tuple[str, ...], str, str]] = {
    "point_receptance": (("model", "drive_point", "frequency"), "m/N", "rail head displacement / force at the drive point (complex)"),
    "foot_point_receptance": (("model", "drive_point", "frequency"), "m/N", "rail foot displacement / force at the drive point (complex; NaN for single rails)"),
    "transfer_receptance": (("model", "transfer_position", "frequency"), "m/N", "rail head displacement / force along the track from the mid-span drive (complex)"),
    "decay_rate": (("model", "third_octave_band"), "dB/m", "EN 15461 track decay rate"),
}
RESONANCE_KEYS = ("pinned_pinned_peak_Hz", "pinned_pinned_antiresonance_Hz", "pinned_pinned_estimate_Hz",
                  "rail_on_pad_peak_Hz", "rail_on_pad_estimate_Hz", "sleeper_on_ballast_peak_Hz",
                  "sleeper_on_ballast_estimate_Hz")


def write_receptance(results: list, resonances: list[dict], bands: np.ndarray, decay: np.ndarray, path: str | Path,
                     input_doc: dict, input_toml: str, overwrite: bool = False,
                     labels: list[str] | None = None) -> Path:
    """Write receptances of several rail models atomically (see docs/hdf5_schema.md); ``labels``
    name the curves (default: the model names), the model names go to attribute model_names."""
    path = check_target(path, overwrite)
    r0 = results[0]
    with _atomic_h5(path, overwrite) as h:
        _provenance(h, input_doc, input_toml, {})
        h.attrs["kind"] = "receptance"
        h.attrs["end_ratio_json"] = json.dumps({r.model: r.end_ratio for r in results})
        scales = {
            "frequency": (r0.freqs_Hz, "Hz", "frequency"),
            "model": (np.array(labels or [r.model for r in results], dtype=h5py.string_dtype()), "1", "rail model"),
            "drive_point": (np.array(list(r0.drive_names), dtype=h5py.string_dtype()), "1", "drive point"),
            "transfer_position": (r0.transfer_x_m, "m", "distance from the mid-span drive point"),
            "third_octave_band": (bands[:, 1], "Hz", "third-octave band centre frequency"),
        }
        sc = {}
        for name, (data, units, desc) in scales.items():
            ds = _create(h, name, data, (name,), units, desc, compress=False)
            ds.make_scale(name)
            sc[name] = ds
        h["model"].attrs["model_names"] = json.dumps([r.model for r in results])
        h["drive_point"].attrs["x_m"] = r0.drive_x_m
        h["third_octave_band"].attrs["lower_edge_Hz"] = bands[:, 0]
        h["third_octave_band"].attrs["upper_edge_Hz"] = bands[:, 2]
        nan = np.full_like(r0.point_m_per_N, np.nan + 1j * np.nan)
        data = {
            "point_receptance": np.array([r.point_m_per_N for r in results]),
            "foot_point_receptance": np.array([r.foot_point_m_per_N if r.foot_point_m_per_N is not None else nan
                                               for r in results]),
            "transfer_receptance": np.array([r.transfer_m_per_N for r in results]),
            "decay_rate": np.asarray(decay),
        }
        g = h.create_group("receptance")
        for name, (dims, units, desc) in RECEPTANCE.items():
            ds = _create(g, name, data[name], dims, units, desc, compress=False)
            _attach(ds, dims, sc)
        rg = h.create_group("resonances")
        rg.attrs["description"] = "detected resonances per model (Hz), also as attributes of /receptance/point_receptance"
        for key in RESONANCE_KEYS:
            vals = np.array([res.get(key, np.nan) for res in resonances], dtype=float)
            ds = _create(rg, key, vals, ("model",), "Hz", key.replace("_", " "), compress=False)
            _attach(ds, ("model",), sc)
            h["receptance/point_receptance"].attrs[key] = vals
    return path


def check_receptance_file(h: h5py.File) -> list[str]:
    problems = []
    for s in ("frequency", "model", "drive_point", "transfer_position", "third_octave_band"):
        if s not in h:
            problems.append(f"dimension scale /{s} missing")
    if problems:
        return problems
    sizes = {s: h[s].shape[0] for s in ("frequency", "model", "drive_point", "transfer_position", "third_octave_band")}
    for name, (dims, units, _) in RECEPTANCE.items():
        if f"receptance/{name}" not in h:
            problems.append(f"/receptance/{name} missing")
            continue
        ds = h[f"receptance/{name}"]
        want = tuple(sizes[d] for d in dims)
        if ds.shape != want:
            problems.append(f"/receptance/{name} has shape {ds.shape}, expected {want}")
        if ds.attrs.get("units") != units:
            problems.append(f"/receptance/{name} units {ds.attrs.get('units')!r}, expected {units!r}")
    return problems


def _metric_unit(key: str, table: dict) -> str:
    if key.startswith("% "):
        return "%"
    if key.startswith("dB "):
        return "dB"
    if key.startswith("rms "):
        return table["units"]
    for suffix, unit in (("_Hz", "Hz"), ("_N", "N"), ("_m", "m"), ("_g", "g"), ("_s", "s")):
        if key.endswith(suffix):
            return unit
    return "-"


def store_comparison(path: str | Path, table: dict) -> None:
    """Add /comparison/<output> (one dataset per metric over the variants, third-octave levels and
    differences [variant, band]) to a result file, atomically: the file is copied, extended and
    renamed over the original."""
    import shutil
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    shutil.copyfile(path, tmp)
    try:
        with h5py.File(tmp, "a") as h:
            scale = h["study_variant"] if "study_variant" in h else h["variant"]
            g = h.require_group("comparison")
            if table["output"] in g:
                del g[table["output"]]
            grp = g.create_group(table["output"])
            grp.attrs["baseline"] = table["baseline"]
            grp.attrs["wheel"] = table["wheel"]
            grp.attrs["units"] = table["units"]
            grp.attrs["level_reference"] = table["level_reference"]
            grp.attrs["psd_window"] = table.get("psd_window", "hann")
            grp.attrs["created_utc"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
            for key in table["rows"][0]:
                if key == "variant":
                    continue
                vals = [r[key] for r in table["rows"]]
                if isinstance(vals[0], str):
                    data = np.array(vals, dtype=h5py.string_dtype())
                else:
                    data = np.array(vals, dtype=float)
                ds = grp.create_dataset(key.replace("/", "_"), data=data)
                ds.attrs["units"] = _metric_unit(key, table)
                ds.attrs["dims"] = json.dumps(["variant"])
                ds.dims[0].attach_scale(scale)
            to = table["third_octave"]
            tg = grp.create_group("third_octave")
            tg.attrs["description"] = (f"band levels dB re {to['reference']:g} {to['reference_unit']} and "
                                       "differences to each variant's baseline partner")
            for name in ("lower_Hz", "centre_Hz", "upper_Hz"):
                ds = tg.create_dataset(name, data=np.asarray(to[name]))
                ds.attrs["units"] = "Hz"
                ds.attrs["dims"] = json.dumps(["band"])
            tg["centre_Hz"].make_scale("band")
            for name in ("level_dB", "difference_dB"):
                ds = tg.create_dataset(name, data=np.asarray(to[name]))
                ds.attrs["units"] = "dB"
                ds.attrs["dims"] = json.dumps(["variant", "band"])
                ds.dims[0].attach_scale(scale)
                ds.dims[1].attach_scale(tg["centre_Hz"])
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
