"""Export a result file for post-processing elsewhere: CSV (one file per variant, header row with
units), one NPZ archive, one MATLAB file (same arrays as structs) or a netCDF-4 copy (every group,
named dimensions, units; complex values split into _real / _imag). Reads the HDF5 file through
``workbench.schema.results`` (netCDF: through xarray, after the same checker).

CSV layout (``<out>/<stem>/``):

* ``<safe variant label>.csv``: ``time [s]``, wheel-rail force, rail displacement and acceleration
  under each wheel, every vehicle DOF's displacement and acceleration, and the rail (head layer)
  displacement and acceleration at the observation points; values written with 17 significant
  digits (round-trip exact);
* ``variants.csv``: the variant table (label, model, every column, units in the header);
* ``receptance.csv`` (when the file holds receptances): frequency, |point receptance| and phase
  per model and drive point.

NPZ layout (``<out>/<stem>.npz``): ``<safe label>/time_s``, ``<safe label>/<result name>`` (the
HDF5 result arrays of that variant, same shape), ``<safe label>/model/<name>``, ``variants/<column>``,
``receptance/...`` and ``units``: a JSON string mapping every array name to its unit.
"""

from __future__ import annotations

import csv
import io
import json
import re
from pathlib import Path

import numpy as np

from ..errors import RailbenchInputError
from .files import atomic_write_bytes, staged_files, temp_name

FORMATS = ("csv", "npz", "mat", "netcdf")
OBSERVATION_POINTS = ("mid_span", "above_sleeper")   # order of /observation_point in every result file
RESERVED = {"variants", "receptance", "units"}


# ------------------------------------------------------------------------------------------
# Shared helpers (also used by workbench.report.report)
# ------------------------------------------------------------------------------------------
def safe_name(label: str) -> str:
    """A file-name-safe version of a variant label (letters, digits, . _ = + -)."""
    s = re.sub(r"[^A-Za-z0-9._=+-]+", "_", str(label)).strip("._")
    return s or "variant"


def safe_names(labels: list[str]) -> list[str]:
    """safe_name of each label, made unique (suffix _2, _3, ...) and never a reserved name."""
    out, used = [], set(RESERVED)
    for lb in labels:
        base = safe_name(lb)
        name, k = base, 1
        while name.lower() in used:
            k += 1
            name = f"{base}_{k}"
        used.add(name.lower())
        out.append(name)
    return out


def _study_labels_from_file(rf) -> list[str]:
    import h5py
    try:
        with h5py.File(rf.path, "r") as h:
            if "study_variant" not in h:
                return []
            return [x.decode() if isinstance(x, bytes) else str(x) for x in h["study_variant"][()]]
    except (OSError, KeyError, ValueError) as exc:
        raise RailbenchInputError("FILE", str(rf.path), "must be a readable railbench result file",
                                  f"/study_variant: {exc}") from None


def variant_table_rows(rf) -> tuple[list[str], list[str], list[list]]:
    """(header names, units, rows) of the variant table: label, model, then every column of
    ``rf.variant_table`` in file order. Rows are in file order (study order for study files)."""
    cols = list(rf.variant_table)
    n = len(next(iter(rf.variant_table.values()))[0]) if cols else len(rf.variants)
    if len(rf.variants) == n:
        labels = [v.label for v in rf.variants]
        models = [v.group_label(rf.model_axis) for v in rf.variants]
    else:                       # receptance-only or incomplete study: rows without time-domain results
        labels = _study_labels_from_file(rf) if rf.kind == "study" else []
        if len(labels) != n:
            labels = [f"#{i + 1}" for i in range(n)]
        by_label = {v.label: v.group_label(rf.model_axis) for v in rf.variants}
        rm = rf.variant_table.get("rail.model", ([""] * n, "-"))[0]
        models = [by_label.get(lb, str(rm[i])) for i, lb in enumerate(labels)]
    header = ["label", "model"] + cols
    units = ["-", "-"] + [rf.variant_table[c][1] for c in cols]
    rows = []
    for i in range(n):
        row = [labels[i], models[i]]
        for c in cols:
            x = rf.variant_table[c][0][i]
            row.append(x.item() if isinstance(x, np.generic) else x)
        rows.append(row)
    return header, units, rows


