"""Studies: a TOML file in ``studies/`` -> expanded variants -> batches -> one HDF5 file.

Layout of a study file (docs/studies.md)::

    [study]     name, title, description, kind = "simulation" | "receptance",
                config = "<base run configuration>", batch_size = 8
    [set]       study-wide overrides, dotted paths into the run configuration
    [axes.X]    either  path = "<dotted path>" (default: X) and values = [...]
                or      named levels:  level = { "<dotted path>" = value, ... }, one per level
    [size.quick]  overrides for the reduced size (``--quick``; the full size is the file as written);
                ``levels = { axis = [...] }`` keeps only those levels of an axis;
                ``"receptance.bays" = 60`` etc. change the receptance settings
    [compare]   baseline = "<level of the model axis>", model_axis = "rail", outputs = [...],
                bands = { "name" = [f1_Hz, f2_Hz] }, third_octave_Hz = [f_lo, f_hi]
    [receptance] fmin_Hz, fmax_Hz, df_Hz or points_per_decade (log grid), bays (receptance of every rail level, stored with the
                results; the pinned-pinned band of the comparison uses its detected peak)
    [paper]     the seed paper's reported figures, shown beside ours in the report

Overrides act on the run-configuration *document* before it is resolved, so a level may swap a
whole parameter file (``"rail.file" = "data/rail/seed_table2_single.toml"``). ``file`` values
are resolved relative to the study file, then to the repository root.

Resumability: each variant's full resolved input (every section, the contents of its data files,
the software version) is hashed. Finished batches are kept as complete result files in
``<out>/.<study>.parts/<key>.h5`` (written atomically by the parent); a restart reuses every
stored variant whose hash matches (workbench.studies.study_run.plan) and batches only the rest, so a
changed study never mixes old and new inputs.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from ..inputs.config import REPO_ROOT, load_toml, base_config, resolve_document
from ..errors import RailbenchInputError
from ..inputs.params import RunConfig, field_unit, to_dict

from ..inputs.resources import DATA_DIR, STUDY_DIR, shipped  # noqa: E402
from .sections import CompareSection, PaperSection, ReceptanceSection, build_section
STUDY_KEYS = {"study", "set", "axes", "size", "compare", "receptance", "paper", "fit"}
STUDY_FIELDS = {"name", "title", "description", "kind", "config", "batch_size"}
SIZES = ("full", "quick")
SECTIONS = ("vehicle", "track", "rail", "contact", "excitation", "run")


@dataclass
class Axis:
    name: str
    levels: list[tuple[str, dict[str, Any]]]     # (level label, {dotted path: value})
    named: bool                                  # named levels (True) or values of one path

    @property
    def paths(self) -> list[str]:
        out: list[str] = []
        for _, s in self.levels:
            out += [p for p in s if p not in out]
        return out


@dataclass
class StudyVariant:
    label: str
    levels: dict[str, str]          # axis name -> level label
    values: dict[str, Any]          # dotted path -> value set by the axes
    config: RunConfig
    doc: dict                       # resolved, self-contained input document of this variant
    hash: str


@dataclass
class Batch:
    index: int
    key: str
    variants: list[StudyVariant]
    rows: list[int] | None = None      # rows of a reused part file holding these variants (None: fresh)
    part: Path | None = None           # its part file (set by workbench.studies.study_run.plan)

    @property
    def name(self) -> str:
        return f"b{self.index:02d}-{self.key[:10]}"


@dataclass
class Study:
    name: str
    title: str
    description: str
    kind: str
    path: Path
    text: str
    base_doc: dict
    base_dir: Path
    overrides: dict[str, Any]
    axes: list[Axis]
    sizes: dict[str, dict[str, Any]]
    compare: CompareSection
    receptance: ReceptanceSection | None
    paper: PaperSection
    batch_size: int = 8
    variants: list[StudyVariant] = field(default_factory=list)
    size: str = "full"
    all_levels: dict[str, list[str]] = field(default_factory=dict)   # every level, whatever the size
    fit: Any = None              # workbench.studies.fit.FitSpec of the [fit] table (validated), None without one

    @property
    def model_axis(self) -> str | None:
        name = self.compare.model_axis
        return name if any(a.name == name for a in self.axes) else None

    def result_name(self) -> str:
        return self.name if self.size == "full" else f"{self.name}.{self.size}"


# ------------------------------------------------------------------------------------------
# Loading and expansion
# ------------------------------------------------------------------------------------------
def find_study(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" and p.is_file():
        return p.resolve()
    cand = STUDY_DIR / f"{name_or_path}.toml"
    if cand.is_file():
        return cand
    raise RailbenchInputError("STUDY", str(name_or_path), "must be a study file or the name of one in studies/: "
                              + ", ".join(list_studies()) if list_studies() else "no studies found")


def list_studies() -> list[str]:
    return sorted(p.stem for p in STUDY_DIR.glob("*.toml"))


NAME_RE = r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,63}"       # study, axis and level names (docs/studies.md)


def check_name(name: Any, where: str) -> str:
    """Names that become file names and HDF5 paths: 1-64 of A-Z a-z 0-9 _ . + -, not starting with
    '.', '+' or '-'."""
    import re
    if not isinstance(name, str) or not re.fullmatch(NAME_RE, name):
        raise RailbenchInputError(where, name, "allowed: 1-64 characters of A-Z a-z 0-9 _ . + - "
                                  "(not starting with '.', '+' or '-')")
    return name


def _resolve_file(value: str, base: Path, where: str) -> str:
    if not isinstance(value, str) or not value or "\0" in value:
        raise RailbenchInputError(where, value, "must be the path (text) of a file")
    for cand in (base / value, shipped(value), REPO_ROOT / value):
        if cand is not None and cand.is_file():
            return str(cand.resolve())
    raise RailbenchInputError(where, value, "must name an existing file", f"looked in {base} and {REPO_ROOT}")


def _checked_overrides(table: Any, where: str, base: Path) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise RailbenchInputError(where, table, "must be a table of dotted paths to values")
    out = {}
    for path, value in table.items():
        parts = path.split(".")
        if parts[0] not in SECTIONS or len(parts) < 2:
            raise RailbenchInputError(f"{where}.{path}", value, "must be a dotted path into a run configuration "
                                      "section: " + ", ".join(SECTIONS))
        if parts[-1] == "file" and isinstance(value, str):
            value = _resolve_file(value, base, f"{where}.{path}")
        out[path] = value
    return out


def load_study(name_or_path: str | Path, size: str = "full") -> Study:
    """Read, check and expand a study (every variant is built and range-checked)."""
    if size not in SIZES:
        raise RailbenchInputError("--size", size, "allowed: one of " + ", ".join(SIZES))
    path = find_study(name_or_path)
    doc = load_toml(path)                      # names the file if it is unreadable, not UTF-8 or not TOML
    text = path.read_bytes().decode("utf-8")
    bad = sorted(set(doc) - STUDY_KEYS)
    if bad:
        raise RailbenchInputError(f"{path.name}: {bad[0]}", doc[bad[0]], "unknown section; allowed: "
                                  + ", ".join(sorted(STUDY_KEYS)))
    st = doc.get("study")
    if not isinstance(st, dict):
        raise RailbenchInputError(f"{path.name}: study", st, "a [study] table is required")
    bad = sorted(set(st) - STUDY_FIELDS)
    if bad:
        raise RailbenchInputError(f"study.{bad[0]}", st[bad[0]], "unknown key; allowed: " + ", ".join(sorted(STUDY_FIELDS)))
    name = check_name(st.get("name", path.stem), "study.name")
    for key in ("title", "description"):
        if key in st and not isinstance(st[key], str):
            raise RailbenchInputError(f"study.{key}", st[key], "must be text")
    kind = st.get("kind", "simulation")
    if kind not in ("simulation", "receptance"):
        raise RailbenchInputError("study.kind", kind, "allowed: one of 'simulation', 'receptance'")
    bs = st.get("batch_size", 8)
    if isinstance(bs, bool) or not isinstance(bs, int) or not 1 <= bs <= 4096:
        raise RailbenchInputError("study.batch_size", bs, "allowed: an integer 1 <= batch_size <= 4096")
    if "config" not in st:
        raise RailbenchInputError("study.config", None, "missing: the base run configuration file")
    cfg_path = Path(_resolve_file(st["config"], path.parent, "study.config"))
    base = path.parent
    axes = []
    axes_doc = _table(doc.get("axes", {}), "axes")
    n_combos = 1
    for aname, spec in axes_doc.items():
        check_name(aname, f"axes.{aname}")
        if isinstance(spec, dict):
            n = len(spec["values"]) if isinstance(spec.get("values"), list) else len(spec)
            n_combos *= max(1, n)
    from ..inputs.config import MAX_VARIANTS
    if n_combos > MAX_VARIANTS:
        raise RailbenchInputError("axes", {a: (len(v["values"]) if isinstance(v, dict) and isinstance(v.get("values"), list)
                                           else len(v) if isinstance(v, dict) else v) for a, v in axes_doc.items()},
                                  f"gives {n_combos} variants; allowed: <= {MAX_VARIANTS} per study (split the study)")
    for aname, spec in axes_doc.items():
        if not isinstance(spec, dict):
            raise RailbenchInputError(f"axes.{aname}", spec, "must be a table")
        if "values" in spec:
            bad = sorted(set(spec) - {"values", "path"})
            if bad:
                raise RailbenchInputError(f"axes.{aname}.{bad[0]}", spec[bad[0]], "unknown key; allowed: path, values")
            vals = spec["values"]
            if not isinstance(vals, list) or not vals:
                raise RailbenchInputError(f"axes.{aname}.values", vals, "must be a non-empty list")
            p = spec.get("path", aname)
            levels = [(_fmt(v), _checked_overrides({p: v}, f"axes.{aname}", base)) for v in vals]
            axes.append(Axis(aname, levels, named=False))
        else:
            if not spec:
                raise RailbenchInputError(f"axes.{aname}", spec, "needs values = [...] or named levels")
            levels = [(check_name(lv, f"axes.{aname}.{lv}"), _checked_overrides(ov, f"axes.{aname}.{lv}", base))
                      for lv, ov in spec.items()]
            axes.append(Axis(aname, levels, named=True))
    sizes, size_levels, size_rec, size_fit = {}, {}, {}, {}
    for sname, ov in _table(doc.get("size", {}), "size").items():
        if sname not in SIZES or sname == "full":
            raise RailbenchInputError(f"size.{sname}", ov, "allowed size tables: [size.quick]")
        ov = dict(_table(ov, f"size.{sname}"))
        keep = {a: [_fmt(x) for x in lv] if isinstance(lv, list) else lv
                for a, lv in _table(ov.pop("levels", {}), f"size.{sname}.levels").items()}
        for aname, lv in keep.items():
            ax = next((a for a in axes if a.name == aname), None)
            if ax is None or not isinstance(lv, list) or not lv or any(x not in [n for n, _ in ax.levels] for x in lv):
                raise RailbenchInputError(f"size.{sname}.levels.{aname}", lv, "must list levels of an axis of this "
                                          "study" + (": " + ", ".join(n for n, _ in ax.levels) if ax else ""))
        size_levels[sname] = keep
        size_rec[sname] = {k.split(".", 1)[1]: ov.pop(k) for k in list(ov) if k.startswith("receptance.")}
        size_fit[sname] = {k.split(".", 1)[1]: ov.pop(k) for k in list(ov) if k.startswith("fit.")}
        sizes[sname] = _checked_overrides(ov, f"size.{sname}", base)
    comp = build_section(CompareSection, doc.get("compare"), "compare")
    rec_doc = doc.get("receptance")
    if kind == "receptance" and rec_doc is None:
        rec_doc = {}
    if rec_doc is not None:
        rec_doc = _table(rec_doc, "receptance")
    paper = build_section(PaperSection, doc.get("paper"), "paper")
    study = Study(name=name, title=st.get("title", name), description=st.get("description", ""), kind=kind,
                  path=path, text=text, base_doc=load_toml(cfg_path), base_dir=cfg_path.parent,
                  overrides=_checked_overrides(doc.get("set", {}), "set", base), axes=axes, sizes=sizes,
                  compare=comp, receptance=None, paper=paper, batch_size=bs, size=size)
    if size != "full" and size not in sizes:
        raise RailbenchInputError("--quick", size, f"study {name!r} defines no [size.{size}] table")
    if rec_doc is not None:          # the size's "receptance.*" entries replace the table's
        study.receptance = build_section(ReceptanceSection, {**rec_doc, **size_rec.get(size, {})}, "receptance")
    study.all_levels = {a.name: [n for n, _ in a.levels] for a in axes}     # before the size's subset
    for aname, keep in size_levels.get(size, {}).items():       # the reduced size may drop levels
        ax = next(a for a in axes if a.name == aname)
        ax.levels = [(n, o) for n, o in ax.levels if n in keep]
    study.variants = expand(study)
    mb = study.compare.baseline
    ma = study.model_axis
    if mb is not None and ma is not None:
        levels = [lv for lv, _ in next(a for a in axes if a.name == ma).levels]
        if mb not in levels:
            raise RailbenchInputError("compare.baseline", mb, f"allowed: a level of axis {ma!r}: " + ", ".join(levels))
    elif mb is not None and mb not in [v.label for v in study.variants]:
        raise RailbenchInputError("compare.baseline", mb, "allowed: a variant label (the study has no model axis "
                                  f"{study.compare.model_axis!r}): "
                                  + ", ".join(v.label for v in study.variants))
    _check_claims(study)
    if "fit" in doc:
        from .fit import parse_fit_spec, study_models
        fit_doc = dict(_table(doc["fit"], "fit"))
        for k, val in size_fit.get(size, {}).items():
            if k in ("parameters", "targets"):
                raise RailbenchInputError(f"size.{size}.fit.{k}", val, "allowed in a size table: the optimiser "
                                          "settings (fit.popsize, fit.maxiter, ...), not parameters or targets")
            fit_doc[k] = val
        spec = parse_fit_spec({"fit": fit_doc, "compare": to_dict(comp), "paper": to_dict(paper)}, study_models(study))
        rec = study.receptance or ReceptanceSection()     # the grid that places each rail's pinned-pinned band
        study.fit = dataclasses.replace(spec, receptance={"fmin_Hz": rec.fmin_Hz, "fmax_Hz": rec.fmax_Hz,
                                                          "df_Hz": rec.df_Hz, "points_per_decade": rec.points_per_decade,
                                                          "bays": rec.bays})
    return study


def _table(x: Any, where: str) -> dict:
    if not isinstance(x, dict):
        raise RailbenchInputError(where, x, "must be a table")
    return x


def receptance_settings(study: Study) -> tuple[float, float, float, int]:
    """(fmin_Hz, fmax_Hz, df_Hz, bays) of the study's receptance (checked when the study loaded)."""
    rec = study.receptance or ReceptanceSection()
    return rec.fmin_Hz, rec.fmax_Hz, rec.df_Hz, rec.bays


