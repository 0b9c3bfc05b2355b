"""Running a study's ``[fit]`` (issue 14; the engine is workbench.studies.fit, the fields docs/fit.md).

One call, :func:`run_fit_study`, does what ``railbench fit STUDY`` and ``railbench paper`` need:

1. the one-at-a-time sensitivity table (each claim's change per decade of each parameter);
2. 1-D scans of the misfit against the web stiffness for *both* web kinds (the study's own web and
   the other one: ``continuous`` against the seed's literal eq. 15, ``discrete``), which show at a
   glance whether any web makes the double beam's force larger;
3. unless ``sensitivity_only``: the differential-evolution fit (resumable through its member
   cache), its best set, residuals, implied physical quantities and a plausibility verdict per
   parameter against the cited ranges (data/fit/plausible_ranges.toml);
4. the conflicts: each claim whose paper value lies outside everything found across the ranges,
   with what the most sensitive parameter would need (log-linear extrapolation of its slope), and
   each claim the web scans reach only with a web outside the cross-section's plausible cut-on
   range (:func:`web_range_conflicts`).

Everything lands in one JSON document ``<out>/<study result name>.fit.json`` (written atomically;
reused when its hash and mode match; when only the cited ranges changed, its verdicts and
conflicts are re-derived from what it holds, :func:`rederive_with_ranges`), which the study's report and the index page of
``railbench paper`` read (section "What the paper's numbers imply")."""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import os
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import RailbenchInputError

WEB_PATH = "rail.web.stiffness_N_per_m2"
SCAN_POINTS = 7
FORMAT = "railbench-fit/1"


def fit_path(out: str | Path, study) -> Path:
    """Where the fit document of ``study`` lives: beside its study file in ``out``."""
    return Path(out) / f"{study.result_name()}.fit.json"


def _other_web(models: dict) -> tuple[str, dict] | None:
    """The models with every double rail's web kind swapped (continuous <-> discrete), and the kind
    they now have; None when no model has a web."""
    from ..inputs.params import with_override
    kinds = {cfg.rail.web.kind for cfg in models.values() if cfg.rail.n_layers == 2 and cfg.rail.web is not None}
    if len(kinds) != 1:
        return None
    other = "discrete" if kinds.pop() == "continuous" else "continuous"
    return other, {k: (with_override(c, "rail.web.kind", other) if c.rail.n_layers == 2 and c.rail.web is not None
                       else c) for k, c in models.items()}


def _scan_doc(spec, models, kind: str, values: np.ndarray, memo: dict | None = None) -> dict:
    from .fit import implied_quantities, scan
    ev = scan(spec, models, WEB_PATH, values, memo=memo)
    double = next(k for k in spec.model_keys() if models[k].rail.n_layers == 2)
    from ..inputs.params import with_override
    cut_on = [implied_quantities(with_override(models[double], WEB_PATH, float(v)))["web_cut_on_Hz"] for v in values]
    return {"web_kind": kind, "stiffness_N_per_m2": [float(v) for v in values], "web_cut_on_Hz": cut_on,
            "ours": ev.ours.tolist(), "residuals": ev.residuals.tolist(), "misfit": ev.misfit.tolist(),
            "failed": ev.failed.tolist()}


def _implied(spec, key: str, cfg) -> dict:
    """The closed-form quantities of workbench.studies.fit.implied_quantities and, where the study
    has a receptance grid, ``pinned_pinned_peak_Hz``: the rail's receptance peak that places the
    report's pinned-pinned band (fit.pinned_pinned_of; for a double rail ~4 % below the head's
    closed form on the default track)."""
    from . import fit as F
    q = F.implied_quantities(cfg)
    rec = spec.receptance_of(key)
    if rec:
        q["pinned_pinned_peak_Hz"] = F.pinned_pinned_of(cfg, rec)
    return q


