"""The writers of every file kind: simulate results, receptances, the study file (assembled
from sealed part files), and the comparison group; plus the ``inspect`` summary. Layout in
workbench.schema.layout (docs/hdf5_schema.md); files are written through workbench.schema.files."""

from __future__ import annotations

import datetime as _dt
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from kernels import layout as LY

from ..errors import RailbenchInputError
from ..inputs.params import field_unit, to_dict
from ..model.rail_modal import pinned_pinned_estimate_Hz
from ..model.vehicle import DOF_NAMES, DOF_UNITS
from .check import describe_error
from .files import atomic_h5, check_target, check_writable_folder, durable_replace
from .layout import (MODEL, MODEL_ATTRS, RECEPTANCE, RESONANCE_KEYS, RESULTS, attach, create_dataset, provenance_attrs)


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


def write_result(result, path: str | Path, input_doc: dict, input_toml: str, overwrite: bool = False) -> Path:
    """Write a RunResult atomically. Refuses to replace an existing file unless overwrite."""
    path = check_target(path, overwrite)
    b = result.batch
    a = result.arrays
    V, T = b.V, b.n_out
    with atomic_h5(path, overwrite) as h:
        provenance_attrs(h, input_doc, input_toml, {v.label: {"excitation.seed": v.excitation.seed} for v in b.variants})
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
            ds = create_dataset(h, name, data, (name,), units, desc, compress=False)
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
            ds = create_dataset(g, name, data[name], dims, units, desc)
            attach(ds, dims, sc)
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
            ds = create_dataset(m, name, mdata[name], dims, units, desc, compress=False)
            attach(ds, dims, sc)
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
            ds = create_dataset(vt, path_, arr, ("variant",), unit, f"input field {path_}", compress=False)
            attach(ds, ("variant",), sc)
        cfgs = np.array([json.dumps({s: to_dict(getattr(v, s)) for s in
                                     ("vehicle", "track", "rail", "contact", "excitation", "run")}, sort_keys=True)
                         for v in b.variants], dtype=h5py.string_dtype())
        ds = create_dataset(vt, "_config_json", cfgs, ("variant",), "-", "full resolved input of each variant (JSON)",
                     compress=False)
        attach(ds, ("variant",), sc)
        ex = h.create_group("excitation")
        # own sample axes (the two tables differ in length), so every dimension has a scale and
        # netCDF readers (xarray / h5netcdf) see named dimensions, no phony_dim
        n_rail, n_wheel = b.tables.rail_m.shape[-1], b.tables.wheel_m.shape[-1]
        rs = create_dataset(ex, "rail_sample", np.arange(n_rail) * b.tables.dx_m, ("rail_sample",), "m",
                     "distance of a rail-table sample from the table origin", compress=False)
        rs.make_scale("rail_sample")
        ws = create_dataset(ex, "wheel_sample", np.arange(n_wheel), ("wheel_sample",), "1",
                     "wheel-table sample index (times wheel_table_step: rolled distance)", compress=False)
        ws.make_scale("wheel_sample")
        esc = {**sc, "rail_sample": rs, "wheel_sample": ws}
        ds = create_dataset(ex, "rail_irregularity_table", b.tables.rail_m, ("variant", "rail_sample"), "m",
                     "rail irregularity samples (positive = depression)")
        attach(ds, ("variant", "rail_sample"), esc)
        ds = create_dataset(ex, "rail_table_origin", b.tables.rail_x0_m, ("variant",), "m", "rail coordinate of sample 0",
                     compress=False)
        attach(ds, ("variant",), esc)
        ex.attrs["rail_table_step_m"] = b.tables.dx_m
        ds = create_dataset(ex, "wheel_irregularity_table", b.tables.wheel_m, ("variant", "wheel", "wheel_sample"), "m",
                     "wheel irregularity over one revolution of rolled distance (positive = radius deficit)")
        attach(ds, ("variant", "wheel", "wheel_sample"), esc)
        ds = create_dataset(ex, "wheel_table_step", b.tables.wheel_ds_m, ("variant",), "m",
                     "rolled distance per wheel-table sample", compress=False)
        attach(ds, ("variant",), esc)
    return path


def summary(path: str | Path) -> str:
    """Human-readable summary of a result file that passed check_file; anything unreadable ends as
    RailbenchInputError naming the file."""
    try:
        return _summary(path)
    except RailbenchInputError:
        raise
    except Exception as exc:        # h5py raises OSError, KeyError, ValueError, ... on damaged files
        raise RailbenchInputError("FILE", str(path), "must be a readable railbench result file",
                                  f"summary failed: {type(exc).__name__}: {describe_error(exc)}") from None


def _summary(path: str | Path) -> str:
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


