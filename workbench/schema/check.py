"""The checker behind every reader (inspect, compare, report, export, results.load): a file is
checked against the declarations of workbench.schema.layout before any of it is used, within
bounded memory, and every problem is named with the HDF5 object it concerns."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import h5py
import numpy as np


from ..errors import RailbenchInputError
from .layout import (FIXED_SIZES, INT_KINDS, MODEL, NUM_KINDS, RECEPTANCE, RECEPTANCE_KINDS, RECEPTANCE_SCALES,
                     RESONANCE_KEYS, RESULTS, ROOT_ATTRS, SCALE_KINDS, SCALES, SCHEMA_VERSION, STRING_KINDS)


MAX_READ_BYTES = 4 * 2**30          # declared (uncompressed) size of all datasets of one file, at least;

                                    # half the machine's memory where that is more (max_read_bytes)
READ_LIMIT_ENV = "RAILBENCH_MAX_READ_BYTES"

MAX_CHUNK_BYTES = 256 * 2**20       # one HDF5 chunk, decompressed

BLOCK_BYTES = 16 * 2**20            # the checker reads datasets in blocks of about this size

MAX_PROBLEMS = 50

_KIND_WORDS = {"OSU": "strings", "iu": "integers", "fiu": "numbers", "f": "floating-point numbers",
               "c": "complex numbers", "fc": "floating-point or complex numbers"}


def max_read_bytes() -> int:
    """The read limit: the environment variable RAILBENCH_MAX_READ_BYTES, else the larger of
    MAX_READ_BYTES and half the physical memory (the readers hold a file's data in memory)."""
    env = os.environ.get(READ_LIMIT_ENV, "").strip()
    if not env:
        try:
            half = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2
        except (AttributeError, ValueError, OSError):
            half = 0
        return max(MAX_READ_BYTES, half)
    try:
        val = int(float(env))
    except (ValueError, OverflowError):
        raise RailbenchInputError(READ_LIMIT_ENV, env, "allowed: a positive number of bytes") from None
    if val <= 0:
        raise RailbenchInputError(READ_LIMIT_ENV, env, "allowed: a positive number of bytes")
    return val


def describe_error(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text if len(text) <= 200 else text[:200] + " ..."


def _what(obj) -> str:
    if isinstance(obj, h5py.Dataset):
        return "dataset"
    if isinstance(obj, h5py.Group):
        return "group"
    return type(obj).__name__


def _blocks(ds: h5py.Dataset):
    """Index tuples covering ``ds`` in blocks of about BLOCK_BYTES, aligned to its chunks."""
    shape = ds.shape
    if shape is None or ds.size == 0:
        return
    if len(shape) == 0:
        yield ()
        return
    item = max(1, ds.dtype.itemsize)
    row = item * math.prod(shape[1:])
    c0 = ds.chunks[0] if ds.chunks else 1
    if row * c0 <= BLOCK_BYTES:
        step = max(1, BLOCK_BYTES // (row * c0)) * c0
        for i in range(0, shape[0], step):
            yield (slice(i, min(i + step, shape[0])),)
    elif ds.chunks:                                   # each chunk <= MAX_CHUNK_BYTES (checked)
        yield from ds.iter_chunks()
    else:                                             # contiguous rows larger than a block
        sub = item * math.prod(shape[2:])
        step = max(1, BLOCK_BYTES // sub)
        for i in range(shape[0]):
            for j in range(0, shape[1], step):
                yield (i, slice(j, min(j + step, shape[1])))


class _Checker:
    """Walks one open file: layout (metadata only), then the size limit, then values (block by
    block). Every problem names the HDF5 object and what is wrong; nothing raises."""

    def __init__(self, h: h5py.File, limit: int):
        self.h = h
        self.limit = limit
        self.problems: list[str] = []
        self.unreadable: set[str] = set()       # datasets whose storage is missing or suspicious
        self.finite: set[str] = set()           # datasets that must hold finite values only
        self.datasets: list[str] = []           # every dataset of the file (for the scan)
        self.declared = 0
        self.no_read = False                    # set when the declared size is above the limit

    def bad(self, where: str, what: str) -> None:
        self.problems.append(f"{where}: {what}")

    # --- objects and attributes ------------------------------------------------------------
    def get(self, grp, name: str, kind: str = "dataset", required: bool = True):
        where = f"{grp.name.rstrip('/')}/{name}"
        try:
            link = grp.get(name, getlink=True)
            if link is None:
                if required:
                    self.bad(where, "missing")
                return None
            if isinstance(link, h5py.ExternalLink):
                self.bad(where, f"is an external link to {link.filename}:{link.path}; result files are self-contained")
                return None
            obj = grp[name]
        except Exception as exc:                 # corrupt metadata: any h5py error
            self.bad(where, f"cannot be opened ({describe_error(exc)}); the file is damaged")
            return None
        want = h5py.Dataset if kind == "dataset" else h5py.Group
        if not isinstance(obj, want):
            self.bad(where, f"is a {_what(obj)}, expected a {kind}")
            return None
        return obj

    def attr(self, obj, key: str, where: str | None = None, required: bool = True):
        """(present, value) of an attribute, strings decoded."""
        where = where or obj.name
        try:
            if key not in obj.attrs:
                if required:
                    self.bad(where, f"attribute {key!r} missing")
                return False, None
            v = obj.attrs[key]
        except Exception as exc:
            self.bad(where, f"attribute {key!r} cannot be read ({describe_error(exc)})")
            return False, None
        if isinstance(v, bytes):
            try:
                v = v.decode()
            except UnicodeDecodeError:
                self.bad(where, f"attribute {key!r} is not UTF-8 text")
                return False, None
        return True, v

    def number_attr(self, obj, key: str, low: float, integer: bool = False, where: str | None = None):
        ok, v = self.attr(obj, key, where)
        if not ok:
            return None
        where = where or obj.name
        arr = np.asarray(v)
        if arr.shape != () or arr.dtype.kind not in NUM_KINDS or not np.isfinite(arr) or float(arr) < low \
                or (integer and float(arr) != int(arr)):
            what = "an integer" if integer else "a finite number"
            self.bad(where, f"attribute {key!r} = {v!r}, allowed: {what} >= {low:g}")
            return None
        return int(arr) if integer else float(arr)

    def json_attr(self, obj, key: str, typ: type, required: bool = False):
        ok, v = self.attr(obj, key, required=required)
        if not ok:
            return None
        try:
            val = json.loads(v)
        except (TypeError, ValueError) as exc:
            self.bad(obj.name, f"attribute {key!r} is not JSON ({describe_error(exc)})")
            return None
        if not isinstance(val, typ):
            self.bad(obj.name, f"attribute {key!r} holds a JSON {type(val).__name__}, expected a JSON "
                     f"{'object' if typ is dict else 'array'}")
            return None
        return val

    def dataset(self, grp, name: str, kinds: str, shape: tuple | None = None, ndim: int | None = None,
                units: str | None = None, dims: tuple | None = None, finite: bool = False, required: bool = True):
        ds = self.get(grp, name, required=required)
        if ds is None:
            return None
        where = ds.name
        try:
            shp, kind = ds.shape, ds.dtype.kind
        except Exception as exc:
            self.bad(where, f"cannot be described ({describe_error(exc)}); the file is damaged")
            return None
        if shp is None:
            self.bad(where, "has no data space (empty)")
            return None
        ok = True
        if kind not in kinds:
            self.bad(where, f"holds data type {ds.dtype}, expected {_KIND_WORDS.get(kinds, kinds)}")
            ok = False
        if shape is not None and shp != shape:
            self.bad(where, f"has shape {shp}, expected {shape}" + (f" for dims {dims}" if dims else ""))
            ok = False
        if ndim is not None and len(shp) != ndim:
            self.bad(where, f"has {len(shp)} dimension(s) (shape {shp}), expected {ndim}")
            ok = False
        if units is not None:
            present, u = self.attr(ds, "units", required=False)
            if u != units:
                self.bad(where, f"units {u!r}, expected {units!r}")
        if not ok:
            self.unreadable.add(where)
            return None
        if finite:
            self.finite.add(where)
        return ds

    def names(self, grp, damaged: bool = True) -> list[str]:
        """The member names of a group, or [] with the problem recorded if it cannot be listed."""
        try:
            return list(grp)
        except Exception as exc:
            self.bad(grp.name, f"cannot be listed ({describe_error(exc)})" + ("; the file is damaged" if damaged else ""))
            return []

    def group(self, grp, name: str, required: bool = True):
        return self.get(grp, name, kind="group", required=required)

    # --- storage and size (metadata only) --------------------------------------------------
    def walk(self) -> None:
        """Every dataset of the file: declared size, storage actually written, no data outside."""
        seen: list[str] = []

        def visit(name, link):
            if isinstance(link, h5py.ExternalLink):
                self.bad("/" + name, f"is an external link to {link.filename}:{link.path}; "
                         "result files are self-contained")
                return None
            if isinstance(link, h5py.SoftLink):
                return None                     # the target is visited under its own name
            seen.append("/" + name)
            return None
        try:
            if hasattr(self.h, "visititems_links"):         # h5py >= 3.11: links, external ones too
                self.h.visititems_links(visit)
            else:
                self.h.visit(lambda name: visit(name, None))
        except Exception as exc:
            self.bad("/", f"the file's object tree cannot be walked ({describe_error(exc)}); the file is damaged")
        for where in seen:
            try:
                obj = self.h[where]
            except Exception as exc:
                self.bad(where, f"cannot be opened ({describe_error(exc)}); the file is damaged")
                continue
            if isinstance(obj, h5py.Dataset):
                self.storage(obj)

    def storage(self, ds: h5py.Dataset) -> None:
        where = ds.name
        try:
            shape, item = ds.shape, ds.dtype.itemsize
            if shape is None:
                return
            nbytes = item * math.prod(shape)
            self.declared += nbytes
            self.datasets.append(where)
            if nbytes == 0:
                return
            if ds.is_virtual:
                self.bad(where, "is a virtual dataset (its data lives in other files); result files are self-contained")
                self.unreadable.add(where)
                return
            if ds.external:
                self.bad(where, "stores its data in external files; result files are self-contained")
                self.unreadable.add(where)
                return
            if ds.chunks:
                cbytes = item * math.prod(ds.chunks)
                if cbytes > MAX_CHUNK_BYTES:
                    self.bad(where, f"chunks of {cbytes} bytes (chunk shape {ds.chunks}), allowed: at most "
                             f"{MAX_CHUNK_BYTES} bytes")
                    self.unreadable.add(where)
                    return
                want = math.prod(-(-s // c) for s, c in zip(shape, ds.chunks))
                have = ds.id.get_num_chunks()
                if have < want:
                    self.bad(where, f"only {have} of its {want} chunks are in the file (declared shape {shape}); "
                             "the file is truncated or crafted")
                    self.unreadable.add(where)
            elif ds.id.get_storage_size() == 0 and ds.id.get_create_plist().get_layout() != h5py.h5d.COMPACT:
                self.bad(where, f"no data is stored (declared shape {shape}); the file is truncated or crafted")
                self.unreadable.add(where)
        except Exception as exc:
            self.bad(where, f"cannot be described ({describe_error(exc)}); the file is damaged")
            self.unreadable.add(where)

    # --- values ----------------------------------------------------------------------------
    def values(self, ds):
        """The whole (small, size-checked) dataset, or None with a problem."""
        if ds is None or self.no_read or ds.name in self.unreadable:
            return None
        try:
            return ds[()]
        except Exception as exc:
            self.bad(ds.name, f"cannot be read ({describe_error(exc)}); the file is damaged")
            self.unreadable.add(ds.name)
            return None

    def strings(self, ds) -> list[str] | None:
        a = self.values(ds)
        if a is None:
            return None
        try:
            return [x.decode() if isinstance(x, bytes) else str(x) for x in np.ravel(a)]
        except UnicodeDecodeError:
            self.bad(ds.name, "holds text that is not UTF-8")
            return None

    def scan(self) -> None:
        """Read every dataset block by block: it must decompress, and the ones marked finite must
        hold finite values only."""
        for where in self.datasets:
            if where in self.unreadable:
                continue
            try:
                ds = self.h[where]
                check = where in self.finite and ds.dtype.kind in "fc"
                for sel in _blocks(ds):
                    a = ds[sel]
                    if check and not np.all(np.isfinite(a)):
                        self.bad(where, "holds non-finite values")
                        break
            except Exception as exc:
                self.bad(where, f"cannot be read ({describe_error(exc)}); the file is damaged")
            if len(self.problems) > MAX_PROBLEMS:
                return

    # --- layouts ---------------------------------------------------------------------------
    def root(self) -> str:
        h = self.h
        for key in ROOT_ATTRS:
            self.attr(h, key, "/")
        ok, ver = self.attr(h, "schema_version", "/", required=False)
        if ok and ver != SCHEMA_VERSION:
            self.bad("/", f"schema_version {ver!r} is not {SCHEMA_VERSION!r}")
        ok, kind = self.attr(h, "kind", "/", required=False)
        kind = kind if ok else "simulation"
        if kind not in ("simulation", "study", "receptance"):
            self.bad("/", f"attribute 'kind' = {kind!r}, allowed: 'simulation', 'study' or 'receptance'")
            return ""
        for key in ("seeds_json", "input_json"):
            self.json_attr(h, key, dict)
        return str(kind)

    def simulation(self, g) -> dict[str, int] | None:
        """A simulate file's layout (the root, or one batch group of a study); returns its sizes."""
        sizes = {}
        for s in SCALES:
            ds = self.dataset(g, s, SCALE_KINDS[s], ndim=1)
            if ds is not None:
                sizes[s] = ds.shape[0]
        if len(sizes) < len(SCALES):
            return None
        base = g.name.rstrip("/")
        for s, allowed in FIXED_SIZES.items():
            if sizes[s] not in allowed:
                self.bad(f"{base}/{s}", f"has {sizes[s]} entries, allowed: {' or '.join(map(str, allowed))}")
                return None
        if sizes["variant"] < 1:
            self.bad(f"{base}/variant", "is empty, allowed: at least one variant")
            return None
        if sizes["time"] < 2:
            self.bad(f"{base}/time", f"has {sizes['time']} samples, allowed: at least 2")
            return None
        m = self.group(g, "model")
        if m is not None:
            vals = {}
            for key, low, integer in (("time_step_s", 1e-300, False), ("rail_length_m", 1e-300, False),
                                      ("n_modes", 0, True), ("n_sleepers", 1, True),
                                      ("sleeper_spacing_m", 1e-300, False), ("decimation", 1, True),
                                      ("output_rate_Hz", 1e-300, False), ("n_steps", 1, True)):
                vals[key] = self.number_attr(m, key, low, integer)
            if vals["n_steps"] is not None and vals["decimation"] is not None:
                want = vals["n_steps"] // vals["decimation"] + 1
                if sizes["time"] != want:
                    self.bad(f"{base}/time", f"has {sizes['time']} samples, but /model declares n_steps = "
                             f"{vals['n_steps']} and decimation = {vals['decimation']}: expected {want}")
        res = self.group(g, "results")
        for grp, table in ((res, RESULTS), (m, MODEL)):
            if grp is None:
                continue
            for name, (dims, units, _) in table.items():
                want = tuple(sizes[d] for d in dims)
                self.dataset(grp, name, NUM_KINDS, shape=want, units=units, dims=dims, finite=True)
        vt = self.group(g, "variant_table")
        if vt is not None:
            for name in self.names(vt):
                if name == "_config_json":
                    continue
                ds = self.dataset(vt, name, NUM_KINDS + STRING_KINDS + "b", shape=(sizes["variant"],))
                if ds is not None and not self.attr(ds, "units", required=False)[0]:
                    self.bad(ds.name, "has no units")
            cfg = self.dataset(vt, "_config_json", STRING_KINDS, shape=(sizes["variant"],))
            self._configs(cfg)
        return sizes

    def _configs(self, ds) -> None:
        for i, text in enumerate(self.strings(ds) or []):
            try:
                cfg = json.loads(text)
                ok = isinstance(cfg, dict) and isinstance(cfg.get("rail"), dict) and \
                    isinstance(cfg["rail"].get("model"), str)
            except ValueError:
                ok = False
            if not ok:
                self.bad(ds.name, f"row {i} is not a JSON object with rail.model")
                return

    def time_axis(self, g) -> None:
        ds = self.get(g, "time", required=False)
        t = self.values(ds) if isinstance(ds, h5py.Dataset) and ds.dtype.kind == "f" else None
        if t is not None and t.ndim == 1 and (not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0)):
            self.bad(ds.name, "must be finite and strictly increasing")

    def receptance(self, g) -> None:
        sizes = {}
        for s, kinds in RECEPTANCE_SCALES.items():
            ds = self.dataset(g, s, kinds, ndim=1)
            if ds is not None:
                sizes[s] = ds.shape[0]
        if len(sizes) < len(RECEPTANCE_SCALES):
            return
        base = g.name.rstrip("/")
        if sizes["model"] < 1 or sizes["frequency"] < 2:
            self.bad(f"{base}/frequency", f"{sizes['model']} model(s) and {sizes['frequency']} frequencies, "
                     "allowed: at least 1 and 2")
            return
        rg = self.group(g, "receptance")
        if rg is not None:
            for name, (dims, units, _) in RECEPTANCE.items():
                self.dataset(rg, name, RECEPTANCE_KINDS[name], shape=tuple(sizes[d] for d in dims), units=units,
                             dims=dims)
        res = self.group(g, "resonances")
        if res is not None:
            for name in RESONANCE_KEYS:
                self.dataset(res, name, "f", shape=(sizes["model"],))
            for name in [k for k in self.names(res) if k not in RESONANCE_KEYS]:
                self.dataset(res, name, "f", shape=(sizes["model"],))
        mds = self.get(g, "model", required=False)
        if isinstance(mds, h5py.Dataset):
            names = self.json_attr(mds, "model_names", list)
            if names is not None and (len(names) != sizes["model"] or not all(isinstance(x, str) for x in names)):
                self.bad(mds.name, f"attribute 'model_names' must list {sizes['model']} names")
        fds = self.get(g, "frequency", required=False)
        f = self.values(fds)
        if f is not None and (not np.all(np.isfinite(f)) or np.any(np.diff(f) <= 0)):
            self.bad(fds.name, "must be finite and strictly increasing")

    def study(self) -> None:
        h = self.h
        for key in ("study_name", "study_hash", "study_kind"):
            self.attr(h, key, "/")
        ok, sk = self.attr(h, "study_kind", "/", required=False)
        if ok and sk not in ("simulation", "receptance"):
            self.bad("/", f"attribute 'study_kind' = {sk!r}, allowed: 'simulation' or 'receptance'")
        ok, ma = self.attr(h, "model_axis", "/", required=False)
        if ok and not isinstance(ma, str):
            self.bad("/", f"attribute 'model_axis' = {ma!r}, allowed: text")
        self._compare_settings(self.json_attr(h, "compare_json", dict))
        self._paper(self.json_attr(h, "paper_json", dict))
        axes = self.json_attr(h, "axes_json", list)
        if axes is not None and not all(isinstance(a, dict) and isinstance(a.get("name"), str) for a in axes):
            self.bad("/", "attribute 'axes_json' must list objects with a name")
        sv = self.dataset(h, "study_variant", STRING_KINDS, ndim=1)
        vt = self.group(h, "variant_table")
        if sv is None or vt is None:
            return
        n = sv.shape[0]
        labels = self.strings(sv)

        def col(name, obj):
            if isinstance(obj, h5py.Dataset):
                if not self.attr(obj, "units", required=False)[0]:
                    self.bad(obj.name, "has no units")
                if obj.shape != (n,):
                    self.bad(obj.name, f"has shape {obj.shape}, expected ({n},)")
                    self.unreadable.add(obj.name)
        try:
            vt.visititems(col)
        except Exception as exc:
            self.bad(vt.name, f"cannot be walked ({describe_error(exc)}); the file is damaged")
        lv = self.group(vt, "levels", required=False)
        if lv is not None:
            for a in self.names(lv, damaged=False):
                self.strings(self.dataset(lv, a, STRING_KINDS, shape=(n,)))
        self.dataset(vt, "rail.model", STRING_KINDS, shape=(n,))
        batch = self.strings(self.dataset(vt, "batch", STRING_KINDS, shape=(n,)))
        rows = self.values(self.dataset(vt, "batch_row", INT_KINDS, shape=(n,)))
        if batch is not None and rows is not None:
            bg = self.group(h, "batches", required=any(batch))
            for b in sorted(set(x for x in batch if x)):
                if "/" in b or b in (".", ".."):
                    self.bad("/variant_table/batch", f"batch name {b!r} is not a plain group name")
                    continue
                g = self.group(bg, b) if bg is not None else None
                if g is None:
                    continue
                sizes = self.simulation(g)
                self.time_axis(g)
                if sizes is None:
                    continue
                for i, (x, r) in enumerate(zip(batch, rows)):
                    if x == b and not 0 <= int(r) < sizes["variant"]:
                        lb = labels[i] if labels and i < len(labels) else i
                        self.bad("/variant_table/batch_row", f"row {i} ({lb!r}) = {int(r)} points outside "
                                 f"{g.name} (allowed: 0 .. {sizes['variant'] - 1})")
                        break
        rs = self.group(h, "receptance_study", required=(sk == "receptance"))
        if rs is not None:
            self.receptance(rs)
            ri = self.dataset(vt, "receptance_index", INT_KINDS, shape=(n,), required=False)
            idx = self.values(ri)
            mds = self.get(rs, "model", required=False)
            if idx is not None and isinstance(mds, h5py.Dataset) and mds.shape:
                if np.any(idx < -1) or np.any(idx >= mds.shape[0]):
                    self.bad(ri.name, f"holds indices outside -1 .. {mds.shape[0] - 1}")

    def _compare_settings(self, cs: dict | None) -> None:
        if not cs:
            return
        where = "/"
        checks = {"baseline": lambda v: v is None or isinstance(v, str),
                  "wheel": lambda v: isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 4,
                  "window": lambda v: isinstance(v, str),
                  "outputs": lambda v: isinstance(v, list) and all(isinstance(x, str) for x in v),
                  "third_octave_Hz": lambda v: isinstance(v, list) and len(v) == 2 and all(
                      isinstance(x, (int, float)) and not isinstance(x, bool) for x in v),
                  "bands": lambda v: isinstance(v, dict) and all(
                      isinstance(b, list) and len(b) == 2 and all(isinstance(x, (int, float)) and
                                                                  not isinstance(x, bool) for x in b)
                      for b in v.values())}
        for key, ok in checks.items():
            if key in cs and not ok(cs[key]):
                self.bad(where, f"attribute 'compare_json' key {key!r} = {cs[key]!r} has the wrong type")

    def _paper(self, paper: dict | None) -> None:
        if not paper:
            return
        claims = paper.get("claims", [])
        if not isinstance(claims, list):
            self.bad("/", "attribute 'paper_json' key 'claims' must be a list")
            return
        num = ("paper", "tolerance", "min_effect")
        for i, c in enumerate(claims):
            ok = isinstance(c, dict) and isinstance(c.get("claim"), str) and isinstance(c.get("metric", ""), str) \
                and isinstance(c.get("case", {}), dict) and all(
                    c.get(k) is None or (isinstance(c[k], (int, float)) and not isinstance(c[k], bool)) for k in num)
            if not ok:
                self.bad("/", f"attribute 'paper_json' claim {i} is not an object with claim, metric and numbers")
                return

    def run(self) -> list[str]:
        kind = self.root()
        self.walk()
        if self.declared > self.limit:          # named first; layout checks still run, on metadata only
            self.problems.insert(0, f"/: its datasets declare {self.declared} bytes, allowed: at most "
                                    f"{self.limit} bytes (lift with the environment variable {READ_LIMIT_ENV})")
            self.no_read = True
        if kind == "simulation":
            self.simulation(self.h)
            self.time_axis(self.h)
        elif kind == "study":
            self.study()
        elif kind == "receptance":
            self.receptance(self.h)
            self.json_attr(self.h, "end_ratio_json", dict)
            self.json_attr(self.h, "solver_json", dict)           # optional: files before 2026-12-18 lack it
        if len(self.problems) <= MAX_PROBLEMS and not self.no_read:
            self.scan()
        return list(dict.fromkeys(self.problems))


def check_file(path: str | Path) -> list[str]:
    """The schema and integrity check behind every reader (inspect, compare, report, export,
    workbench.schema.results.load): a list of problems, each naming the HDF5 object and what is wrong
    (empty when the file conforms). Shapes are checked against the axes the file declares and the
    declared size against the read limit before any data is read; data are then read block by
    block (decompression, finiteness), so memory stays bounded. Never raises."""
    try:
        limit = max_read_bytes()
    except RailbenchInputError as exc:
        return [str(exc)]
    try:
        h = h5py.File(path, "r")
    except Exception as exc:
        return [f"cannot open as HDF5: {describe_error(exc)}"]
    try:
        with h:
            return _Checker(h, limit).run()
    except Exception as exc:                                     # last line of defence
        return [f"/: the file cannot be checked ({type(exc).__name__}: {describe_error(exc)}); the file is damaged"]


def require_valid(path: str | Path, field: str = "FILE") -> Path:
    """check_file, raising RailbenchInputError (naming the file and the first problems) unless the
    file conforms."""
    path = Path(path)
    if not path.is_file():
        raise RailbenchInputError(field, str(path), "must be an existing railbench result file (HDF5)")
    problems = check_file(path)
    if problems:
        more = f"; and {len(problems) - 3} more (railbench inspect lists them)" if len(problems) > 3 else ""
        raise RailbenchInputError(field, str(path), "must be a railbench result file that passes railbench inspect",
                                  "; ".join(problems[:3]) + more)
    return path