def _needs(row: dict, spec, ref: dict) -> str:
    """What the parameter of sensitivity ``row`` would need to reach the paper's value, by
    extrapolating its log-linear slope from the reference point."""
    slope = row["per_decade"]
    par = next(p for p in spec.parameters if p.path == row["parameter"])
    ours_ref = float(np.interp(math.log10(ref[par.path]), np.log10(row["values"]), row["ours"])) \
        if par.lower > 0 else float("nan")
    if not (math.isfinite(slope) and slope != 0 and math.isfinite(ours_ref) and par.lower > 0):
        return ""
    need = ref[par.path] * 10.0 ** ((row["goal"] - ours_ref) / slope)
    where = "inside" if par.lower <= need <= par.upper else "outside"
    return (f"`{par.path}` would need about {need:.3g} {par.unit} ({where} the range {par.lower:.3g} .. "
            f"{par.upper:.3g} {par.unit}; log-linear extrapolation of {slope:+.3g} {row['slope_unit']})")


def _met(t, values) -> bool:
    """Whether claim ``t`` agrees (|residual| <= 1 tolerance, the report's 'agrees') at one of
    ``values`` or its paper number lies between them (a scan crossing it)."""
    vals = [float(v) for v in values if v is not None and math.isfinite(v)]
    return bool(vals) and (t.reachable(vals) or any(abs(t.residual(v)) <= 1.0 for v in vals))


def web_range_conflicts(spec, scans: list[dict], ranges: dict | None = None) -> list[str]:
    """One sentence per claim that a web scan reaches somewhere but not with a web inside the
    cross-section's plausible cut-on range (data/fit/plausible_ranges.toml ``web_cut_on``, status
    derived): each scan's claim values are interpolated linearly in log cut-on at the range's
    ends and at the scan points inside it (the other parameters stay at the scan's reference
    values); a claim counts as met where it agrees (|residual| <= 1 tolerance) or the scan crosses
    its number, and the sentence names the scan intervals (neighbouring scan points) where it is."""
    from . import fit as F
    ranges = F.load_ranges() if ranges is None else ranges
    r = ranges.get("web_cut_on")
    if not r or r.get("status") != "derived" or not scans:
        return []
    lo, hi = float(r["lower"]), float(r["upper"])
    out = []
    for i, t in enumerate(spec.targets):
        met_inside, vals, reach_where = False, [], []
        for sc in scans:             # each web kind on its own: a kind is a model choice, nothing lies between them
            f = np.asarray(sc["web_cut_on_Hz"], float)
            y = np.asarray([row[i] for row in sc["ours"]], float)
            ok = np.isfinite(f) & np.isfinite(y) & (f > 0)
            if ok.sum() < 2:
                continue
            f, y = f[ok], y[ok]
            order = np.argsort(f)
            f, y = f[order], y[order]
            at = np.concatenate([[lo, hi], f[(f > lo) & (f < hi)]])
            at = np.sort(at[(at >= f[0]) & (at <= f[-1])])
            inside = [float(v) for v in np.interp(np.log(at), np.log(f), y)]
            vals.extend(inside)
            if inside and any(_met(t, inside[j:j + 2]) for j in range(max(1, len(inside) - 1))):
                met_inside = True
            runs: list[list[float]] = []            # scan intervals where the claim is met, merged where they touch
            for j in range(len(f) - 1):
                if _met(t, [y[j], y[j + 1]]):
                    if runs and runs[-1][1] == f[j]:
                        runs[-1][1] = f[j + 1]
                    else:
                        runs.append([f[j], f[j + 1]])
            for a, b in runs:        # the parts outside the range (inside it the interpolation above decides)
                for a2, b2 in ((a, min(b, lo)), (max(a, hi), b)):
                    if b2 > a2:
                        reach_where.append(f"{sc['web_kind']}-web scan between {a2 / 1e3:.2g} and {b2 / 1e3:.2g} kHz")
        if not reach_where or not vals or met_inside:
            continue
        out.append(f"{t.name}: with a web inside the cross-section's cut-on range ({lo / 1e3:.3g}–{hi / 1e3:.3g} kHz, "
                   f"SAFE on 60 kg/m sections) the web scans give {min(vals):+.3g} .. {max(vals):+.3g} {t.unit} "
                   f"(interpolated, other parameters at the scans' reference values), not the paper's {t.goal_text}; "
                   f"the scans reach it only outside that range ({'; '.join(reach_where)}).")
    return out