def write_receptance(results: list, resonances: list[dict], bands: np.ndarray, decay: np.ndarray, path: str | Path,
                     input_doc: dict, input_toml: str, overwrite: bool = False,
                     labels: list[str] | None = None) -> Path:
    """Write receptances of several rail models atomically (see docs/hdf5_schema.md); ``labels``
    name the curves (default: the model names), the model names go to attribute model_names."""
    path = check_target(path, overwrite)
    r0 = results[0]
    with atomic_h5(path, overwrite) as h:
        provenance_attrs(h, input_doc, input_toml, {})
        h.attrs["kind"] = "receptance"
        names = labels or [r.model for r in results]   # by curve: a study has several curves of one model
        h.attrs["end_ratio_json"] = json.dumps({n: r.end_ratio for n, r in zip(names, results)})
        # the linear-algebra path behind each curve (receptance.modal_solver / fe_solver)
        h.attrs["solver_json"] = json.dumps({n: r.solver for n, r in zip(names, results)})
        scales = {
            "frequency": (r0.freqs_Hz, "Hz", "frequency"),
            "model": (np.array(labels or [r.model for r in results], dtype=h5py.string_dtype()), "1", "rail model"),
            "drive_point": (np.array(list(r0.drive_names), dtype=h5py.string_dtype()), "1", "drive point"),
            "transfer_position": (r0.transfer_x_m, "m", "distance from the mid-span drive point"),
            "third_octave_band": (bands[:, 1], "Hz", "third-octave band centre frequency"),
        }
        sc = {}
        for name, (data, units, desc) in scales.items():
            ds = create_dataset(h, name, data, (name,), units, desc, compress=False)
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
            ds = create_dataset(g, name, data[name], dims, units, desc, compress=False)
            attach(ds, dims, sc)
        rg = h.create_group("resonances")
        rg.attrs["description"] = "detected resonances per model (Hz), also as attributes of /receptance/point_receptance"
        for key in RESONANCE_KEYS:
            vals = np.array([res.get(key, np.nan) for res in resonances], dtype=float)
            ds = create_dataset(rg, key, vals, ("model",), "Hz", key.replace("_", " "), compress=False)
            attach(ds, ("model",), sc)
            h["receptance/point_receptance"].attrs[key] = vals
    return path


def check_no_comparison(path: str | Path, output: str, overwrite: bool) -> None:
    """Refuse to replace a stored /comparison/<output> of ``path`` unless ``overwrite``."""
    with h5py.File(path, "r") as h:
        there = f"comparison/{output}" in h
    if there and not overwrite:
        raise RailbenchInputError("--store", str(path), f"holds /comparison/{output} already; pass --overwrite "
                                  "to replace it")


def store_comparison(path: str | Path, ds, out: str | Path | None = None, overwrite: bool = False) -> Path:
    """Add the comparison Dataset ``ds`` (workbench.analysis.compare.compare_file) as the netCDF-4 group
    /comparison/<output> (its variables with their own dimension scales variant, metric, band,
    third_octave and units on every variable; ``xarray.open_dataset(path, group=...)`` gives the
    Dataset back) to a copy of the result file ``path`` and rename the copy, durably, over ``out``
    (default: over ``path`` itself, for ``railbench compare --store``). Either the target is
    complete or it is unchanged; an existing ``out``, or an existing /comparison/<output> in
    ``path`` itself, is replaced only with ``overwrite``."""
    import shutil
    path = Path(path)
    dst = Path(out) if out is not None else path
    if out is not None:
        check_target(dst, overwrite)
    else:
        check_writable_folder(path.parent, "--store", path)
        check_no_comparison(path, ds.attrs["output"], overwrite)
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(f".{dst.name}.tmp-{os.getpid()}")
    output = ds.attrs["output"]
    try:
        shutil.copyfile(path, tmp)
        with h5py.File(tmp, "a") as h:
            if f"comparison/{output}" in h:
                del h[f"comparison/{output}"]
        stamped = ds.assign_attrs(created_utc=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))
        stamped.to_netcdf(tmp, mode="a", group=f"comparison/{output}", engine="h5netcdf")
        if out is not None and dst.exists() and not overwrite:
            raise RailbenchInputError("--out", str(dst), "file appeared while running; pass --overwrite to replace it")
        durable_replace(tmp, dst)
    except OSError as exc:
        raise RailbenchInputError("--out" if out is not None else "--store", str(dst),
                                  "allowed: a result file in a folder you can write to",
                                  f"writing the comparison failed: {exc}") from None
    finally:
        if tmp.exists():
            tmp.unlink()
    return dst


