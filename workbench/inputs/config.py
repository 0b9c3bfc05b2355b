"""Run configuration files (TOML) -> a list of :class:`RunConfig` variants.

Layout of a configuration file::

    [run]          speed_km_per_h or speed_m_per_s, duration_s, time_step_s, output_rate_Hz, ...
    [vehicle]      file = "data/vehicle/seed_table1.toml" and/or inline fields
    [track]        file = "data/track/zhai_ballasted.toml" and/or inline fields
    [rail]         file = ... ; model = "modal-double-timoshenko" ; [rail.head] [rail.foot] [rail.web]
    [contact]      tread, wheel_radius_m
    [excitation]   kind = "harmonic", wavelength_m, depth_m, start_m, n_periods
    [[variants]]   label = "soft pads"; set = { "track.pad_stiffness_N_per_m" = 4e7 }
    [sweep]        "track.pad_stiffness_N_per_m" = [4e7, 6e7, 1e8]   (Cartesian product)

``file`` paths are resolved relative to the configuration file, then to the repository root.
Inline fields override the file's. Every value is checked (name, type, range) before any run.
"""

from __future__ import annotations

import copy
import itertools
import math
import tomllib
from pathlib import Path
from typing import Any

from ..errors import RailbenchInputError
from .params import SECTION_TYPES, RunConfig, build, with_override

from .resources import REPO_ROOT, shipped  # noqa: E402  (data/ and studies/ wherever installed)
TOP_LEVEL = set(SECTION_TYPES) | {"variants", "sweep", "name", "description"}


MAX_VARIANTS = 4096          # variants of one configuration or study (counted before expanding)


def _resolve(path_text: str, base: Path, where: str = "file") -> Path:
    if not isinstance(path_text, str) or not path_text or "\0" in path_text:
        raise RailbenchInputError(where, path_text, "must be the path (text) of a TOML file")
    for cand in (base / path_text, shipped(path_text), REPO_ROOT / path_text, Path(path_text)):
        if cand is not None and cand.is_file():
            return cand.resolve()
    raise RailbenchInputError(where, path_text, "must name an existing TOML file",
                              f"looked in {base} and {REPO_ROOT}")


def _merge(dst: dict, src: dict) -> dict:
    for k, v in src.items():
        if isinstance(v, dict) and isinstance(dst.get(k), dict):
            _merge(dst[k], v)
        else:
            dst[k] = copy.deepcopy(v)
    return dst


def load_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise RailbenchInputError(str(path), "<file>", "must be a readable TOML file", exc.strerror or str(exc)) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RailbenchInputError(str(path), "<file>", "must be UTF-8 text (TOML)",
                                  f"byte {exc.start} is not UTF-8") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RailbenchInputError(str(path), "<file>", "must be valid TOML", str(exc)) from None


def _expand_files(table: dict, base: Path, where: str) -> dict:
    """Replace ``file = ...`` keys (also in nested tables) by the file's content, then overlay."""
    out: dict = {}
    if "file" in table:
        fpath = _resolve(table["file"], base, f"{where}.file")
        content = load_toml(fpath)
        out = _expand_files(content, fpath.parent, where)
    for k, v in table.items():
        if k == "file":
            continue
        if isinstance(v, dict):
            out[k] = _merge(out.get(k, {}) if isinstance(out.get(k), dict) else {},
                            _expand_files(v, base, f"{where}.{k}"))
        else:
            out[k] = v
    return out