def conflicts(spec, sens: list[dict], scans: list[dict], fit_doc: dict | None, ref: dict) -> list[str]:
    """One sentence per claim that the evaluated sets do not reach (see the module docstring),
    then :func:`web_range_conflicts`."""
    out = []
    for i, t in enumerate(spec.targets):
        vals = [y for r in sens if r["target"] == t.name for y in r["ours"] if y is not None and math.isfinite(y)]
        vals += [row[i] for s in scans for row in s["ours"] if math.isfinite(row[i])]
        if not vals:
            continue
        lo, hi = min(vals), max(vals)
        rows = [r for r in sens if r["target"] == t.name and math.isfinite(r["span"])]
        top = max(rows, key=lambda r: r["span"]) if rows else None
        unit = t.unit
        res = None
        if fit_doc is not None:
            res = next((x for x in fit_doc["targets"] if x["claim"] == t.name), None)
            if res is not None and abs(res["residual"]) <= 1.0:
                continue
        reach = _met(t, vals)        # within tolerance somewhere, or the number crossed
        if reach and fit_doc is None:
            continue
        kinds = [s_["web_kind"] for s_ in scans]
        where = "one parameter at a time" + (f" and along the web scans ({' and '.join(kinds)})" if kinds else "")
        if res is not None:          # the fit decides; the one-at-a-time envelope is context
            r = float(res["residual"])
            off = (f"{abs(r) - 1.0:.2f} tolerances short of the paper's {t.goal_text}" if t.expect is not None
                   else f"{r:+.2f} tolerances from the paper's {t.goal_text}")
            s = (f"{t.name}: not met at the best fit ({res['ours']:+.3g} {unit}, {off}); {where} it spans "
                 f"{lo:+.3g} .. {hi:+.3g} {unit}" + ("" if reach else ", not reaching the paper's value either"))
        else:
            s = (f"{t.name}: the paper's {t.goal_text} lies outside everything found across the ranges "
                 f"({lo:+.3g} .. {hi:+.3g} {unit}, {where})"
                 if not reach else
                 f"{t.name}: the paper's {t.goal_text} is inside the one-at-a-time envelope "
                 f"({lo:+.3g} .. {hi:+.3g} {unit}) but not met together with the other claims at the best fit")
        if top is not None:
            need = _needs(top, spec, ref)
            s += f"; the strongest lever is `{top['parameter']}` (span {top['span']:.3g} {unit} across its range)"
            if need:
                s += f": {need}"
        out.append(s + ".")
    return out + web_range_conflicts(spec, scans)


PLAUSIBLE_SUFFIX = ".plausible.fit.json"


def plausible_path(path: str | Path) -> Path:
    """``<name>.fit.json`` -> ``<name>.plausible.fit.json`` (the document of ``--plausible``)."""
    path = Path(path)
    return path.with_name(path.name.removesuffix(".fit.json") + PLAUSIBLE_SUFFIX)


def run_fit_study(study, out: str | Path, overwrite: bool = False, sensitivity_only: bool = False,
                  progress: Callable[[str], None] | None = None, plausible: bool = False) -> tuple[Path, dict]:
    """Sensitivity, web scans, (fit), conflicts of ``study`` (its ``[fit]`` table, validated at
    load) -> (path of the JSON document, the document). An existing document with the same hash
    is reused when it has what is asked (a fit, or the sensitivity part only); a different one is
    replaced only with ``overwrite``. ``plausible``: every parameter's bounds cut to its cited
    range (workbench.studies.fit.within_plausible), written to ``<name>.plausible.fit.json``."""
    from . import fit as F
    if study.fit is None:
        raise RailbenchInputError("STUDY", study.name, "has no [fit] table (docs/fit.md)")
    spec, path = study.fit, fit_path(out, study)
    if plausible:
        spec, path = F.within_plausible(spec), plausible_path(path)
    return _run(study.name, study.size, spec, F.study_models(study), path, overwrite, sensitivity_only, progress)