# ------------------------------------------------------------------------------------------
# Study files (root attribute kind = "study"): batch groups copied from sealed part files
# ------------------------------------------------------------------------------------------
def reattach_scales(g: h5py.Group) -> None:
    """h5py/HDF5 copies do not carry dimension-scale links: re-make them from each dataset's
    ``dims`` attribute. Scales are the datasets marked DIMENSION_SCALE anywhere in ``g``; a
    dimension takes the scale of its own group if there is one, else the one at ``g``'s root."""
    found: list[h5py.Dataset] = []

    def visit(_name, obj):
        if isinstance(obj, h5py.Dataset):
            for a in ("DIMENSION_LIST", "REFERENCE_LIST"):
                if a in obj.attrs:
                    del obj.attrs[a]
            if obj.attrs.get("CLASS") == b"DIMENSION_SCALE":
                found.append(obj)
    g.visititems(visit)
    scales: dict[tuple[str, str], h5py.Dataset] = {}
    for ds in found:
        parent, _, name = ds.name.rpartition("/")
        ds.make_scale(name)
        scales[(parent or "/", name)] = ds
    root = g.name

    def link(_name, obj):
        if not (isinstance(obj, h5py.Dataset) and "dims" in obj.attrs) or obj.attrs.get("CLASS") == b"DIMENSION_SCALE":
            return
        parent = obj.name.rpartition("/")[0] or "/"
        for i, d in enumerate(json.loads(obj.attrs["dims"])):
            sc = scales.get((parent, d)) or scales.get((root, d))
            if sc is not None and i < obj.ndim and sc.shape[0] == obj.shape[i]:
                obj.dims[i].attach_scale(sc)
                obj.dims[i].label = d
    g.visititems(link)


def copy_tree(src: Path, dst: h5py.Group, name: str) -> h5py.Group:
    with h5py.File(src, "r") as s:
        s.copy(s["/"], dst, name=name)
    g = dst[name]
    reattach_scales(g)
    return g


def prune_rows(g: h5py.Group, rows: list[int]) -> None:
    """Keep only ``rows`` along the variant axis of every dataset of a copied batch group."""
    def visit(name, obj):
        if isinstance(obj, h5py.Dataset) and "dims" in obj.attrs and json.loads(obj.attrs["dims"])[:1] == ["variant"]:
            todo.append(name)
    todo: list[str] = []
    g.visititems(visit)
    for name in todo:
        ds = g[name]
        data = ds[()][rows]
        attrs = {k: v for k, v in ds.attrs.items() if k not in ("DIMENSION_LIST", "REFERENCE_LIST", "CLASS", "NAME")}
        kw = {}
        if ds.compression and data.ndim >= 2 and data.size > 1024:
            kw = dict(compression=ds.compression, compression_opts=ds.compression_opts, shuffle=ds.shuffle,
                      chunks=(1,) + data.shape[1:])
        del g[name]
        new = g.create_dataset(name, data=data, **kw)
        for k, v in attrs.items():
            new.attrs[k] = v
    if "variant" in g:
        g["variant"].make_scale("variant")
    reattach_scales(g)


@dataclass(frozen=True)
class StudyBatchPart:
    """One batch of a study file: its group name, the part file (a simulate file), its batch key
    and the rows of the part to keep (None: all of them)."""

    name: str
    path: Path
    key: str
    rows: list[int] | None = None


def write_study(out: Path, overwrite: bool, input_doc: dict, input_toml: str, seeds: dict, attrs: dict,
                labels: list[str], columns: dict[str, tuple[list, str]], parts: list[StudyBatchPart],
                receptance_part: Path | None = None) -> None:
    """Write a study file atomically (docs/hdf5_schema.md, "Study files"): provenance, the study's
    root ``attrs``, the /study_variant scale, /variant_table (``columns``: name -> (one value per
    variant, units); numbers become float64 with NaN where a field does not apply, whole columns
    of integers int64, anything else JSON strings), /batches/<name> copied from each part file
    (scales re-linked, rows pruned), and /receptance_study copied from its part."""
    with atomic_h5(out, overwrite) as h:
        provenance_attrs(h, input_doc, input_toml, seeds)
        h.attrs["kind"] = "study"
        for k, v in attrs.items():
            h.attrs[k] = v
        sv = create_dataset(h, "study_variant", np.array(labels, dtype=h5py.string_dtype()),
                            ("study_variant",), "1", "variant label (study order)", compress=False)
        sv.make_scale("study_variant")
        vt = h.create_group("variant_table")
        vt.attrs["description"] = ("one row per study variant: swept values (units attribute), its input hash "
                                   "and where its results are (batch group, row)")
        for name, (vals, unit) in columns.items():
            nums = [x for x in vals if x is not None]
            if nums and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in nums):
                if len(nums) == len(vals) and all(isinstance(x, int) for x in vals):
                    arr = np.array(vals, dtype=np.int64)
                else:                                        # NaN where the field does not apply
                    arr = np.array([np.nan if x is None else float(x) for x in vals])
            else:
                arr = np.array([x if isinstance(x, str) else json.dumps(x) for x in vals], dtype=h5py.string_dtype())
            ds = create_dataset(vt, name, arr, ("study_variant",), unit, f"study column {name}", compress=False)
            ds.dims[0].attach_scale(sv)
        g = h.create_group("batches")
        g.attrs["description"] = "one group per batch, each laid out like a railbench simulate file"
        for b in parts:
            bg = copy_tree(b.path, g, b.name)
            bg.attrs["batch_key"] = b.key
            if b.rows is not None:
                with h5py.File(b.path, "r") as src:
                    n_rows = src["variant"].shape[0]
                if b.rows != list(range(n_rows)):
                    prune_rows(bg, b.rows)
                bg.attrs["reused_from_rows_json"] = json.dumps(b.rows)
        if receptance_part is not None:
            copy_tree(receptance_part, h, "receptance_study")