def resolve_document(doc: dict, base: Path) -> dict:
    """Expand file references so that the result is a self-contained input (stored in HDF5)."""
    unknown = sorted(set(doc) - TOP_LEVEL)
    if unknown:
        raise RailbenchInputError(unknown[0], doc[unknown[0]],
                                  "unknown section; allowed: " + ", ".join(sorted(TOP_LEVEL)))
    for key in ("name", "description"):
        if key in doc and not isinstance(doc[key], str):
            raise RailbenchInputError(key, doc[key], "must be text")
    out = {}
    for k, v in doc.items():
        out[k] = _expand_files(v, base, k) if isinstance(v, dict) and k in SECTION_TYPES else copy.deepcopy(v)
    run = out.get("run", {})
    if isinstance(run, dict) and "speed_km_per_h" in run:
        if "speed_m_per_s" in run:
            raise RailbenchInputError("run.speed_km_per_h", run["speed_km_per_h"],
                                      "give either speed_km_per_h or speed_m_per_s, not both")
        run["speed_m_per_s"] = speed_from_km_per_h(run.pop("speed_km_per_h"), "run.speed_km_per_h")
    from .excitation import resolve_paths
    resolve_paths(out, base, REPO_ROOT)
    return out


def speed_from_km_per_h(kmh, field: str) -> float:
    """A speed given in km/h -> m/s, checked against run.speed_m_per_s's range in the unit typed."""
    from .params import RunParams
    hi_kmh = RunParams.__dataclass_fields__["speed_m_per_s"].metadata["le"] * 3.6
    if isinstance(kmh, bool) or not isinstance(kmh, (int, float)):
        raise RailbenchInputError(field, kmh, f"must be a number; allowed: >= 0 and <= {hi_kmh:g} [km/h]", "not numeric")
    if not (math.isfinite(kmh) and 0.0 <= kmh <= hi_kmh):   # echo the unit the user typed
        raise RailbenchInputError(field, kmh, f"allowed: >= 0 and <= {hi_kmh:g} [km/h]")
    return float(kmh) / 3.6


def _override(cfg: RunConfig, dotted: str, value, where: str) -> RunConfig:
    """with_override, also for the speed in km/h (as [run] accepts it)."""
    if dotted == "run.speed_km_per_h":
        return with_override(cfg, "run.speed_m_per_s", speed_from_km_per_h(value, where))
    return with_override(cfg, dotted, value)


def base_config(doc: dict, label: str = "base") -> RunConfig:
    for sec in SECTION_TYPES:
        if sec not in doc and sec not in ("excitation", "contact"):
            raise RailbenchInputError(sec, None, f"missing section: [{sec}] is required")
    parts = {sec: build(cls, doc.get(sec, {}), sec) for sec, cls in SECTION_TYPES.items()}
    return RunConfig(label=label, **parts)


def expand_variants(doc: dict, base: RunConfig) -> list[RunConfig]:
    variants: list[RunConfig] = []
    explicit = doc.get("variants", [])
    sweep = doc.get("sweep", {})
    if not isinstance(explicit, list):
        raise RailbenchInputError("variants", explicit, "must be an array of tables [[variants]]")
    seeds = [base]
    if explicit:
        seeds = []
        for i, var in enumerate(explicit):
            if not isinstance(var, dict):
                raise RailbenchInputError(f"variants[{i}]", var, "must be a table")
            bad = sorted(set(var) - {"label", "set"})
            if bad:
                raise RailbenchInputError(f"variants[{i}].{bad[0]}", var[bad[0]],
                                          "unknown key; allowed: label, set")
            label = var.get("label", f"v{i}")
            check_label(label, f"variants[{i}].label")
            sets = var.get("set", {})
            if not isinstance(sets, dict):
                raise RailbenchInputError(f"variants[{i}].set", sets, "must be a table of dotted paths to values")
            cfg = base
            for path, value in sets.items():
                cfg = _override(cfg, path, value, f"variants[{i}].set.{path}")
            seeds.append(_relabel(cfg, str(label)))
    if not sweep:
        return seeds
    if not isinstance(sweep, dict):
        raise RailbenchInputError("sweep", sweep, "must be a table of dotted paths to lists")
    keys = list(sweep)
    for k in keys:
        if not isinstance(sweep[k], list) or not sweep[k]:
            raise RailbenchInputError(f"sweep.{k}", sweep[k], "must be a non-empty list of values")
    count = len(seeds) * math.prod(len(sweep[k]) for k in keys)
    if count > MAX_VARIANTS:
        raise RailbenchInputError("sweep", {k: len(sweep[k]) for k in keys}, f"gives {count} variants "
                                  f"({len(seeds)} x " + " x ".join(str(len(sweep[k])) for k in keys)
                                  + f"); allowed: <= {MAX_VARIANTS} per configuration")
    for seed in seeds:
        for combo in itertools.product(*(sweep[k] for k in keys)):
            cfg = seed
            for k, val in zip(keys, combo):
                cfg = _override(cfg, k, val, f"sweep.{k}")
            tag = ",".join(f"{k.split('.')[-1]}={number_label(val)}" for k, val in zip(keys, combo))
            variants.append(_relabel(cfg, f"{seed.label}[{tag}]" if seed.label != "base" else tag))
    return variants