def run_joint_fit(studies: list, out: str | Path, overwrite: bool = False, sensitivity_only: bool = False,
                  progress: Callable[[str], None] | None = None, plausible: bool = False) -> tuple[Path, dict]:
    """:func:`run_fit_study` for the claims of several studies with one track
    (workbench.studies.fit.joint_spec): every member is one set of parameters applied to every
    study's models. Writes ``<out>/joint-<study>+<study>.<size>.fit.json`` (``.plausible.fit.json``
    with ``plausible``: the bounds cut to the cited ranges)."""
    from . import fit as F
    for st in studies:
        if st.fit is None:
            raise RailbenchInputError("STUDY", st.name, "has no [fit] table (docs/fit.md)")
    sizes = {st.size for st in studies}
    if len(sizes) != 1:
        raise RailbenchInputError("--quick", sorted(sizes), "every study of a joint fit must have the same size")
    spec, models = F.joint_spec([(st.name, st.fit, F.study_models(st)) for st in studies])
    name = "joint-" + "+".join(st.name for st in studies)
    path = joint_fit_path(studies, out)
    if plausible:
        spec, path = F.within_plausible(spec), plausible_path(path)
    return _run(name, sizes.pop(), spec, models, path, overwrite, sensitivity_only, progress)


JOINT_PAPER_STUDIES = ("paper-harmonic", "paper-random")      # the studies whose claims one track can meet


def joint_fit_path(studies: list, out: str | Path) -> Path:
    """Where :func:`run_joint_fit` writes the document of ``studies`` (all of one size)."""
    size = studies[0].size
    return Path(out) / f"joint-{'+'.join(st.name for st in studies)}{'.quick' if size == 'quick' else ''}.fit.json"


def current_joint_doc(studies: list, out: str | Path) -> Path | None:
    """The joint fit document of ``studies`` in ``out`` if it exists, holds a fit and was made
    with today's specification and models (same hash); None otherwise. Runs nothing."""
    from . import fit as F
    path = joint_fit_path(studies, out)
    doc = load_fit_doc(path)
    if not doc or doc.get("fit") is None or any(st.fit is None for st in studies):
        return None
    spec, models = F.joint_spec([(st.name, st.fit, F.study_models(st)) for st in studies])
    return path if doc.get("hash") == F.spec_hash(spec, models) else None


def joint_studies_of(doc: dict) -> list[str]:
    """The study names of a joint fit document (its ``study`` is ``joint-<study>+<study>``)."""
    return doc["study"].removeprefix("joint-").split("+")


def joint_command(doc: dict) -> str:
    """The command that makes the joint fit document ``doc``: ``railbench fit A B [--quick]``."""
    return f"railbench fit {' '.join(joint_studies_of(doc))}{' --quick' if doc.get('size') == 'quick' else ''}"


def joint_docs_beside(h5_path: str | Path, plausible: bool = False) -> list[Path]:
    """Joint fit documents in the folder of the study result ``h5_path`` that hold a fit, are of
    the same size (``.quick`` or full, from the file names) and include the study (the result's
    name less its size suffix); with ``plausible`` the ``--plausible`` ones instead. Runs nothing
    and checks no hash: what ``railbench report`` shows from the files alone (``railbench paper``
    passes only current ones)."""
    h5_path = Path(h5_path)
    stem = h5_path.stem
    quick = stem.endswith(".quick")
    study = stem.removesuffix(".quick")
    out = []
    for p in sorted(h5_path.parent.glob("joint-*.fit.json")):
        if p.name.endswith(PLAUSIBLE_SUFFIX) != plausible:
            continue
        if p.name.removesuffix(PLAUSIBLE_SUFFIX if plausible else ".fit.json").endswith(".quick") != quick:
            continue
        doc = load_fit_doc(p)
        if doc and doc.get("fit") and doc.get("study", "").startswith("joint-") and study in joint_studies_of(doc):
            out.append(p)
    return out