def _with_unit(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit and unit != "-" else name


def _check_targets(paths: list[Path], overwrite: bool) -> None:
    for p in paths:
        if p.is_dir():
            raise RailbenchInputError("--out", str(p), "is a folder; cannot write a file there")
        if p.exists() and not overwrite:
            raise RailbenchInputError("--out", str(p), "file exists; pass --overwrite to replace it")


# ------------------------------------------------------------------------------------------
# Columns of one variant
# ------------------------------------------------------------------------------------------
def variant_columns(v) -> tuple[list[str], np.ndarray]:
    """(header names with units, [T, C] float array) of one variant's CSV."""
    from ..model.vehicle import DOF_NAMES, DOF_UNITS
    R, U = v.results, v.units
    names, cols = ["time [s]"], [v.time_s]
    for out in ("wheel_rail_force", "rail_displacement_under_wheel", "rail_acceleration_under_wheel"):
        a = R[out]
        for k in range(a.shape[1]):
            names.append(f"{out}_wheel{k + 1} [{U[out]}]")
            cols.append(a[:, k])
    for key, suffix, du in (("vehicle_displacement", "displacement", ""), ("vehicle_acceleration", "acceleration",
                                                                           "/s^2")):
        a = R[key]
        for i, dof in enumerate(DOF_NAMES):
            names.append(f"{dof}_{suffix} [{DOF_UNITS[i]}{du}]")
            cols.append(a[:, i])
    for key, what in (("rail_displacement_at_observation", "rail_displacement"),
                      ("rail_acceleration_at_observation", "rail_acceleration")):
        a = R[key]                                   # [T, layer, observation point]; layer 0 = head / rail
        for j in range(a.shape[2]):
            pt = OBSERVATION_POINTS[j] if a.shape[2] == len(OBSERVATION_POINTS) else f"observation{j + 1}"
            names.append(f"{what}_{pt} [{U[key]}]")
            cols.append(a[:, 0, j])
    return names, np.column_stack([np.asarray(c, dtype=float) for c in cols])


def _csv_bytes(header: list[str], data: np.ndarray | None = None, rows: list[list] | None = None) -> bytes:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    if data is not None:
        np.savetxt(buf, data, fmt="%.17g", delimiter=",")
    for r in rows or []:
        w.writerow([repr(x) if isinstance(x, float) else x for x in r])
    return buf.getvalue().encode()


def _receptance_csv(rec) -> bytes:
    header, cols = ["frequency [Hz]"], [rec.freqs_Hz]
    for i, lb in enumerate(rec.labels):
        for d, dn in enumerate(rec.drive_names):
            H = rec.point_m_per_N[i, d]
            header += [f"|point receptance| {lb} {dn} [m/N]", f"phase {lb} {dn} [rad]"]
            cols += [np.abs(H), np.angle(H)]
    return _csv_bytes(header, np.column_stack(cols))


# ------------------------------------------------------------------------------------------
# Export
# ------------------------------------------------------------------------------------------
def export(h5_path: str | Path, fmt: str, out_dir: str | Path, overwrite: bool = False) -> list[Path]:
    """Write ``h5_path`` as CSV files under ``<out_dir>/<stem>/`` or as ``<out_dir>/<stem>.npz``;
    returns the written paths. Refuses to replace existing files unless ``overwrite``."""
    from .results import load
    from .files import check_writable_folder
    if fmt not in FORMATS:
        raise RailbenchInputError("--format", fmt, "allowed: one of " + ", ".join(repr(f) for f in FORMATS))
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise RailbenchInputError("--out", str(out_dir), "must be a folder")
    check_writable_folder(out_dir, "--out", out_dir)              # before reading anything
    rf = load(h5_path)                                            # the one checker, then the data
    stem = Path(h5_path).stem
    names = safe_names(rf.labels())
    if fmt == "csv":
        return _export_csv(rf, out_dir / stem, names, overwrite)
    if fmt == "mat":
        return [_export_mat(rf, out_dir / f"{stem}.mat", names, overwrite)]
    if fmt == "netcdf":
        return [_export_netcdf(Path(h5_path), out_dir / f"{stem}.nc", overwrite)]
    return [_export_npz(rf, out_dir / f"{stem}.npz", names, overwrite)]


def _export_csv(rf, folder: Path, names: list[str], overwrite: bool) -> list[Path]:
    from .files import check_writable_folder
    files: dict[Path, object] = {}
    for v, nm in zip(rf.variants, names):
        files[folder / f"{nm}.csv"] = v
    if rf.variant_table or rf.variants:
        files[folder / "variants.csv"] = "variants"
    if rf.receptance is not None:
        files[folder / "receptance.csv"] = "receptance"
    targets = list(files)
    if folder.exists() and not folder.is_dir():
        raise RailbenchInputError("--out", str(folder), "must be a folder")
    _check_targets(targets, overwrite)
    manifest = folder / CSV_MANIFEST
    stale = sorted(n for n in set(_read_manifest(manifest)) - {p.name for p in targets} if (folder / n).exists())
    if stale and not overwrite:
        raise RailbenchInputError("--out", str(folder), "holds another export of a file of this name "
                                  f"({', '.join(stale[:3])}{' ...' if len(stale) > 3 else ''}); pass "
                                  "--overwrite to replace it")
    check_writable_folder(folder, "--out", folder)
    folder.mkdir(parents=True, exist_ok=True)
    with staged_files("--out", folder) as written:     # renamed only when all are written
        for p, what in files.items():
            if what == "variants":
                header, units, rows = variant_table_rows(rf)
                data = _csv_bytes([_with_unit(h, u) for h, u in zip(header, units)], rows=rows)
            elif what == "receptance":
                data = _receptance_csv(rf.receptance)
            else:
                header, arr = variant_columns(what)
                data = _csv_bytes(header, arr)
            tmp = temp_name(p)
            written.append((tmp, p))
            tmp.write_bytes(data)
        tmp = temp_name(manifest)
        written.append((tmp, manifest))
        tmp.write_text(json.dumps(sorted(p.name for p in targets)))
    # an overwrite removes what the previous export into the folder wrote and this one does not
    # (the variants of another file of the same name), never a file the exports did not make
    for name in stale:
        (folder / name).unlink(missing_ok=True)
    return targets


CSV_MANIFEST = ".railbench-export.json"     # the names the last CSV export into the folder wrote


def _read_manifest(path: Path) -> list[str]:
    try:
        names = json.loads(path.read_text())
    except (OSError, ValueError):
        return []
    return [n for n in names if isinstance(n, str) and "/" not in n and n.endswith(".csv")] \
        if isinstance(names, list) else []


def _flat_arrays(rf, names: list[str]) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Every array of the file under a slash-separated key, and the unit of each key."""
    from .layout import MODEL
    arrays: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}

    def put(key: str, a, unit: str) -> None:
        arrays[key] = np.asarray(a)
        units[key] = unit

    for v, nm in zip(rf.variants, names):
        put(f"{nm}/time_s", v.time_s, "s")
        put(f"{nm}/label", np.array(v.label), "-")
        for k, a in v.results.items():
            put(f"{nm}/{k}", a, v.units.get(k, "-"))
        for k, a in v.model.items():
            put(f"{nm}/model/{k}", a, MODEL.get(k, ((), "-"))[1])
    if rf.variant_table or rf.variants:
        header, vunits, rows = variant_table_rows(rf)
        for j, (h, u) in enumerate(zip(header, vunits)):
            col = [r[j] for r in rows]
            if all(isinstance(x, (int, float, np.number)) and not isinstance(x, bool) for x in col) and col:
                arr = np.array(col)
            else:
                arr = np.array([str(x) for x in col])
            put(f"variants/{h}", arr, u)
    rec = rf.receptance
    if rec is not None:
        put("receptance/label", np.array(rec.labels), "-")
        put("receptance/model_name", np.array(rec.model_names), "-")
        put("receptance/drive_point", np.array(rec.drive_names), "-")
        put("receptance/frequency_Hz", rec.freqs_Hz, "Hz")
        put("receptance/point_receptance", rec.point_m_per_N, "m/N")
        put("receptance/foot_point_receptance", rec.foot_point_m_per_N, "m/N")
        put("receptance/transfer_position_m", rec.transfer_x_m, "m")
        put("receptance/transfer_receptance", rec.transfer_m_per_N, "m/N")
        put("receptance/band_centre_Hz", rec.band_centres_Hz, "Hz")
        put("receptance/decay_rate", rec.decay_dB_per_m, "dB/m")
        for k, a in rec.resonances.items():
            put(f"receptance/resonances/{k}", a, "Hz")
    return arrays, units


def _export_npz(rf, path: Path, names: list[str], overwrite: bool) -> Path:
    from .files import check_writable_folder
    _check_targets([path], overwrite)
    check_writable_folder(path.parent, "--out", path.parent)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays, units = _flat_arrays(rf, names)
    arrays["units"] = np.array(json.dumps(units, sort_keys=True))
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())
    return path


def _mat_key(k: str) -> str:
    """A MATLAB field name: letters, digits and _, starting with a letter, <= 63 characters."""
    k = re.sub(r"[^A-Za-z0-9_]", "_", k)
    if not k or not k[0].isalpha():
        k = "v_" + k
    return k[:63]


def _export_mat(rf, path: Path, names: list[str], overwrite: bool) -> Path:
    """MATLAB file (scipy.io.savemat, format 5): one struct per variant (``time_s``, the result
    arrays, ``model``), ``variants``, ``receptance``, and ``units`` (JSON text: unit of every
    array by its slash-separated name, as in the NPZ export). MATLAB field names allow only
    letters, digits and _ (<= 63 characters): names that differ only outside that alphabet get
    suffixes _2, _3, ... so that no variant is lost, and ``names`` (JSON text) maps every renamed
    array's slash-separated name to its dotted MATLAB path."""
    import scipy.io
    from .files import check_writable_folder
    _check_targets([path], overwrite)
    check_writable_folder(path.parent, "--out", path.parent)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays, units = _flat_arrays(rf, names)
    tree: dict = {}
    renamed: dict[tuple[int, str], str] = {}      # (id of the parent struct, name) -> its MATLAB name
    mat_path: dict[str, str] = {}
    for key, a in arrays.items():
        cur, out = tree, []
        segs = key.split("/")
        for i, seg in enumerate(segs):
            mk = renamed.get((id(cur), seg))
            if mk is None:               # MATLAB names are a narrower alphabet: keep them unique
                base = _mat_key(seg)
                mk, k = base, 1
                taken = {v.lower() for (pid, _), v in renamed.items() if pid == id(cur)} | {"units", "names"}
                while mk.lower() in taken:
                    k += 1
                    mk = f"{base[:63 - len(str(k)) - 1]}_{k}"
                renamed[(id(cur), seg)] = mk
            out.append(mk)
            if i < len(segs) - 1:
                cur = cur.setdefault(mk, {})
            else:
                cur[mk] = a
        mat_path[key] = ".".join(out)
    tree["units"] = json.dumps(units, sort_keys=True)
    tree["names"] = json.dumps({k: v for k, v in mat_path.items() if k.replace("/", ".") != v}, sort_keys=True)
    buf = io.BytesIO()
    scipy.io.savemat(buf, tree, do_compression=True, long_field_names=True)
    atomic_write_bytes(path, buf.getvalue())
    return path


def _export_netcdf(h5_path: Path, path: Path, overwrite: bool) -> Path:
    """netCDF-4 copy of the whole file (every group, named dimensions, units), written through
    xarray; complex receptances become ``<name>_real`` / ``<name>_imag`` (netCDF has no complex
    type)."""
    import warnings

    import xarray as xr

    from .files import check_writable_folder
    _check_targets([path], overwrite)
    check_writable_folder(path.parent, "--out", path.parent)
    path.parent.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        src = xr.open_datatree(h5_path, engine="h5netcdf")
    try:
        nodes = {}
        for node in src.subtree:
            ds = node.to_dataset().load()
            for name in list(ds.variables):
                if np.iscomplexobj(ds[name].values):
                    v = ds[name]
                    ds[f"{name}_real"] = v.real.assign_attrs(v.attrs)
                    ds[f"{name}_imag"] = v.imag.assign_attrs(v.attrs)
                    ds = ds.drop_vars(name)
            nodes[node.path] = ds
    finally:
        src.close()
    out = xr.DataTree.from_dict(nodes)
    with staged_files("--out", path) as written:
        tmp = temp_name(path)
        written.append((tmp, path))
        out.to_netcdf(tmp, engine="h5netcdf")
    return path
