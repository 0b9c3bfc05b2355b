"""Fitting the parameters the seed paper does not print (issue 14): which track reproduces its claims?

A study's ``[fit]`` table (docs/fit.md) names *fit parameters* (dotted paths into the run
configuration, with bounds and log or linear scaling) and *targets* (the paper's claims, with
weights). This module

* parses and validates the table (:func:`parse_fit_spec`) into a frozen :class:`FitSpec`;
  every error is a :class:`~workbench.errors.RailbenchInputError` naming the ``fit.`` field, and
  nothing is run before the whole specification has passed;
* evaluates a *population* of parameter vectors as one batch of variants per rail model
  (:func:`evaluate`): one variant per member and per model that a target needs, grouped by what
  a kernel launch must share (:func:`workbench.engine.runner.batch_key`, in practice one launch per rail
  model), prepared with :func:`workbench.engine.runner.prepare` and run with
  :func:`workbench.engine.runner.run_batch`; the claims' metrics come from the same functions the report
  uses (:func:`workbench.analysis.compare.compare_file` on an in-memory result, and
  :func:`workbench.studies.paper.force_amplitude_N`), and the misfit of a member is
  ``sum_i w_i r_i^2`` with ``r_i`` the residual of target i in units of its agreement tolerance;
* fits with :func:`scipy.optimize.differential_evolution` (:func:`fit`), ``vectorized=True`` so that
  each generation is one call, i.e. one batch per rail model; ``polish=False``; seeded;
* tabulates the one-at-a-time sensitivity of each claim to each parameter
  (:func:`sensitivity`) and 1-D scans (:func:`scan`);
* states the implied physical quantities of a parameter set (:func:`implied_quantities`) and a
  plausibility verdict against the cited ranges of ``data/fit/plausible_ranges.toml``
  (:func:`plausibility`).

Why differential evolution: the misfit is a non-smooth function of the parameters (peak values,
spectral maxima within a band, contact loss), possibly multi-modal (resonances crossing a band
edge), and each evaluation is a time integration without gradients. DE is global,
derivative-free, works in a bounded box and -- the decisive property here -- evaluates a whole
generation of trial vectors independently of each other, which maps onto the engine's batched
kernel: ``popsize * n_parameters`` variants per model per launch. Gradient methods would need
finite differences (noisy at the output-sample level) and Nelder-Mead or Bayesian optimisation
evaluate one or a few points at a time, wasting the batch.

Coordinates: the optimiser works in the unit cube, u_j in [0, 1], with
``x_j = lower * (upper/lower)**u_j`` for ``scale = "log"`` (u linear in log10 x) and
``x_j = lower + u_j (upper - lower)`` for ``scale = "linear"``. ``tol`` is scipy's relative
tolerance on the spread of the population's misfits.

Time step: with ``run.time_step_s = 0`` (automatic) a batch runs at the step of its stiffest
member, so a member's metrics would depend on the rest of its generation. :func:`fit`,
:func:`sensitivity` and :func:`scan` therefore first fix ``run.time_step_s`` of every model to
the automatic step of the corners of the parameter box (:func:`fix_time_steps`) -- one prepare,
no run -- so that the objective is a deterministic function of the parameters.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import inspect
import itertools
import json
import math
import os
import re
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..analysis.compare import claim_metrics, metric_unit, percent_change
from ..errors import RailbenchInputError
from .paper import CLOSE_PP, DEFAULT_TOLERANCE
from ..inputs.params import RunConfig, field_unit, to_dict, with_override

FIT_KEYS = {"parameters", "targets", "popsize", "maxiter", "seed", "tol", "mutation", "recombination", "init",
            "sensitivity_points", "time_step_share"}
PARAMETER_KEYS = {"path", "lower", "upper", "scale", "unit", "models"}
TARGET_KEYS = {"claim", "metric", "model", "baseline", "case", "kind", "paper", "expect", "min_effect", "weight",
               "tolerance", "frequency_Hz"}
EXPECTS = ("increase", "decrease", "close")
INITS = ("latinhypercube", "sobol", "halton", "random")
# Misfit of a member whose run failed (unstable step, divergence, non-finite metric): finite, so
# that differential evolution's convergence test (the spread of the misfits) stays defined.
FAILED_MISFIT = 1.0e6
RANGES_FILE = "fit/plausible_ranges.toml"              # under data/ (workbench.inputs.resources.DATA_DIR)
_INDEX = re.compile(r"^(.*)\[(\d+)\]$")


# ------------------------------------------------------------------------------------------
# Specification
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class FitParameter:
    """One fitted input: a dotted path into the run configuration (``track.pad_stiffness_N_per_m``;
    a list element as ``excitation.wheel.levels_dB[0]``) between ``lower`` and ``upper`` in the
    field's own SI unit ``unit``. ``scale``: "log" (bounds > 0; the optimiser moves in log10) or
    "linear". ``models``: the model keys it applies to (empty: every model whose configuration has
    the path, e.g. a web stiffness only the double rails)."""

    path: str
    lower: float
    upper: float
    scale: str = "log"
    unit: str = "-"
    models: tuple[str, ...] = ()

    def to_physical(self, u: np.ndarray) -> np.ndarray:
        """Unit-cube coordinate u in [0, 1] -> value in ``unit``."""
        u = np.asarray(u, dtype=float)
        if self.scale == "log":
            return self.lower * (self.upper / self.lower) ** u
        return self.lower + u * (self.upper - self.lower)

    def to_unit(self, x: np.ndarray) -> np.ndarray:
        """Value in ``unit`` -> unit-cube coordinate (0 at lower, 1 at upper)."""
        x = np.asarray(x, dtype=float)
        if self.scale == "log":
            return np.log10(x / self.lower) / math.log10(self.upper / self.lower)
        return (x - self.lower) / (self.upper - self.lower)

    def reference(self) -> float:
        """Centre of the range in the optimiser's coordinate (geometric mean for log scale) [unit]."""
        return float(self.to_physical(0.5))


@dataclass(frozen=True, kw_only=True)
class FitTarget:
    """One claim to reproduce. ``kind = "change"``: ``metric`` of ``model`` against ``baseline``
    in percent, 100 (m / b - 1), like the report; ``"value"``: the metric of ``model`` itself in
    its SI unit. ``weight`` multiplies its squared residual in the misfit. The residual r is in
    units of the claim's tolerance, and |r| <= 1 is exactly the report's "agrees"
    (workbench.studies.paper.evaluate_claims) for every kind of target:

    * a number, ``paper`` (% or the metric's unit): r = (ours - paper) / tolerance for a change
      (percentage points, default 3) and (ours / paper - 1) / tolerance for a value (relative,
      default 0.25);
    * a qualitative claim, ``expect`` (kind "change" only; the random study's claims have no
      number), an inequality:

      - "increase" (at least ``min_effect`` %, default 1): r = min(0, (ours - min_effect) / tol - 1),
        i.e. 0 from min_effect + tol up, -1 at min_effect, below -1 short of it;
      - "decrease": the mirror image, r = max(0, (ours + min_effect) / tol + 1);
      - "close" (within +-tolerance %, default 5): r = ours / tolerance.

      An inequality's residual is graded over one tolerance inside its edge, so that the optimiser
      prefers a margin over a bare pass and the misfit stays continuous."""

    metric: str
    model: str
    baseline: str | None
    kind: str
    paper: float | None = None
    expect: str | None = None
    min_effect: float = 1.0
    weight: float = 1.0
    tolerance: float = 3.0
    claim: str = ""
    frequency_Hz: float | None = None

    @property
    def name(self) -> str:
        what = f"{self.model} vs {self.baseline}" if self.kind == "change" else self.model
        return f"{self.claim or self.metric} ({what})"

    @property
    def unit(self) -> str:
        """Unit of ``ours`` and ``paper``: % for a change, else the metric's SI unit."""
        return "%" if self.kind == "change" else metric_unit(self.metric)

    @property
    def goal(self) -> float:
        """The value the claim asks for [unit]: the paper's number, or the edge of an inequality
        (+min_effect for "increase", -min_effect for "decrease", 0 for "close")."""
        if self.expect is None:
            return float(self.paper)
        return {"increase": self.min_effect, "decrease": -self.min_effect, "close": 0.0}[self.expect]

    @property
    def goal_text(self) -> str:
        """The claim in a table cell: "+37.5 %", ">= +10 % (increase)", "within +-5 % (close)"."""
        u = self.unit
        if self.expect is None:
            return f"{self.paper:+g} {u}"
        if self.expect == "increase":
            return f"≥ {self.min_effect:+g} {u} (increase)"
        if self.expect == "decrease":
            return f"≤ {-self.min_effect:+g} {u} (decrease)"
        return f"within ±{self.tolerance:g} {u} (close)"

    def residual(self, ours: float) -> float:
        """(ours - goal) / tolerance for a number; for an inequality 0 where it holds, else the
        distance beyond its edge in tolerances plus 1 (so |r| <= 1 is the report's "agrees"). NaN
        where ``ours`` is not finite (a metric that could not be computed fails the member; it
        used to count as an inequality met, min(0, nan) = 0)."""
        if not math.isfinite(ours):
            return float("nan")
        if self.expect == "increase":
            return min(0.0, (ours - self.min_effect) / self.tolerance - 1.0)
        if self.expect == "decrease":
            return max(0.0, (ours + self.min_effect) / self.tolerance + 1.0)
        if self.expect == "close":
            return ours / self.tolerance
        if self.kind == "change":
            return (ours - self.paper) / self.tolerance
        return (ours / self.paper - 1.0) / self.tolerance if self.paper else (ours - self.paper) / self.tolerance

    def reachable(self, values: Sequence[float]) -> bool:
        """Whether the claim is met somewhere in the envelope of ``values`` (finite values of the
        claim found across the ranges): the paper's number inside [min, max]; an inequality met
        (|residual| <= 1) by one of them."""
        vals = [float(v) for v in values if v is not None and math.isfinite(v)]
        if not vals:
            return False
        if self.expect is None:
            return min(vals) - 1e-12 <= self.paper <= max(vals) + 1e-12
        return any(abs(self.residual(v)) <= 1.0 for v in vals)

    def summary(self) -> dict:
        """JSON-ready description (fit documents): the fields, ``name``, ``unit``, ``goal`` and
        ``goal_text``."""
        return {**dataclasses.asdict(self), "name": self.name, "unit": self.unit, "goal": self.goal,
                "goal_text": self.goal_text}