def _run(name: str, size: str, spec, models: dict, path: Path, overwrite: bool, sensitivity_only: bool,
         progress: Callable[[str], None] | None) -> tuple[Path, dict]:
    from . import fit as F
    from ..schema.files import atomic_write_bytes, check_writable_folder
    say = progress or (lambda _msg: None)
    check_writable_folder(path.parent, "--out", path.parent)     # before any work, not after it
    key, rkey = F.spec_hash(spec, models), F.ranges_hash()
    if path.exists():
        old = load_fit_doc(path) or {}
        if old.get("hash") == key and (sensitivity_only or old.get("fit") is not None):
            if old.get("ranges_hash") == rkey:
                say(f"{path.name}: up to date, reused")
                return path, old
            old = rederive_with_ranges(spec, models, old)
            atomic_write_bytes(path, json.dumps(old, indent=1, default=_jsonable).encode(), field="--out")
            say(f"{path.name}: up to date; the cited plausible ranges changed since it was written, so its "
                "verdicts and conflicts were re-derived (nothing rerun)")
            return path, old
        if not overwrite:
            raise RailbenchInputError("--out", str(path), "a fit document of other settings exists; pass "
                                      "--overwrite to replace it")
    t0 = time.perf_counter()
    from ..engine.executor import shared_workers
    with shared_workers(os.cpu_count() or 1):      # one pool of workers for every batch of the fit
        ref_x = F.reference_point(spec)
        ref = {p.path: float(x) for p, x in zip(spec.parameters, ref_x)}
        say(f"sensitivity: {spec.n_parameters} parameter(s) x {spec.sensitivity_points} values, one batch per model")
        swapped = _other_web(models)                  # before the steps are fixed: its own web, its own step
        models = F.fix_time_steps(spec, models)       # once: sensitivity, scans and fit reuse the fixed steps
        memo: dict = {}                               # runs shared by the sensitivity and both scans
        sens = F.sensitivity(spec, models, memo=memo)
        scans = []
        web = next((p for p in spec.parameters if p.path == WEB_PATH), None)
        if web is not None:
            values = web.to_physical(np.linspace(0.0, 1.0, SCAN_POINTS))
            own = next(c.rail.web.kind for c in models.values() if c.rail.n_layers == 2 and c.rail.web is not None)
            say(f"web scans: {SCAN_POINTS} stiffnesses, {own} and the other web kind")
            scans.append(_scan_doc(spec, models, own, values, memo))
            if swapped is not None:
                scans.append(_scan_doc(spec, swapped[1], swapped[0], values, memo))
        fit_doc = None
        if not sensitivity_only:
            say(f"differential evolution: population {spec.popsize * spec.n_parameters}, up to {spec.maxiter} "
                "generations, one batch per generation")
            res = F.fit(spec, models, cache_path=path.with_suffix(".cache.json"),
                        progress=lambda g, m: say(f"generation {g}: best misfit {m:.4g}"))
            fit_doc = {"best": res.best, "misfit": res.misfit, "targets": res.targets, "generations": res.generations,
                       "n_evaluations": res.n_evaluations, "n_variants": res.n_variants, "wall_s": res.wall_s,
                       "message": res.message, "history": res.history,
                       "implied": {k: _implied(spec, k, c) for k, c in res.best_configs.items()},
                       "plausibility": F.plausibility(res.best_configs, spec)}
    implied_ref = {k: F.implied_quantities(F.member_config(spec, models, k, ref_x)) for k in spec.model_keys()}
    doc: dict[str, Any] = {
        "format": FORMAT, "study": name, "size": size, "hash": key, "ranges_hash": rkey,
        "optimiser": {"method": "scipy.optimize.differential_evolution", "seed": spec.seed,
                      "popsize": spec.popsize, "maxiter": spec.maxiter, "tol": spec.tol,
                      "mutation": list(spec.mutation), "recombination": spec.recombination, "init": spec.init,
                      "sensitivity_points": spec.sensitivity_points, "time_step_share": spec.time_step_share},
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "parameters": [dataclasses.asdict(p) for p in spec.parameters],
        "targets": [t.summary() for t in spec.targets],
        "reference": ref, "implied_reference": implied_ref,
        "sensitivity": sens, "scans": scans, "fit": fit_doc,
        "conflicts": conflicts(spec, sens, scans, fit_doc, ref),
        "wall_s": time.perf_counter() - t0,
    }
    atomic_write_bytes(path, json.dumps(doc, indent=1, default=_jsonable).encode(), field="--out")
    return path, doc