def number_label(v) -> str:
    """Label text of a swept value: %g where it reads back as the same number, else the shortest
    round-trip repr, so that distinct values never share a label (4e+07 vs 40000001.0)."""
    if isinstance(v, float):
        short = f"{v:g}"
        return short if float(short) == v else repr(v)
    return str(v)


def check_label(label, where: str) -> None:
    """Variant labels: text of 1-200 printable characters, no '/' (they name HDF5 rows and files)."""
    if (not isinstance(label, str) or not 0 < len(label) <= 200 or "/" in label
            or any(not ch.isprintable() for ch in label)):
        raise RailbenchInputError(where, label, "must be text of 1-200 printable characters without '/'")


def _relabel(cfg: RunConfig, label: str) -> RunConfig:
    import dataclasses
    return dataclasses.replace(cfg, label=label)


def load_config(path: str | Path) -> tuple[list[RunConfig], dict]:
    """Read a configuration file: returns the variants and the resolved, self-contained input."""
    path = Path(path)
    bundled = shipped(str(path))
    if not path.is_file() and bundled is not None and bundled.is_file():
        path = bundled                            # a bundled configuration named data/configs/...
    if not path.is_file():
        raise RailbenchInputError("CONFIG", str(path), "must be an existing TOML file (or a bundled one, "
                                  "data/configs/...)")
    doc = resolve_document(load_toml(path), path.parent.resolve())
    base = base_config(doc)
    variants = expand_variants(doc, base)
    labels = [v.label for v in variants]
    if len(set(labels)) != len(labels):
        dup = next(lb for lb in labels if labels.count(lb) > 1)
        raise RailbenchInputError("variants.label", dup, "labels must be unique")
    return variants, doc


def load_config_text(text: str, base_dir: str | Path = REPO_ROOT) -> tuple[list[RunConfig], dict]:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RailbenchInputError("CONFIG", "<text>", "must be valid TOML", str(exc)) from None
    doc = resolve_document(raw, Path(base_dir))
    base = base_config(doc)
    return expand_variants(doc, base), doc


def dumps_toml(doc: Any, prefix: str = "") -> str:
    """Minimal TOML writer for the resolved input (tables, arrays of tables, scalars, lists)."""
    lines: list[str] = []
    scalars = {k: v for k, v in doc.items() if not isinstance(v, dict)
               and not (isinstance(v, list) and v and isinstance(v[0], dict))}
    for k, v in scalars.items():
        lines.append(f"{_key(k)} = {_val(v)}")
    for k, v in doc.items():
        if isinstance(v, dict):
            name = f"{prefix}{_key(k)}"
            lines.append("")
            lines.append(f"[{name}]")
            lines.append(dumps_toml(v, name + ".").strip("\n"))
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                lines.append("")
                lines.append(f"[[{prefix}{_key(k)}]]")
                lines.append(dumps_toml(item, f"{prefix}{_key(k)}.").strip("\n"))
    return "\n".join(line for line in lines if line is not None) + "\n"


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else '"' + k + '"'


def _val(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_val(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_val(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))