@dataclass(frozen=True, kw_only=True)
class FitSpec:
    """A validated ``[fit]`` table. Optimiser settings (scipy.optimize.differential_evolution):
    ``popsize`` (population = popsize x number of parameters), ``maxiter`` (generations), ``seed``,
    ``tol`` (relative spread of the misfits at convergence), ``mutation``, ``recombination``,
    ``init``. ``sensitivity_points``: values per parameter in :func:`sensitivity`. ``compare``:
    the study's ``[compare]`` settings (window, wheel, bands), so that metrics are those of the
    report. ``receptance``: the study's receptance grid and track length (fmin_Hz, fmax_Hz, df_Hz,
    points_per_decade, bays; set by workbench.studies.study.load_study), from which each member's
    pinned-pinned band is found as the report finds it: the peak of the member's own receptance
    (:func:`pinned_pinned_of`); empty: the closed-form estimate."""

    parameters: tuple[FitParameter, ...]
    targets: tuple[FitTarget, ...]
    popsize: int = 10
    maxiter: int = 30
    seed: int = 0
    tol: float = 0.01
    mutation: tuple[float, float] = (0.5, 1.0)
    recombination: float = 0.7
    init: str = "latinhypercube"
    sensitivity_points: int = 5
    time_step_share: float | None = None     # share of the box's smallest stability limit (None: the runner's 0.8)
    compare: dict = field(default_factory=dict, hash=False)
    model_compare: dict = field(default_factory=dict, hash=False)   # {model key: [compare]} of a joint fit
    receptance: dict = field(default_factory=dict, hash=False)
    model_receptance: dict = field(default_factory=dict, hash=False)   # {model key: receptance} of a joint fit

    def compare_of(self, model: str) -> dict:
        """The [compare] settings the metrics of ``model`` use (its study's, in a joint fit)."""
        return self.model_compare.get(model, self.compare)

    def receptance_of(self, model: str) -> dict:
        """The receptance settings that place the pinned-pinned band of ``model`` (its study's)."""
        return self.model_receptance.get(model, self.receptance)

    def uses_pinned_pinned(self) -> bool:
        """Whether a target's metric is a level in the pinned-pinned band."""
        return any("pinned-pinned" in t.metric for t in self.targets)

    @property
    def n_parameters(self) -> int:
        return len(self.parameters)

    def model_keys(self) -> list[str]:
        """Models the targets need (each member runs once per model)."""
        out: list[str] = []
        for t in self.targets:
            for m in (t.model, t.baseline):
                if m is not None and m not in out:
                    out.append(m)
        return out

    def to_physical(self, U: np.ndarray) -> np.ndarray:
        """[S, N] unit-cube coordinates -> [S, N] values in each parameter's unit."""
        U = np.atleast_2d(np.asarray(U, dtype=float))
        return np.column_stack([p.to_physical(U[:, j]) for j, p in enumerate(self.parameters)])

    def to_unit(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        return np.column_stack([p.to_unit(X[:, j]) for j, p in enumerate(self.parameters)])


def allowed_metrics(compare: Mapping | None = None) -> list[str]:
    """Metric names a target may use: those of [[paper.claims]] (workbench.analysis.compare.claim_metrics)."""
    return claim_metrics((compare or {}).get("bands", {}))


def model_key(model: str, case: Mapping[str, Any] | None = None) -> str:
    """Key of a study variant in a models mapping: the model level, with the levels of the other
    axes in brackets when there are any (``double[order=10]``)."""
    if not case:
        return model
    return f"{model}[" + ",".join(f"{k}={case[k]}" for k in sorted(case)) + "]"


def study_models(study) -> dict[str, RunConfig]:
    """{model key: configuration} of a loaded study (workbench.studies.study.load_study): one entry per
    variant, keyed by :func:`model_key` of its model level and the levels of its other axes, and
    by the bare level too where the level has a single variant."""
    ma = study.model_axis
    if ma is None:
        return {v.label: v.config for v in study.variants}
    out: dict[str, RunConfig] = {}
    count: dict[str, int] = {}
    for v in study.variants:
        lv = v.levels[ma]
        count[lv] = count.get(lv, 0) + 1
        out[model_key(lv, {k: x for k, x in v.levels.items() if k != ma})] = v.config
    for v in study.variants:
        lv = v.levels[ma]
        if count[lv] == 1:
            out[lv] = v.config
    return out


def _number(x: Any, where: str, allowed: str = "must be a finite number") -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise RailbenchInputError(where, x, allowed)
    return float(x)


def _integer(x: Any, where: str, lo: int, hi: int) -> int:
    if isinstance(x, bool) or not isinstance(x, int) or not lo <= x <= hi:
        raise RailbenchInputError(where, x, f"allowed: an integer {lo} <= value <= {hi}")
    return int(x)


def _unknown(table: dict, allowed: set, where: str) -> None:
    bad = sorted(set(table) - allowed)
    if bad:
        near = difflib.get_close_matches(bad[0], sorted(allowed), n=1)
        raise RailbenchInputError(f"{where}.{bad[0]}", table[bad[0]], "unknown key; allowed: " + ", ".join(sorted(allowed)),
                                  f"did you mean {near[0]!r}?" if near else "")


def _split_index(path: str) -> tuple[str, int | None]:
    m = _INDEX.match(path)
    return (m.group(1), int(m.group(2))) if m else (path, None)


def current_value(cfg: RunConfig, path: str) -> Any:
    """The value at a dotted path (list elements as ``name[i]``); AttributeError/IndexError/
    TypeError where the configuration has no such field."""
    base, idx = _split_index(path)
    cur: Any = cfg
    for name in base.split("."):
        if cur is None or not dataclasses.is_dataclass(cur) or name not in {f.name for f in dataclasses.fields(cur)}:
            raise AttributeError(name)
        cur = getattr(cur, name)
    if idx is not None:
        if not isinstance(cur, (list, tuple)):
            raise TypeError(f"{base} is not a list")
        cur = cur[idx]
    elif dataclasses.is_dataclass(cur) or cur is None:
        raise TypeError(f"{base} is a table, not a field")
    return cur


def apply_value(cfg: RunConfig, path: str, value: float) -> RunConfig:
    """``cfg`` with ``path`` set to ``value`` (checked like TOML input by
    :func:`workbench.inputs.params.with_override`; a list element ``name[i]`` replaces that element)."""
    base, idx = _split_index(path)
    if idx is None:
        return with_override(cfg, path, value)
    current_value(cfg, path)                  # the element must exist (IndexError otherwise)
    lst = list(_list_at(cfg, base))
    lst[idx] = value
    return with_override(cfg, base, lst)


def _list_at(cfg: RunConfig, base: str) -> tuple:
    cur: Any = cfg
    for name in base.split("."):
        cur = getattr(cur, name)
    return tuple(cur)


def parameter_unit(cfg: RunConfig, path: str) -> str:
    """SI unit of a fit path (the field's metadata, workbench.inputs.params)."""
    return field_unit(cfg, _split_index(path)[0])


def parse_fit_spec(doc: Mapping[str, Any], models: Mapping[str, RunConfig]) -> FitSpec:
    """Validate the ``[fit]`` table of a study document (a dict as from tomllib) against the model
    configurations it will vary (``models``: model key -> RunConfig, e.g. :func:`study_models`).
    Targets may name a claim of ``[[paper.claims]]`` by its text (``claim = "..."``; metric, model,
    baseline, case, kind, paper, tolerance and frequency are taken from it, the target's own keys
    win) or give them directly. Raises RailbenchInputError naming the ``fit.`` field; runs nothing."""
    fit = doc.get("fit")
    if not isinstance(fit, dict):
        raise RailbenchInputError("fit", fit, "must be a table [fit] with [[fit.parameters]] and [[fit.targets]]")
    _unknown(fit, FIT_KEYS, "fit")
    if not models:
        raise RailbenchInputError("fit", "<models>", "needs at least one model configuration to vary")
    compare = doc.get("compare", {}) if isinstance(doc.get("compare", {}), dict) else {}
    claims = (doc.get("paper") or {}).get("claims", []) if isinstance(doc.get("paper", {}), dict) else []
    if not isinstance(claims, list):
        claims = []

    params_doc = fit.get("parameters")
    if not isinstance(params_doc, list) or not params_doc:
        raise RailbenchInputError("fit.parameters", params_doc, "must be a non-empty array of tables [[fit.parameters]]")
    parameters = []
    for i, p in enumerate(params_doc):
        parameters.append(_parse_parameter(p, f"fit.parameters[{i}]", models))
    paths = [p.path for p in parameters]
    for i, p in enumerate(paths):
        if paths.index(p) != i:
            raise RailbenchInputError(f"fit.parameters[{i}].path", p, "each path may be fitted once")

    targets_doc = fit.get("targets")
    if not isinstance(targets_doc, list) or not targets_doc:
        raise RailbenchInputError("fit.targets", targets_doc, "must be a non-empty array of tables [[fit.targets]]")
    targets = [_parse_target(t, f"fit.targets[{i}]", models, claims, compare) for i, t in enumerate(targets_doc)]

    kw: dict[str, Any] = {}
    if "popsize" in fit:
        kw["popsize"] = _integer(fit["popsize"], "fit.popsize", 2, 1000)
    if "maxiter" in fit:
        kw["maxiter"] = _integer(fit["maxiter"], "fit.maxiter", 1, 100000)
    if "seed" in fit:
        kw["seed"] = _integer(fit["seed"], "fit.seed", 0, 2**63 - 1)
    if "sensitivity_points" in fit:
        kw["sensitivity_points"] = _integer(fit["sensitivity_points"], "fit.sensitivity_points", 2, 100)
    if "time_step_share" in fit:
        share = _number(fit["time_step_share"], "fit.time_step_share")
        if not 0.05 <= share <= 0.8:
            raise RailbenchInputError("fit.time_step_share", share, "allowed: 0.05 <= share <= 0.8 (the share of the "
                                      "smallest stability limit over the parameter box that the fixed step takes)")
        kw["time_step_share"] = share
    if "tol" in fit:
        kw["tol"] = _number(fit["tol"], "fit.tol")
        if not 0 < kw["tol"] < 1:
            raise RailbenchInputError("fit.tol", fit["tol"], "allowed: 0 < tol < 1 (relative spread of the misfits)")
    if "mutation" in fit:
        m = fit["mutation"]
        vals = m if isinstance(m, list) else [m, m]
        if len(vals) != 2:
            raise RailbenchInputError("fit.mutation", m, "must be a number or [low, high] with 0 <= low <= high < 2")
        lo, hi = (_number(x, "fit.mutation") for x in vals)
        if not 0 <= lo <= hi < 2:
            raise RailbenchInputError("fit.mutation", m, "allowed: 0 <= low <= high < 2")
        kw["mutation"] = (lo, hi)
    if "recombination" in fit:
        kw["recombination"] = _number(fit["recombination"], "fit.recombination")
        if not 0 <= kw["recombination"] <= 1:
            raise RailbenchInputError("fit.recombination", fit["recombination"], "allowed: 0 <= recombination <= 1")
    if "init" in fit:
        if fit["init"] not in INITS:
            raise RailbenchInputError("fit.init", fit["init"], "allowed: one of " + ", ".join(INITS))
        kw["init"] = fit["init"]
    spec = FitSpec(parameters=tuple(parameters), targets=tuple(targets), compare=dict(compare), **kw)
    check_spec(spec, models)
    return spec


def _parse_parameter(p: Any, where: str, models: Mapping[str, RunConfig]) -> FitParameter:
    if not isinstance(p, dict):
        raise RailbenchInputError(where, p, "must be a table")
    _unknown(p, PARAMETER_KEYS, where)
    path = p.get("path")
    if not isinstance(path, str) or not path:
        raise RailbenchInputError(f"{where}.path", path, "must be a dotted path into the run configuration, "
                                  "e.g. 'track.pad_stiffness_N_per_m'")
    scale = p.get("scale", "log")
    if scale not in ("log", "linear"):
        raise RailbenchInputError(f"{where}.scale", scale, "allowed: one of 'log', 'linear'")
    if "lower" not in p or "upper" not in p:
        missing = "lower" if "lower" not in p else "upper"
        raise RailbenchInputError(f"{where}.{missing}", None, "missing: give the bound in the field's SI unit")
    lower = _number(p["lower"], f"{where}.lower")
    upper = _number(p["upper"], f"{where}.upper")
    if not lower < upper:
        raise RailbenchInputError(f"{where}.upper", upper, f"allowed: > lower = {lower:g} (bounds inverted or equal)")
    if scale == "log" and lower <= 0:
        raise RailbenchInputError(f"{where}.lower", lower, "allowed: > 0 for scale = 'log' (use scale = 'linear')")
    names = p.get("models", [])
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise RailbenchInputError(f"{where}.models", names, "must be a list of model names")
    for n in names:
        if n not in models:
            raise RailbenchInputError(f"{where}.models", n, "allowed: " + ", ".join(models))
    unit = p.get("unit")
    if unit is not None and not isinstance(unit, str):
        raise RailbenchInputError(f"{where}.unit", unit, "must be the field's unit (text)")
    par = FitParameter(path=path, lower=lower, upper=upper, scale=scale, unit=unit or "", models=tuple(names))
    return _check_parameter(par, where, models)


def _check_parameter(par: FitParameter, where: str, models: Mapping[str, RunConfig]) -> FitParameter:
    """The path must exist in the named models (or in at least one), both bounds must be values
    the field accepts there, and a stated unit must be the field's."""
    names = list(par.models) or list(models)
    found, first_error = [], None
    for n in names:
        try:
            current_value(models[n], par.path)
        except (AttributeError, IndexError, TypeError) as exc:
            first_error = first_error or f"model {n!r}: {exc}"
            continue
        found.append(n)
    if par.models and len(found) < len(names):
        raise RailbenchInputError(f"{where}.path", par.path, "must name a field of every listed model's configuration",
                                  first_error or "")
    if not found:
        raise RailbenchInputError(f"{where}.path", par.path, "no such field in the run configuration of any model ("
                                  + ", ".join(names) + ")", first_error or "")
    for n in found:
        for key, val in (("lower", par.lower), ("upper", par.upper)):
            try:
                apply_value(models[n], par.path, val)
            except RailbenchInputError as exc:
                raise RailbenchInputError(f"{where}.{key}", val, f"not accepted by {exc.field} of model {n!r}: "
                                          f"{exc.allowed}") from None
    unit = parameter_unit(models[found[0]], par.path)
    if par.unit and par.unit != unit:
        raise RailbenchInputError(f"{where}.unit", par.unit, f"must be the field's unit {unit!r} (bounds are in it)")
    return dataclasses.replace(par, unit=unit, models=tuple(found))


def _parse_target(t: Any, where: str, models: Mapping[str, RunConfig], claims: list, compare: Mapping) -> FitTarget:
    if not isinstance(t, dict):
        raise RailbenchInputError(where, t, "must be a table")
    _unknown(t, TARGET_KEYS, where)
    merged: dict[str, Any] = {}
    if "claim" in t:
        texts = [c.get("claim") for c in claims if isinstance(c, dict)]
        if not isinstance(t["claim"], str) or t["claim"] not in texts:
            near = difflib.get_close_matches(str(t["claim"]), [x for x in texts if isinstance(x, str)], n=1)
            raise RailbenchInputError(f"{where}.claim", t["claim"], "allowed: the claim text of one of the study's "
                                      "[[paper.claims]]" + (": " + "; ".join(map(repr, texts)) if texts else " (it has none)"),
                                      f"did you mean {near[0]!r}?" if near else "")
        matches = [c for c in claims if isinstance(c, dict) and c.get("claim") == t["claim"]]
        if len(matches) > 1 and "case" in t:
            want = {a: str(v) for a, v in t["case"].items()} if isinstance(t["case"], dict) else None
            matches = [c for c in matches if {a: str(v) for a, v in c.get("case", {}).items()} == want]
        if len(matches) != 1:
            raise RailbenchInputError(f"{where}.claim", t["claim"], "must name one claim: the study has "
                                      f"{len(matches)} with this text; add case = {{axis = level}} to pick one")
        c = matches[0]
        merged.update({k: c[k] for k in ("claim", "metric", "model", "baseline", "case", "kind", "paper", "expect",
                                         "min_effect", "tolerance", "frequency_Hz") if k in c})
    merged.update(t)
    metrics = allowed_metrics(compare)
    metric = merged.get("metric")
    if metric not in metrics:
        raise RailbenchInputError(f"{where}.metric", metric, "allowed: " + ", ".join(metrics))
    kind = merged.get("kind", "change")
    if kind not in ("change", "value"):
        raise RailbenchInputError(f"{where}.kind", kind, "allowed: one of 'change', 'value'")
    case = merged.get("case", {})
    if not isinstance(case, dict):
        raise RailbenchInputError(f"{where}.case", case, "must be a table {axis = level}")
    keys = ("model", "baseline") if kind == "change" else ("model",)
    resolved = {}
    for k in keys:
        name = merged.get(k)
        if not isinstance(name, str):
            raise RailbenchInputError(f"{where}.{k}", name, "must name a model: " + ", ".join(models))
        key = model_key(name, {a: str(v) for a, v in case.items()})
        if key not in models:
            raise RailbenchInputError(f"{where}.{k}", key, "allowed: " + ", ".join(models))
        resolved[k] = key
    paper, expect, effect = None, None, 1.0
    if "paper" in merged:
        paper = _number(merged["paper"], f"{where}.paper")
        if kind == "value" and paper == 0:
            raise RailbenchInputError(f"{where}.paper", paper, "allowed: != 0 for kind = 'value' (relative residual)")
    elif "expect" in merged:
        expect = merged["expect"]
        if expect not in EXPECTS:
            raise RailbenchInputError(f"{where}.expect", expect, "allowed: one of " + ", ".join(map(repr, EXPECTS)))
        if kind != "change":
            raise RailbenchInputError(f"{where}.kind", kind, "allowed: 'change' for a claim with 'expect' (an "
                                      "inequality on the percent change against the baseline)")
        effect = _number(merged.get("min_effect", 1.0), f"{where}.min_effect")
        if effect < 0:
            raise RailbenchInputError(f"{where}.min_effect", effect, "allowed: >= 0 [%]")
    else:
        raise RailbenchInputError(f"{where}.paper", None, "missing: a fit needs the paper's number (% for kind = "
                                  "'change') or an 'expect' (increase, decrease, close); claims with only "
                                  "'paper_text' cannot be fitted")
    weight = _number(merged.get("weight", 1.0), f"{where}.weight")
    if weight <= 0:
        raise RailbenchInputError(f"{where}.weight", weight, "allowed: > 0")
    default_tol = CLOSE_PP if expect == "close" else DEFAULT_TOLERANCE[kind]
    tol = _number(merged.get("tolerance", default_tol), f"{where}.tolerance")
    if tol <= 0:
        raise RailbenchInputError(f"{where}.tolerance", tol, "allowed: > 0 (percentage points for a change, "
                                  "relative for a value)")
    freq = None
    if metric == "force_amplitude_N":
        freq = _number(merged.get("frequency_Hz"), f"{where}.frequency_Hz",
                       "must be a frequency [Hz] for metric = force_amplitude_N")
        if freq <= 0:
            raise RailbenchInputError(f"{where}.frequency_Hz", freq, "allowed: > 0 Hz")
    claim = merged.get("claim", "")
    if not isinstance(claim, str):
        raise RailbenchInputError(f"{where}.claim", claim, "must be text")
    return FitTarget(metric=metric, model=resolved["model"], baseline=resolved.get("baseline"), kind=kind,
                     paper=paper, expect=expect, min_effect=effect, weight=weight, tolerance=tol, claim=claim,
                     frequency_Hz=freq)


def check_spec(spec: FitSpec, models: Mapping[str, RunConfig]) -> None:
    """Re-check a FitSpec (also one built in Python) against the models; runs nothing."""
    if not spec.parameters or not spec.targets:
        raise RailbenchInputError("fit", "<spec>", "needs at least one parameter and one target")
    for i, p in enumerate(spec.parameters):
        where = f"fit.parameters[{i}]"
        if p.scale not in ("log", "linear"):
            raise RailbenchInputError(f"{where}.scale", p.scale, "allowed: one of 'log', 'linear'")
        if not (math.isfinite(p.lower) and math.isfinite(p.upper)) or not p.lower < p.upper:
            raise RailbenchInputError(f"{where}.upper", p.upper, f"allowed: > lower = {p.lower:g}")
        if p.scale == "log" and p.lower <= 0:
            raise RailbenchInputError(f"{where}.lower", p.lower, "allowed: > 0 for scale = 'log'")
        _check_parameter(p, where, models)
    for i, t in enumerate(spec.targets):
        where = f"fit.targets[{i}]"
        allowed = allowed_metrics(spec.compare_of(t.model))
        if t.metric not in allowed:
            raise RailbenchInputError(f"{where}.metric", t.metric, "allowed: " + ", ".join(allowed))
        if t.kind not in ("change", "value"):
            raise RailbenchInputError(f"{where}.kind", t.kind, "allowed: one of 'change', 'value'")
        for k, name in (("model", t.model), ("baseline", t.baseline if t.kind == "change" else t.model)):
            if name not in models:
                raise RailbenchInputError(f"{where}.{k}", name, "allowed: " + ", ".join(models))
        if t.weight <= 0 or t.tolerance <= 0:
            raise RailbenchInputError(f"{where}.weight", t.weight, "weight and tolerance must be > 0")
        if t.expect is None and (t.paper is None or not math.isfinite(t.paper)):
            raise RailbenchInputError(f"{where}.paper", t.paper, "must be a finite number, or give 'expect'")
        if t.expect is not None and (t.expect not in EXPECTS or t.kind != "change" or t.min_effect < 0):
            raise RailbenchInputError(f"{where}.expect", t.expect, "allowed: one of " + ", ".join(map(repr, EXPECTS))
                                      + ", with kind = 'change' and min_effect >= 0")


# ------------------------------------------------------------------------------------------
# Batched evaluation
# ------------------------------------------------------------------------------------------
@dataclass
class Evaluation:
    """Result of evaluating S parameter vectors. ``params`` [S, N] in each parameter's unit;
    ``ours`` [S, n_targets] in each target's unit (% for a change); ``residuals`` [S, n_targets]
    (in tolerances); ``misfit`` [S] = sum_i w_i r_i^2 (FAILED_MISFIT where a run failed);
    ``failed`` [S]; ``n_variants`` run, ``n_batches`` kernel launches, ``wall_s`` seconds."""

    params: np.ndarray
    ours: np.ndarray
    residuals: np.ndarray
    misfit: np.ndarray
    failed: np.ndarray
    n_variants: int = 0
    n_batches: int = 0
    wall_s: float = 0.0


def member_config(spec: FitSpec, models: Mapping[str, RunConfig], key: str, x: Sequence[float],
                  label: str = "") -> RunConfig:
    """The configuration of model ``key`` with the parameter vector ``x`` (in each parameter's
    unit) applied to the parameters that act on that model."""
    cfg = models[key]
    for p, val in zip(spec.parameters, x):
        if key in p.models:
            cfg = apply_value(cfg, p.path, float(val))
    return dataclasses.replace(cfg, label=label or cfg.label)


_PP_CACHE: dict[str, float] = {}


def pinned_pinned_of(cfg: RunConfig, receptance: Mapping) -> float:
    """Pinned-pinned frequency [Hz] of the rail of ``cfg`` as a study's report places its band:
    the peak of the rail's own point receptance (workbench.studies.study_run.execute_receptance:
    the same rail model, track and residual flexibility) searched, as detect_resonances does,
    within +-25 % of the closed-form estimate, on the study's receptance grid (``receptance``:
    fmin_Hz, fmax_Hz, df_Hz, points_per_decade, bays) - only the grid points inside that window
    are solved, which is all the peak search reads. Where no peak is found (or ``receptance`` is
    empty) the closed-form estimate, as the report falls back to. Cached by input."""
    from ..analysis.receptance import frequency_grid
    from ..model.rail_modal import pinned_pinned_estimate_Hz
    from .study_run import execute_receptance, receptance_rail
    est = pinned_pinned_estimate_Hz(receptance_rail(cfg, cfg.rail.model).layers[0], cfg.track.sleeper_spacing_m)
    if not receptance:
        return est
    key = repr((cfg.rail, cfg.track, cfg.vehicle, cfg.contact.residual_flexibility, sorted(receptance.items())))
    if key not in _PP_CACHE:
        f = frequency_grid(receptance["fmin_Hz"], receptance["fmax_Hz"], receptance["df_Hz"],
                           receptance.get("points_per_decade", 0))
        f = f[(f >= 0.75 * est) & (f <= 1.25 * est)]
        pp = float("nan")
        if f.size >= 3:
            pp = execute_receptance(cfg, cfg.rail.model, f, int(receptance["bays"]))[1]["pinned_pinned_peak_Hz"]
        _PP_CACHE[key] = pp if math.isfinite(pp) else est
    return _PP_CACHE[key]


def _variant_data(batch, arrays: dict, i: int, key: str, member: int, receptance: Mapping | None = None):
    """One variant of a finished batch as workbench.schema.results.VariantData (in memory), with the same
    results, units and model data that a result file carries (workbench.schema.store), so that
    workbench.analysis.compare.compare_file computes the metrics exactly as for the report.
    ``receptance`` not None: the pinned-pinned band from the rail's receptance peak
    (:func:`pinned_pinned_of`), else from the closed-form estimate."""
    from ..model.rail_modal import pinned_pinned_estimate_Hz
    from ..schema.results import VariantData
    from ..schema.layout import RESULTS
    cfg = batch.variants[i]
    veh = arrays["o_veh"][i]                 # [T, (displacement, velocity, acceleration), 10 DOF]
    T = arrays["o_force"].shape[1]
    res = {"wheel_rail_force": arrays["o_force"][i], "vehicle_displacement": veh[:, 0],
           "vehicle_acceleration": veh[:, 2]}
    units = {k: RESULTS[k][1] for k in res}
    model = {"static_wheel_load": np.array(batch.statics[i].wheel_load_N),
             "wheel_initial_position": np.array(batch.models[i].wheel_x0_m),
             "speed": np.array(cfg.run.speed_m_per_s)}
    v = VariantData(label=cfg.label, batch="fit", row=i, rail_model=cfg.rail.model,
                    levels={"model": key, "member": str(member)}, time_s=np.arange(T) * batch.decim * batch.dt_s,
                    results=res, units=units, model=model, batch_attrs={}, layers=[],
                    config={"excitation": to_dict(cfg.excitation)})       # the excitation's onset (compare)
    v.pinned_pinned_Hz = (pinned_pinned_estimate_Hz(cfg.rail.layers[0], batch.geom.sleeper_spacing_m)
                          if receptance is None else pinned_pinned_of(cfg, receptance))
    return v


def _prepare_group(cfgs: list[RunConfig], jobs: list[int]) -> list[tuple[Any, list[int]]]:
    """Prepare one group of variants as one batch: [(batch, its jobs)], or (None, [job]) for a
    variant that cannot be prepared. A batch that cannot be prepared as a whole (a member's step
    not stable, a different mode count) is split in halves, down to single variants."""
    import warnings

    from ..engine.runner import prepare
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return [(prepare(cfgs), jobs)]
    except (RailbenchInputError, np.linalg.LinAlgError):
        if len(cfgs) == 1:
            return [(None, jobs)]
        h = len(cfgs) // 2
        return _prepare_group(cfgs[:h], jobs[:h]) + _prepare_group(cfgs[h:], jobs[h:])


def _run_groups(cfg_groups: list[tuple[list[RunConfig], list[int]]], stats: dict,
                finished: Callable[[list[int], list], None]) -> None:
    """Prepare and run every group (one batch each, :func:`_prepare_group`), calling
    ``finished(jobs, done)`` per batch with ``done`` per job (batch, arrays, row) or None where
    it failed. While one batch steps in the workers (engine.executor.shared_workers), the parent
    prepares the next and computes the metrics of the last: the same batches and results as one
    after the other."""
    from ..engine.runner import start_batch, suggested_workers
    from kernels import layout as LY
    pending = None

    def collect(p):
        b, jobs, wait = p
        arrays = wait().arrays
        status = arrays["diag"][:, LY.DG_STATUS]
        finished(jobs, [None if status[i] >= 0 else (b, arrays, i) for i in range(len(jobs))])
    for cfgs, jobs in cfg_groups:
        for b, part in _prepare_group(cfgs, jobs):
            if b is None:
                finished(part, [None])
                continue
            # one worker per core when the stepping pays for starting them (runner.suggested_workers);
            # workers give bit-identical results (tests/test_kernel_twin.py)
            started = (b, part, start_batch(b, suggested_workers(b)))
            stats["n_batches"] += 1
            stats["n_variants"] += len(part)
            if pending is not None:
                collect(pending)
            pending = started
    if pending is not None:
        collect(pending)


def _metric_values(items: list[tuple[Any, dict, int]], keys: list[str], members: list[int], targets,
                   compare: Mapping, receptance: Mapping | None = None) -> list[dict[str, float]]:
    """Claim metrics of finished variants, with workbench.analysis.compare.compare_file on an in-memory
    result file (same window, wheel and bands as the report; the pinned-pinned band from
    ``receptance`` as :func:`_variant_data` says) and workbench.studies.paper.force_amplitude_N."""
    from ..analysis.compare import compare_file
    from .paper import force_amplitude_N
    from ..schema.results import ResultFile
    vs = [_variant_data(b, a, i, k, m, receptance) for (b, a, i), k, m in zip(items, keys, members)]
    rf = ResultFile(path=Path("<fit>"), kind="study", attrs={}, variants=vs, model_axis="model",
                    compare_settings=dict(compare))
    from ..analysis.compare import claim_value
    table = compare_file(rf, baseline=keys[0])
    wheel = int(compare.get("wheel", 1)) - 1
    out = []
    for v in vs:
        vals = {}
        for t in targets:
            if t.metric == "force_amplitude_N":
                vals[_metric_id(t)] = force_amplitude_N(v, float(t.frequency_Hz), wheel=wheel,
                                                        run_in_s=float(compare.get("run_in_s", 0.0)))
            else:
                vals[t.metric] = claim_value(table, v.label, t.metric)
        out.append(vals)
    return out


def _metric_id(t: FitTarget) -> str:
    return f"force_amplitude_N@{t.frequency_Hz}" if t.metric == "force_amplitude_N" else t.metric


def config_key(cfg: RunConfig) -> str:
    """Everything that enters a variant's run except its label (exact float reprs): two jobs with
    the same key give the same metrics (a variant's results do not depend on the rest of its
    batch at a fixed time step; tests/test_fit.py)."""
    return repr((cfg.vehicle, cfg.track, cfg.rail, cfg.contact, cfg.excitation, cfg.run))


def evaluate(spec: FitSpec, models: Mapping[str, RunConfig], X: np.ndarray,
             memo: dict[str, dict[str, float] | None] | None = None) -> Evaluation:
    """Evaluate the population X [S, N] (values in each parameter's unit): one variant per member
    and per model the targets need, all run together -- one kernel launch per group of variants
    that must share a launch (workbench.engine.runner.batch_key: rail model, web kind, time step, ...).
    Returns the targets' values, residuals and the weighted misfit per member.

    Identical runs are run once: jobs with the same :func:`config_key` (the single rail of every
    web-stiffness point, the reference point shared by each parameter's sweep) and the same metric
    settings (the studies of a joint fit may differ in their [compare]) share one variant.
    ``memo`` {config key: metrics, None where the run failed}, when given, carries finished runs
    across calls with the same ``spec`` (sensitivity and web scans) and is updated."""
    from ..engine.runner import batch_key
    t0 = time.perf_counter()
    X = np.atleast_2d(np.asarray(X, dtype=float))
    S = X.shape[0]
    keys = spec.model_keys()
    jobs: list[tuple[int, str, RunConfig]] = []
    failed = np.zeros(S, dtype=bool)
    for s in range(S):
        for k in keys:
            try:
                jobs.append((s, k, member_config(spec, models, k, X[s], label=f"member {s}: {k}")))
            except RailbenchInputError:
                failed[s] = True
    memo = {} if memo is None else memo
    pp = spec.uses_pinned_pinned()                 # only then each member's receptance peak is needed
    cmps = {k: json.dumps([spec.compare_of(k), spec.receptance_of(k) if pp else None], sort_keys=True, default=str)
            for k in keys}
    ckeys = [config_key(c) + "|" + cmps[k] for _, k, c in jobs]      # same run and same metric settings
    todo: dict[str, int] = {}                       # config key -> the job that runs it
    for j, ck in enumerate(ckeys):
        if ck not in memo and ck not in todo:
            todo[ck] = j
    groups: dict[tuple, list[int]] = {}
    for j in todo.values():                         # one launch per batch key and per study's [compare]
        groups.setdefault((batch_key(jobs[j][2]), cmps[jobs[j][1]]), []).append(j)
    stats = {"n_batches": 0, "n_variants": 0}

    def finished(idx: list[int], done: list) -> None:
        ok = [(j, d) for j, d in zip(idx, done) if d is not None]
        for j, d in zip(idx, done):
            if d is None:
                memo[ckeys[j]] = None
        if ok:                                      # compare_file per kernel launch (one batch: one time axis)
            k0 = jobs[ok[0][0]][1]
            vals = _metric_values([d for _, d in ok], [jobs[j][1] for j, _ in ok], [jobs[j][0] for j, _ in ok],
                                  spec.targets, spec.compare_of(k0), spec.receptance_of(k0) if pp else None)
            for (j, _), v in zip(ok, vals):
                memo[ckeys[j]] = v
    # runner.prepare pins BLAS to one thread
    _run_groups([([jobs[j][2] for j in idx], idx) for idx in groups.values()], stats, finished)
    metrics: dict[tuple[int, str], dict[str, float]] = {}
    for (s, k, _), ck in zip(jobs, ckeys):
        if memo[ck] is None:
            failed[s] = True
        else:
            metrics[(s, k)] = memo[ck]
    nT = len(spec.targets)
    ours = np.full((S, nT), np.nan)
    res = np.full((S, nT), np.nan)
    for s in range(S):
        if failed[s]:
            continue
        for i, t in enumerate(spec.targets):
            mid = _metric_id(t)
            val = metrics[(s, t.model)][mid]
            if t.kind == "change":
                b = metrics[(s, t.baseline)][mid]
                val = percent_change(val, b)
            ours[s, i] = val
            res[s, i] = t.residual(val)
    w = np.array([t.weight for t in spec.targets])
    misfit = np.sum(w * res ** 2, axis=1)
    bad = failed | ~np.isfinite(misfit)
    misfit[bad] = FAILED_MISFIT
    return Evaluation(params=X, ours=ours, residuals=res, misfit=misfit, failed=bad, n_variants=stats["n_variants"],
                      n_batches=stats["n_batches"], wall_s=time.perf_counter() - t0)


def fix_time_steps(spec: FitSpec, models: Mapping[str, RunConfig]) -> dict[str, RunConfig]:
    """``models`` with ``run.time_step_s`` fixed where it was automatic (0): the automatic step of
    one batch holding the model at every corner of the parameter box (all 2^N corners for N <= 6;
    above, 64 corners drawn with the fit's seed besides the 2N one-at-a-time extremes and the
    centre: the extremes alone missed the stiffest corners, whose members were then refused), found by workbench.engine.runner.prepare (static
    solves and stability estimates, no time integration). A fixed step makes each member's
    metrics independent of the rest of its generation. The controlling corner is checked exactly
    (amplification matrix, on the 40-bay surrogate for long rails); ``fit.time_step_share`` lowers
    the share of the smallest limit the step takes (default 0.8) where a box needs more margin."""
    import warnings

    from ..engine.runner import prepare
    N = spec.n_parameters
    if N <= 6:
        U = np.array(list(itertools.product((0.0, 1.0), repeat=N)))
    else:
        U = np.full((2 * N + 1, N), 0.5)
        for j in range(N):
            U[2 * j, j], U[2 * j + 1, j] = 0.0, 1.0
        corners = np.random.default_rng(spec.seed).integers(0, 2, size=(64, N)).astype(float)
        U = np.vstack([U, np.ones((1, N)), np.zeros((1, N)), corners])
    X = spec.to_physical(U)
    out = dict(models)
    for key in spec.model_keys():
        if models[key].run.time_step_s > 0:
            continue
        cfgs = [member_config(spec, models, key, x) for x in X]
        if spec.time_step_share is not None:     # a smaller share, where a box needs a margin of its own
            cfgs = [with_override(c, "run.stability_safety", spec.time_step_share) for c in cfgs]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            b = prepare(cfgs)
        out[key] = with_override(models[key], "run.time_step_s", b.dt_s)
    return out


# ------------------------------------------------------------------------------------------
# The fit
# ------------------------------------------------------------------------------------------
@dataclass
class FitResult:
    """Outcome of :func:`fit`. ``best`` {path: value in its unit}; ``misfit`` of the best member;
    ``targets``: per target claim, unit, paper, ours, residual (in tolerances) and weight;
    ``generations``, ``n_evaluations`` (members evaluated), ``n_variants`` and ``n_batches`` (runs
    and kernel launches, cached members excluded), ``wall_s``; ``message`` from scipy;
    ``history``: the best misfit after each generation; ``models``: the configurations used
    (with the fixed time steps); ``best_configs``: each model at the best parameters."""

    spec: FitSpec
    best: dict[str, float]
    misfit: float
    targets: list[dict]
    generations: int
    n_evaluations: int
    n_variants: int
    n_batches: int
    wall_s: float
    message: str
    history: list[float]
    models: dict[str, RunConfig]
    best_configs: dict[str, RunConfig]


def spec_hash(spec: FitSpec, models: Mapping[str, RunConfig]) -> str:
    """SHA-256 of the specification, the full input of every model it uses and the version of the
    metrics' definitions (resume and reuse key)."""
    from ..analysis.compare import METRICS_VERSION
    payload = {"metrics_version": METRICS_VERSION, "spec": dataclasses.asdict(spec),
               "models": {k: {s: to_dict(getattr(models[k], s)) for s in ("vehicle", "track", "rail", "contact",
                                                                         "excitation", "run")}
                          for k in spec.model_keys()}}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()


class _Cache:
    """Evaluated members keyed by their exact unit-cube coordinates (float.hex), optionally kept in
    a JSON file: a rerun with the same seed proposes the same vectors and finds them here, so an
    interrupted fit resumes without rerunning what it had done (written atomically after each
    generation)."""

    def __init__(self, path: str | Path | None, key: str, n_targets: int):
        self.path = Path(path) if path else None
        self.key = key
        self.rows: dict[str, tuple[float, list[float]]] = {}
        self.n_targets = n_targets
        if self.path is not None and self.path.is_file():
            try:
                data = json.loads(self.path.read_text())
            except (OSError, ValueError):
                data = {}
            if data.get("key") == key:
                self.rows = {k: (float(v[0]), [float(x) for x in v[1]]) for k, v in data.get("rows", {}).items()}

    @staticmethod
    def id(u: np.ndarray) -> str:
        return ",".join(float(x).hex() for x in u)

    def save(self) -> None:
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(json.dumps({"key": self.key, "rows": self.rows}))
        os.replace(tmp, self.path)


def _de_kwargs(spec: FitSpec) -> dict:
    from scipy.optimize import differential_evolution
    kw = dict(popsize=spec.popsize, maxiter=spec.maxiter, tol=spec.tol, atol=0.0, mutation=spec.mutation,
              recombination=spec.recombination, init=spec.init, polish=False, vectorized=True,
              updating="deferred")
    if "rng" in inspect.signature(differential_evolution).parameters:
        kw["rng"] = spec.seed
    else:                                                     # scipy < 1.15
        kw["seed"] = spec.seed
    return kw


def fit(spec: FitSpec, models: Mapping[str, RunConfig], cache_path: str | Path | None = None,
        progress: Callable[[int, float], None] | None = None) -> FitResult:
    """Differential evolution over the unit cube of ``spec``'s parameters (module docstring):
    each generation's trial vectors are one call of the vectorised objective, i.e. one
    :func:`evaluate` -- one kernel launch per rail model. ``cache_path``: JSON file of evaluated
    members (resume, see _Cache). ``progress(generation, best_misfit)`` after each generation."""
    from scipy.optimize import differential_evolution
    check_spec(spec, models)
    t0 = time.perf_counter()
    models = fix_time_steps(spec, models)
    cache = _Cache(cache_path, spec_hash(spec, models), len(spec.targets))
    counts = {"evaluations": 0, "n_variants": 0, "n_batches": 0, "calls": 0}
    history: list[float] = []

    def objective(U_T: np.ndarray) -> np.ndarray:
        U = np.atleast_2d(U_T.T) if U_T.ndim == 2 else U_T[None, :]
        ids = [cache.id(u) for u in U]
        todo = [s for s, i in enumerate(ids) if i not in cache.rows]
        if todo:
            ev = evaluate(spec, models, spec.to_physical(U[todo]))
            for s, m, o in zip(todo, ev.misfit, ev.ours):
                cache.rows[ids[s]] = (float(m), [float(x) for x in o])
            counts["n_variants"] += ev.n_variants
            counts["n_batches"] += ev.n_batches
            cache.save()
        counts["evaluations"] += len(U)
        counts["calls"] += 1
        f = np.array([cache.rows[i][0] for i in ids])
        history.append(float(min(f.min(), history[-1])) if history else float(f.min()))
        return f

    def callback(*args, **kwargs):
        if progress is not None:
            progress(counts["calls"] - 1, history[-1] if history else float("nan"))

    res = differential_evolution(objective, [(0.0, 1.0)] * spec.n_parameters, callback=callback, **_de_kwargs(spec))
    u = np.clip(np.asarray(res.x, dtype=float), 0.0, 1.0)
    x = spec.to_physical(u[None, :])[0]
    row = cache.rows.get(cache.id(u))
    if row is None:                                 # res.x is always an evaluated member; safety net
        ev = evaluate(spec, models, x[None, :])
        row = (float(ev.misfit[0]), [float(v) for v in ev.ours[0]])
    targets = []
    for t, ours in zip(spec.targets, row[1]):
        targets.append({"claim": t.name, "metric": t.metric, "kind": t.kind, "unit": t.unit, "paper": t.paper,
                        "goal": t.goal, "goal_text": t.goal_text, "ours": ours, "residual": t.residual(ours),
                        "weight": t.weight, "tolerance": t.tolerance})
    best = {p.path: float(v) for p, v in zip(spec.parameters, x)}
    return FitResult(spec=spec, best=best, misfit=row[0], targets=targets, generations=max(0, counts["calls"] - 1),
                     n_evaluations=counts["evaluations"], n_variants=counts["n_variants"],
                     n_batches=counts["n_batches"], wall_s=time.perf_counter() - t0, message=str(res.message),
                     history=history, models=dict(models),
                     best_configs={k: member_config(spec, models, k, x) for k in spec.model_keys()})


# ------------------------------------------------------------------------------------------
# Sensitivity and scans
# ------------------------------------------------------------------------------------------
def reference_point(spec: FitSpec, reference: Mapping[str, float] | None = None) -> np.ndarray:
    """[N] reference values: ``reference[path]`` where given, else the centre of each range (in the
    optimiser's coordinate: the geometric mean for log scale)."""
    ref = dict(reference or {})
    bad = sorted(set(ref) - {p.path for p in spec.parameters})
    if bad:
        raise RailbenchInputError(f"reference.{bad[0]}", ref[bad[0]], "allowed: a fit parameter's path: "
                                  + ", ".join(p.path for p in spec.parameters))
    out = []
    for p in spec.parameters:
        if p.path in ref:
            v = _number(ref[p.path], f"reference.{p.path}")
            if not p.lower <= v <= p.upper:
                raise RailbenchInputError(f"reference.{p.path}", v, f"allowed: {p.lower:g} .. {p.upper:g} [{p.unit}]")
            out.append(v)
        else:
            out.append(p.reference())
    return np.array(out)


def sensitivity(spec: FitSpec, models: Mapping[str, RunConfig], points: int | None = None,
                reference: Mapping[str, float] | None = None, memo: dict | None = None) -> list[dict]:
    """One-at-a-time sensitivity: each parameter at ``points`` values across its range (evenly in
    the optimiser's coordinate), the others at the reference (:func:`reference_point`); every
    point of every parameter in one :func:`evaluate` call (one launch per rail model).

    One row per (parameter, target): ``parameter``, ``unit``, ``target``, ``target_unit`` (% for a
    change claim: percentage points), ``values`` (the parameter's values), ``ours`` (the target at
    each), ``paper``, ``per_decade``: the least-squares slope of ``ours`` against log10 of the
    parameter, i.e. the claim's change per decade of the parameter [target_unit per decade]
    (for a linear-scale parameter with lower <= 0: per unit of the parameter, ``slope_unit`` says
    which), ``span``: max - min of ``ours`` across the range, ``misfit``: the member misfits.
    ``memo``: finished runs shared with other calls (:func:`evaluate`)."""
    n = int(points or spec.sensitivity_points)
    models = fix_time_steps(spec, models)
    x0 = reference_point(spec, reference)
    grid = np.linspace(0.0, 1.0, n)
    X, owner = [], []
    for j, p in enumerate(spec.parameters):
        for u in grid:
            x = x0.copy()
            x[j] = float(p.to_physical(u))
            X.append(x)
            owner.append(j)
    ev = evaluate(spec, models, np.array(X), memo=memo)
    owner = np.array(owner)
    rows = []
    for j, p in enumerate(spec.parameters):
        sel = owner == j
        xs = ev.params[sel, j]
        per_decade = p.lower > 0
        abscissa = np.log10(xs) if per_decade else xs
        for i, t in enumerate(spec.targets):
            y = ev.ours[sel, i]
            ok = np.isfinite(y) & ~ev.failed[sel]
            slope = float(np.polyfit(abscissa[ok], y[ok], 1)[0]) if ok.sum() >= 2 else float("nan")
            rows.append({"parameter": p.path, "unit": p.unit, "target": t.name, "target_unit": t.unit,
                         "values": xs.tolist(), "ours": y.tolist(), "paper": t.paper, "goal": t.goal,
                         "goal_text": t.goal_text,
                         "per_decade": slope, "slope_unit": f"{t.unit} per decade" if per_decade
                         else f"{t.unit} per {p.unit}",
                         "span": float(np.nanmax(y) - np.nanmin(y)) if ok.any() else float("nan"),
                         "misfit": ev.misfit[sel].tolist()})
    return rows


def sensitivity_markdown(rows: list[dict]) -> str:
    """The sensitivity rows as a Markdown table (change per decade and span across the range)."""
    lines = ["| parameter | claim | change per decade | span across range | paper |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| `{r['parameter']}` [{r['unit']}] | {r['target']} | {r['per_decade']:+.3g} {r['slope_unit']} "
                     f"| {r['span']:.3g} {r['target_unit']} | {r['goal_text']} |")
    return "\n".join(lines)


def scan(spec: FitSpec, models: Mapping[str, RunConfig], path: str, values: Sequence[float],
         reference: Mapping[str, float] | None = None, memo: dict | None = None) -> Evaluation:
    """1-D scan: the fit parameter ``path`` at each of ``values`` (its unit), the others at the
    reference, as one :func:`evaluate` call. Scanning the web stiffness for both web kinds: give
    both as models (``double-continuous``, ``double-discrete``) and one target per kind."""
    names = [p.path for p in spec.parameters]
    if path not in names:
        raise RailbenchInputError("scan.path", path, "allowed: a fit parameter's path: " + ", ".join(names))
    j = names.index(path)
    p = spec.parameters[j]
    vals = np.asarray(values, dtype=float)
    if vals.ndim != 1 or not vals.size or np.any(vals < p.lower) or np.any(vals > p.upper):
        raise RailbenchInputError("scan.values", list(values), f"allowed: values within {p.lower:g} .. {p.upper:g} [{p.unit}]")
    models = fix_time_steps(spec, models)
    X = np.tile(reference_point(spec, reference), (vals.size, 1))
    X[:, j] = vals
    return evaluate(spec, models, X, memo=memo)


# ------------------------------------------------------------------------------------------
# Implied physical quantities and plausibility
# ------------------------------------------------------------------------------------------
def implied_quantities(cfg: RunConfig) -> dict[str, float]:
    """Closed-form physical quantities of a configuration (estimates, not the engine's solution):

    * ``web_cut_on_Hz``: head-foot antiphase cut-on of a double rail,
      sqrt(k_web (1/m_h + 1/m_f)) / (2 pi) (m = rho A per metre; NaN for a single rail);
    * ``support_stiffness_N_per_m``: one rail seat's layers in series (pad; ballast; subgrade, as
      many as ``track.support_layers`` uses; ballast shear ignored);
    * ``track_point_stiffness_N_per_m``: Winkler beam on the smeared supports, 8 EI beta^3 with
      beta = (s / 4 EI)^(1/4), s = support stiffness / l_s (EI of the whole rail: head + foot for a
      double rail, which has no composite stiffness; Hetenyi 1946);
    * ``rail_on_pad_Hz``: sqrt(s_p / m) / (2 pi), s_p = pad stiffness / l_s, m the rail's mass per
      metre (Thompson, Railway Noise and Vibration, eq. 3.5);
    * ``pinned_pinned_Hz``: first simply supported Timoshenko mode of one bay of the wheel-side
      layer (workbench.model.rail_modal.pinned_pinned_estimate_Hz)."""
    from ..model.rail_modal import pinned_pinned_estimate_Hz
    tr, rail = cfg.track, cfg.rail
    ls = tr.sleeper_spacing_m
    layers = rail.layers
    m = sum(s.mass_per_length_kg_per_m for s in layers)
    EI = sum(s.bending_stiffness_N_m2 for s in layers)
    springs = [tr.pad_stiffness_N_per_m, tr.ballast_stiffness_N_per_m, tr.subgrade_stiffness_N_per_m][:tr.support_layers]
    k_seat = 1.0 / sum(1.0 / k for k in springs)
    s = k_seat / ls
    beta = (s / (4.0 * EI)) ** 0.25
    web = float("nan")
    if rail.n_layers == 2 and rail.web is not None:
        mh, mf = (x.mass_per_length_kg_per_m for x in layers)
        web = math.sqrt(rail.web.stiffness_N_per_m2 * (1.0 / mh + 1.0 / mf)) / (2 * math.pi)
    return {"web_cut_on_Hz": web, "support_stiffness_N_per_m": k_seat,
            "track_point_stiffness_N_per_m": 8.0 * EI * beta ** 3,
            "rail_on_pad_Hz": math.sqrt(tr.pad_stiffness_N_per_m / ls / m) / (2 * math.pi),
            "pinned_pinned_Hz": pinned_pinned_estimate_Hz(layers[0], ls)}


def load_ranges(path: str | Path | None = None) -> dict[str, dict]:
    """The plausible ranges (data/fit/plausible_ranges.toml): {key: {quantity, lower, upper, unit,
    status, sources, note}}; ``quantity`` is a configuration path (list elements without index)
    or an implied quantity of :func:`implied_quantities`."""
    from ..inputs.resources import DATA_DIR
    p = Path(path) if path else DATA_DIR / RANGES_FILE
    with open(p, "rb") as fh:
        doc = tomllib.load(fh)
    return doc.get("range", {})


def ranges_hash(ranges: Mapping[str, dict] | None = None) -> str:
    """SHA-256 of the plausible ranges (:func:`load_ranges`): a fit document stores it, so that a
    document reused by its (unchanged) :func:`spec_hash` has its verdicts and conflicts, which
    read the ranges, re-derived when the ranges file changed."""
    ranges = load_ranges() if ranges is None else ranges
    return hashlib.sha256(json.dumps(ranges, sort_keys=True, default=str).encode()).hexdigest()


def within_plausible(spec: FitSpec, ranges: Mapping[str, dict] | None = None) -> FitSpec:
    """``spec`` with every parameter's bounds cut to its cited range (data/fit/plausible_ranges.toml,
    matched by configuration path; ranges whose status is ``blocked`` are left out): the fit of
    ``railbench fit --plausible``, which asks whether any plausible track meets the claims. A
    parameter whose bounds miss its range altogether is an error naming both."""
    ranges = load_ranges() if ranges is None else ranges
    by_quantity = {r["quantity"]: r for r in ranges.values() if r.get("status") != "blocked"}
    params = []
    for p in spec.parameters:
        r = by_quantity.get(_split_index(p.path)[0])
        if r is None:
            params.append(p)
            continue
        lo = max(p.lower, float(r["lower"])) if r.get("lower") is not None else p.lower
        hi = min(p.upper, float(r["upper"])) if r.get("upper") is not None else p.upper
        if not lo < hi:
            raise RailbenchInputError(f"fit.parameters {p.path}", f"[{p.lower:g}, {p.upper:g}] {p.unit}",
                                      f"allowed with --plausible: bounds that overlap the cited range "
                                      f"[{r.get('lower')}, {r.get('upper')}] {r.get('unit', p.unit)}")
        params.append(dataclasses.replace(p, lower=lo, upper=hi))
    return dataclasses.replace(spec, parameters=tuple(params))


def plausibility(best_configs: Mapping[str, RunConfig], spec: FitSpec, ranges: Mapping[str, dict] | None = None) -> list[dict]:
    """A verdict per fitted parameter (and per implied web cut-on) against the cited ranges:
    'inside', 'below' or 'above' the range, 'no cited range', or 'range blocked' where the
    range's ``status`` is blocked (a range that needs a reference not built here). The web's
    range is derived from the cross-section (workbench.analysis.rail_family)."""
    ranges = load_ranges() if ranges is None else ranges
    by_quantity = {r["quantity"]: (k, r) for k, r in ranges.items()}
    out = []
    seen = set()
    for p in spec.parameters:
        key = next((k for k in p.models if k in best_configs), None)
        if key is None:              # the parameter acts on no model a target reads
            continue
        cfg = best_configs[key]
        value = float(current_value(cfg, p.path))
        quantity = _split_index(p.path)[0]
        items = [(quantity, value, p.unit)]
        if quantity.startswith("rail.web."):
            items.append(("web_cut_on_Hz", implied_quantities(cfg)["web_cut_on_Hz"], "Hz"))
        for q, v, unit in items:
            if (q, key) in seen:
                continue
            seen.add((q, key))
            name, r = by_quantity.get(q, (None, None))
            if r is None:
                verdict, lo, hi, src, note = "no cited range", None, None, [], ""
            else:
                lo, hi, src, note = r.get("lower"), r.get("upper"), r.get("sources", []), r.get("note", "")
                if r.get("status") == "blocked":
                    verdict = "range blocked"
                elif lo is not None and v < lo:
                    verdict = "below"
                elif hi is not None and v > hi:
                    verdict = "above"
                else:
                    verdict = "inside"
            out.append({"quantity": q, "model": key, "value": v, "unit": unit, "lower": lo, "upper": hi,
                        "verdict": verdict, "sources": src, "note": note})
    return out


def joint_spec(parts: Sequence[tuple[str, FitSpec, Mapping[str, RunConfig]]]) -> tuple[FitSpec, dict[str, RunConfig]]:
    """One fit over several studies' claims with *one* track: ``parts`` are (study name, its
    validated FitSpec, its models). The models are renamed ``<study>:<key>``; the targets keep
    their claims, named with the study; every parameter (the union by path) acts on every model
    of every study that has the field, so that a member is one track for all the claims. A path
    given by two studies must have the same bounds, scale and unit. Each model's metrics use its
    own study's [compare] settings. Optimiser: the largest popsize and maxiter, the first seed,
    the smallest tol, sensitivity_points and time_step_share of the parts."""
    if len(parts) < 2:
        raise RailbenchInputError("STUDY", [p[0] for p in parts], "a joint fit needs two or more studies")
    models: dict[str, RunConfig] = {}
    model_compare: dict[str, dict] = {}
    model_receptance: dict[str, dict] = {}
    targets: list[FitTarget] = []
    by_path: dict[str, tuple[str, FitParameter]] = {}
    for name, spec, ms in parts:
        for k, cfg in ms.items():
            models[f"{name}:{k}"] = cfg
            model_compare[f"{name}:{k}"] = dict(spec.compare)
            model_receptance[f"{name}:{k}"] = dict(spec.receptance)
        for t in spec.targets:
            targets.append(dataclasses.replace(t, model=f"{name}:{t.model}",
                                               baseline=f"{name}:{t.baseline}" if t.baseline else None,
                                               claim=f"{name}: {t.claim or t.metric}"))
        for p in spec.parameters:
            if p.path in by_path:
                first, q = by_path[p.path]
                if (q.lower, q.upper, q.scale, q.unit) != (p.lower, p.upper, p.scale, p.unit):
                    raise RailbenchInputError(f"{name}: fit.parameters.{p.path}", f"{p.lower:g} .. {p.upper:g} {p.scale}",
                                              f"must equal {first}'s {q.lower:g} .. {q.upper:g} {q.scale} [{q.unit}] "
                                              "in a joint fit (one track for every claim)")
            else:
                by_path[p.path] = (name, p)
    params = tuple(_check_parameter(dataclasses.replace(p, models=()), f"fit.parameters.{p.path}", models)
                   for _, p in by_path.values())
    specs = [sp for _, sp, _ in parts]
    shares = [sp.time_step_share for sp in specs if sp.time_step_share is not None]
    spec = FitSpec(parameters=params, targets=tuple(targets), popsize=max(sp.popsize for sp in specs),
                   maxiter=max(sp.maxiter for sp in specs), seed=specs[0].seed, tol=min(sp.tol for sp in specs),
                   mutation=specs[0].mutation, recombination=specs[0].recombination, init=specs[0].init,
                   sensitivity_points=min(sp.sensitivity_points for sp in specs),
                   time_step_share=min(shares) if shares else None, compare=dict(specs[0].compare),
                   model_compare=model_compare, receptance=dict(specs[0].receptance),
                   model_receptance=model_receptance)
    check_spec(spec, models)
    return spec, models


def run_fit(doc: Mapping[str, Any], models: Mapping[str, RunConfig], cache_path: str | Path | None = None,
            progress: Callable[[int, float], None] | None = None) -> FitResult:
    """Validate the ``[fit]`` table of ``doc`` (:func:`parse_fit_spec`; nothing runs if it fails),
    then :func:`fit`."""
    return fit(parse_fit_spec(doc, models), models, cache_path=cache_path, progress=progress)