def rederive_with_ranges(spec, models: dict, doc: dict) -> dict:
    """``doc`` (a fit document of ``spec`` and ``models``, same spec_hash) with the parts that read
    the plausible ranges made again from today's data/fit/plausible_ranges.toml: the best fit's
    plausibility verdicts and the conflict sentences (web_range_conflicts names claims met only
    outside the web's cut-on range). Everything evaluated (sensitivity, scans, the fit's members)
    is kept as it is; nothing runs."""
    from . import fit as F
    doc = dict(doc)
    fit_doc = doc.get("fit")
    if fit_doc is not None:
        x = [float(fit_doc["best"][p.path]) for p in spec.parameters]
        configs = {k: F.member_config(spec, models, k, x) for k in spec.model_keys()}
        fit_doc = {**fit_doc, "plausibility": F.plausibility(configs, spec)}
        doc["fit"] = fit_doc
    doc["conflicts"] = conflicts(spec, doc.get("sensitivity", []), doc.get("scans", []), fit_doc,
                                 doc.get("reference", {}))
    doc["ranges_hash"] = F.ranges_hash()
    return doc


def _jsonable(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, tuple):
        return list(x)
    return str(x)


def goal_of(d: dict) -> tuple[float, str]:
    """(goal value, goal text) of a target, sensitivity row or best-fit entry of a fit document;
    documents written before inequality targets existed have only ``paper``."""
    if "goal_text" in d:
        return float(d["goal"]), str(d["goal_text"])
    unit = d.get("target_unit", d.get("unit", ""))          # a sensitivity row: "unit" is the parameter's
    return float(d["paper"]), f"{float(d['paper']):+g} {unit}"


def load_fit_doc(path: str | Path) -> dict | None:
    """The fit document at ``path`` (None if absent or not one)."""
    p = Path(path)
    if not p.is_file():
        return None
    try:
        doc = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and doc.get("format") == FORMAT else None


def summary_sentences(doc: dict) -> list[str]:
    """Plain sentences for the index page: per web kind where each claim's change goes across the
    scanned cut-on frequencies and which cut-on comes closest to the paper; the best fit's verdict;
    the conflicts."""
    out = []
    names = [t["name"] for t in doc["targets"]]
    for sc in doc.get("scans", []):
        f = np.asarray(sc["web_cut_on_Hz"], dtype=float)
        ours = np.asarray(sc["ours"], dtype=float)
        misfit = np.asarray(sc["misfit"], dtype=float)
        units = [t["unit"] for t in doc["targets"]]
        parts = [f"{n}: {np.nanmin(ours[:, j]):+.3g} .. {np.nanmax(ours[:, j]):+.3g} {units[j]} (paper "
                 f"{goal_of(doc['targets'][j])[1]})" for j, n in enumerate(names)]
        k = int(np.nanargmin(misfit))
        res = np.asarray(sc.get("residuals", []), dtype=float)
        met = [f"{x:.0f}" for x, r in zip(f, res) if np.all(np.abs(r) <= 1.0)] if res.size else []
        out.append(f"{sc['web_kind'].capitalize()} web, cut-on {f.min():.0f}-{f.max():.0f} Hz (other parameters "
                   f"at the range centres): " + "; ".join(parts) + f". Closest to the paper: cut-on {f[k]:.0f} Hz "
                   f"(misfit {misfit[k]:.3g}; 1 per claim is the edge of 'agrees')"
                   + (f"; every claim agrees at cut-on {', '.join(met)} Hz." if met else
                      ("; at no scanned cut-on do all claims agree." if res.size else ".")))
    fit = doc.get("fit")
    if fit:
        agree = all(abs(x["residual"]) <= 1.0 for x in fit["targets"])
        verdicts = ", ".join(f"{x['quantity']} {x['value']:.3g} {x['unit']} ({x['verdict']})" for x in fit["plausibility"])
        out.append(("The fit reproduces every targeted claim within its tolerance" if agree else
                    "The fit does not reproduce every targeted claim") + f" with {verdicts}.")
    out.extend(doc.get("conflicts", []))
    return out