def receptance_frequencies(study: Study):
    """The study's receptance frequencies [Hz]: log-spaced with ``points_per_decade``, else linear
    in steps of ``df_Hz``."""
    from ..analysis.receptance import frequency_grid
    rec = study.receptance or ReceptanceSection()
    return frequency_grid(rec.fmin_Hz, rec.fmax_Hz, rec.df_Hz, rec.points_per_decade)


def _check_claims(study: Study) -> None:
    """[[paper.claims]] against the rest of the study (names, types and ranges are the section
    validator's): every metric, model, baseline and case level must exist."""
    ma = study.model_axis
    models = study.all_levels.get(ma, []) if ma else []        # claims may name levels a size drops
    from ..analysis.compare import claim_metrics
    metrics = claim_metrics(study.compare.bands)
    for i, c in enumerate(study.paper.claims):
        where = f"paper.claims[{i}]"
        if c.metric not in metrics:
            raise RailbenchInputError(f"{where}.metric", c.metric, "allowed: " + ", ".join(metrics))
        if c.metric == "force_amplitude_N" and c.frequency_Hz is None:
            raise RailbenchInputError(f"{where}.frequency_Hz", None, "must be a frequency [Hz] "
                                      "for metric = force_amplitude_N")
        if not models:
            raise RailbenchInputError(f"{where}.model", c.model, "claims need a model axis "
                                      f"({study.compare.model_axis!r}) in the study")
        keys = ("model", "baseline") if c.kind == "change" else ("model",)
        for k in keys:
            if getattr(c, k) not in models:
                raise RailbenchInputError(f"{where}.{k}", getattr(c, k), f"allowed: a level of axis {ma!r}: "
                                          + ", ".join(models))
        for ax, lv in c.case.items():
            names = study.all_levels.get(ax) if ax != ma else None
            if names is None or str(lv) not in names:
                raise RailbenchInputError(f"{where}.case.{ax}", lv, "must be a level of another axis of the study"
                                          + (": " + ", ".join(names) if names else ""))


def _fmt(v: Any) -> str:
    """Level label of a value: short (%g) where that reads back as the same number, else repr."""
    from ..inputs.config import number_label
    if isinstance(v, list):
        return _fmt(v[0]) if len(v) == 1 else "+".join(_fmt(x) for x in v)
    return number_label(v)


def _set_path(doc: dict, dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    cur = doc
    for p in parts[:-1]:
        nxt = cur.get(p)
        if not isinstance(nxt, dict):
            nxt = {}
            cur[p] = nxt
        cur = nxt
    if parts[-1] == "file":          # a new parameter file replaces the old one's content
        cur.pop("file", None)
    if dotted in ("run.speed_km_per_h", "run.speed_m_per_s"):      # one speed, in either unit
        cur.pop("speed_m_per_s" if dotted.endswith("km_per_h") else "speed_km_per_h", None)
    cur[parts[-1]] = copy.deepcopy(value)


def _data_files(cfg: RunConfig) -> list[str]:
    e = cfg.excitation
    return [p for p in (e.profile_file, e.psd_file, e.wheel.profile_file) if p]


def variant_hash(cfg: RunConfig) -> str:
    """sha256 of the variant's full resolved input (all sections), the contents of the data files
    it reads (measured profiles, PSD tables) and the software version."""
    payload = {s: to_dict(getattr(cfg, s)) for s in SECTIONS}
    payload["software_version"] = __version__
    files = {}
    for p in _data_files(cfg):
        try:
            files[p] = hashlib.sha256(Path(p).read_bytes()).hexdigest()
        except OSError:
            files[p] = "missing"
    payload["data_files_sha256"] = files
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()


def expand(study: Study) -> list[StudyVariant]:
    out = []
    size_ov = study.sizes.get(study.size, {}) if study.size != "full" else {}
    combos = itertools.product(*(a.levels for a in study.axes)) if study.axes else [()]
    for combo in combos:
        doc = copy.deepcopy(study.base_doc)
        for k in ("variants", "sweep", "name", "description"):
            doc.pop(k, None)
        values: dict[str, Any] = {}
        for ov in (study.overrides, *(s for _, s in combo), size_ov):
            for p, v in ov.items():
                _set_path(doc, p, v)
        for _, s in combo:
            values.update(s)
        levels = {a.name: lv for a, (lv, _) in zip(study.axes, combo)}
        label = ", ".join(lv if a.named else f"{a.name}={lv}" for a, (lv, _) in zip(study.axes, combo)) or "base"
        resolved = resolve_document(doc, study.base_dir)
        try:
            cfg = dataclasses.replace(base_config(resolved), label=label)
        except RailbenchInputError as exc:
            raise RailbenchInputError(f"variant {label!r}: {exc.field}", exc.value, exc.allowed) from None
        out.append(StudyVariant(label=label, levels=levels, values=values, config=cfg, doc=resolved,
                                hash=variant_hash(cfg)))
    seen: dict[str, int] = {}
    for v in out:
        if v.label in seen:
            raise RailbenchInputError("axes", v.label, "every variant needs its own label: two combinations of "
                                      "the axes give this one (repeated level values?)")
        seen[v.label] = 1
    return out


def group_key(cfg: RunConfig) -> tuple:
    """Inputs that must be equal within one batch (workbench.engine.runner.BATCH_SHARED), and for modal
    rails what sets the mode count (cutoff, fixed count, sections)."""
    from ..engine.runner import batch_key
    r = cfg.rail
    modal = () if r.is_fe else (r.cutoff_frequency_Hz, r.n_modes, repr(r.layers))
    return batch_key(cfg) + (modal,)


def batches(study: Study) -> list[Batch]:
    """Variants grouped per rail model (and everything else a batch must share), in study order,
    split into chunks of ``batch_size``."""
    groups: dict[tuple, list[StudyVariant]] = {}
    for v in study.variants:
        groups.setdefault(group_key(v.config), []).append(v)
    out = []
    for members in groups.values():
        for i in range(0, len(members), study.batch_size):
            chunk = members[i:i + study.batch_size]
            key = hashlib.sha256(",".join(v.hash for v in chunk).encode()).hexdigest()
            out.append(Batch(index=len(out), key=key, variants=chunk))
    return out


def _value_of(v: StudyVariant, dotted: str) -> Any:
    """The value a variant actually runs with (from its resolved configuration; None where the
    field does not exist for it, e.g. the web of a single rail); file paths as set."""
    if dotted.endswith(".file"):
        return v.values.get(dotted)
    if dotted == "run.speed_km_per_h":
        return v.config.run.speed_m_per_s * 3.6
    cur: Any = v.config
    for part in dotted.split("."):
        cur = getattr(cur, part, None)
        if cur is None:
            return None
    return list(cur) if isinstance(cur, tuple) else cur


def variant_columns(study: Study) -> dict[str, tuple[list, str]]:
    """Variant-table columns: every dotted path an axis sets, with units ('-' for file names),
    and the level label of every axis under ``levels/<axis>``."""
    cols: dict[str, tuple[list, str]] = {}
    for a in study.axes:
        for p in a.paths:
            vals = [_value_of(v, p) for v in study.variants]
            if p == "run.speed_km_per_h":
                unit = "km/h"
            elif p.endswith(".file"):
                vals = [_display_path(x) for x in vals]
                unit = "-"
            else:
                holder = next((v for v in study.variants if p in v.values), study.variants[0])
                try:
                    unit = field_unit(holder.config, p)
                except (AttributeError, KeyError, TypeError):
                    unit = "-"
            cols[p] = (vals, unit)
    for a in study.axes:
        cols[f"levels/{a.name}"] = ([v.levels[a.name] for v in study.variants], "-")
    return cols


def _display_path(x):
    """A bundled file as ``data/...`` (checkout or installed), other paths as given."""
    if not x:
        return x
    p = Path(x)
    for root, name in ((DATA_DIR, "data"), (STUDY_DIR, "studies")):
        if p.is_relative_to(root):
            return (Path(name) / p.relative_to(root)).as_posix()
    return p.relative_to(REPO_ROOT).as_posix() if p.is_relative_to(REPO_ROOT) else x


def sleeper_passing_notes(study: Study) -> list[str]:
    """What the modal rails resolve of the sleeper-passing excitation (``study show``). The retained
    modes carry the dynamics up to the cutoff and the static-correction shapes the quasi-static
    rest (docs/model.md). Against a converged FE rail on smooth track at 300 km/h (default 3 kHz
    cutoff) the harmonics n v / l_s were within 10 % up to n = 12 (1.7 kHz) and 24 / 40 % low at
    n = 16 / 20: the note gives n <= f_cutoff l_s / (2 v) for every modal (cutoff, speed, spacing)
    of the study, and flags analysed bands that reach above half the cutoff."""
    f_hi = max([1000.0, float(study.compare.third_octave_Hz[1])]
               + [float(e[1]) for e in study.compare.bands.values()])
    seen, out = set(), []
    for v in study.variants:
        c = v.config
        if c.rail.is_fe or c.run.speed_m_per_s <= 0:
            continue
        key = (c.rail.cutoff_frequency_Hz, c.run.speed_m_per_s, c.track.sleeper_spacing_m)
        if key in seen:
            continue
        seen.add(key)
        f_cut, speed, ls = key
        f1 = speed / ls
        n = int(math.floor(0.5 * f_cut / f1 + 1e-9))
        text = (f"modal rails, cutoff {f_cut:g} Hz at {speed * 3.6:g} km/h: sleeper passing v/l_s = {f1:.1f} Hz, "
                f"harmonics resolved within ~10 % up to n = {n} ({n * f1:.0f} Hz, half the cutoff)")
        if f_hi > 0.5 * f_cut:
            text += (f"; analysed bands reach {f_hi:g} Hz: raise rail.cutoff_frequency_Hz to {2 * f_hi:g} Hz "
                     "for sleeper-passing lines there")
        out.append(text)
    return out


# ------------------------------------------------------------------------------------------
# Cost estimate (for ``study show``)
# ------------------------------------------------------------------------------------------
def estimate(study: Study) -> list[dict]:
    """Rough cost per batch: DOFs, time-step guess and core-seconds (no eigen-analysis), from the
    rail family's measured rates (workbench.engine.modal_rails, fe_rails)."""
    from ..engine.families import family_of
    rows = []
    for b in batches(study):
        c = b.variants[0].config
        r = c.rail
        ls = c.track.sleeper_spacing_m
        run_dist = max(v.config.run.speed_m_per_s for v in b.variants) * c.run.duration_s
        veh = 2 * (c.vehicle.bogie_semi_spacing_m + c.vehicle.wheelset_semi_spacing_m)
        L = r.length_m or math.ceil((2 * r.end_margin_m + veh + run_dist) / ls) * ls
        n_sl = int(round(L / ls))
        cost = family_of(r).cost_estimate([v.config for v in b.variants], n_sl, L)
        rows.append({"batch": b.name, "rail_model": r.model, "variants": len(b.variants), **cost})
    return rows
