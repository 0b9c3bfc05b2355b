"""Issue 14: fitting the parameters the seed paper does not print (workbench.studies.fit).

The expensive tests use one tiny configuration: a single Timoshenko rail (modes to 300 Hz, 3 m end
margins), 0.02 s at 300 km/h over one 0.1 m harmonic, output at 5 kHz."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest

from helpers import PEAK_FORCE_CLAIM, config_text, configs, tiny_study_head
from workbench.studies import fit as F
from workbench.inputs.config import load_config_text
from workbench.errors import RailbenchInputError

PAD = "track.pad_stiffness_N_per_m"
BALLAST = "track.ballast_stiffness_N_per_m"


def _tiny(rail: str = "single", extra: str = ""):
    return configs(rail=rail, duration=0.02, rate=5000.0, cutoff=300.0, margin=3.0, periods=1, start=0.3,
                   extra=extra)[0]


def _doc(**fit_over) -> dict:
    doc = {"compare": {"window": "boxcar"},
           "paper": {"claims": [
               {"claim": "Peak force", "metric": "peak_wheel_rail_force_N", "kind": "change", "model": "double",
                "baseline": "single", "paper": 9.0},
               {"claim": "Attenuation", "metric": "force_attenuation_time_s", "kind": "change", "model": "double",
                "baseline": "single", "expect": "decrease"},
               {"claim": "Spectrum", "metric": "peak_wheel_rail_force_N", "kind": "value", "model": "double",
                "paper_text": "Figure 10 only"}]},
           "fit": {"popsize": 5, "maxiter": 3, "seed": 1,
                   "parameters": [{"path": PAD, "lower": 3e7, "upper": 3e8, "scale": "log", "unit": "N/m"},
                                  {"path": "rail.web.stiffness_N_per_m2", "lower": 1e9, "upper": 2e10}],
                   "targets": [{"claim": "Peak force", "weight": 2.0}]}}
    doc["fit"].update(fit_over)
    return doc


@pytest.fixture(scope="module")
def two_models():
    return {"single": _tiny("single"), "double": _tiny("double")}


def test_metric_names_are_those_of_the_comparison():
    """Oracle: workbench.analysis.compare.time_metrics, whose keys are the metric names claims use."""
    from workbench.analysis.compare import time_metrics
    t = np.linspace(0, 0.01, 11)
    keys = time_metrics(t, np.ones(11), np.zeros(11), np.zeros(11), 1.0).keys()
    assert tuple(keys) == tuple(F.allowed_metrics()[:len(keys)])


def test_a_claim_named_by_its_text_fills_the_target(two_models):
    """Oracle: the [[paper.claims]] entry of the document: metric, model, baseline, kind and the
    paper's number come from it, the target's weight from the target; the web parameter acts only
    on the model whose configuration has a web."""
    spec = F.parse_fit_spec(_doc(), two_models)
    t = spec.targets[0]
    assert (t.metric, t.model, t.baseline, t.kind, t.paper, t.weight) == (
        "peak_wheel_rail_force_N", "double", "single", "change", 9.0, 2.0)
    assert t.tolerance == 3.0 and t.unit == "%"
    assert spec.parameters[0].models == ("single", "double")
    assert spec.parameters[1].models == ("double",)
    assert spec.parameters[1].unit == "N/m^2"
    assert (spec.popsize, spec.maxiter, spec.seed) == (5, 3, 1)


def _bad(mutate):
    doc = _doc()
    mutate(doc)
    return doc


BAD_CASES = {
    "inverted bounds": (lambda d: d["fit"]["parameters"][0].update(lower=3e8, upper=3e7), "fit.parameters[0].upper"),
    "log scale, zero lower bound": (lambda d: d["fit"]["parameters"][0].update(lower=0.0), "fit.parameters[0].lower"),
    "nonexistent path": (lambda d: d["fit"]["parameters"][0].update(path="track.pad_stifness_N_per_m"),
                         "fit.parameters[0].path"),
    "nonexistent section": (lambda d: d["fit"]["parameters"][0].update(path="trak.pad_stiffness_N_per_m"),
                            "fit.parameters[0].path"),
    "a table, not a field": (lambda d: d["fit"]["parameters"][0].update(path="rail.web"), "fit.parameters[0].path"),
    "web on a model without web": (lambda d: d["fit"]["parameters"][1].update(models=["single"]),
                                   "fit.parameters[1].path"),
    "bound outside the field's range": (lambda d: d["fit"]["parameters"][0].update(
        path="track.sleeper_spacing_m", lower=0.05, upper=0.7, unit="m"), "fit.parameters[0].lower"),
    "wrong unit": (lambda d: d["fit"]["parameters"][0].update(unit="kN/m"), "fit.parameters[0].unit"),
    "repeated path": (lambda d: d["fit"]["parameters"].append(dict(d["fit"]["parameters"][0])),
                      "fit.parameters[2].path"),
    "unknown claim": (lambda d: d["fit"]["targets"][0].update(claim="Peak forse"), "fit.targets[0].claim"),
    "unknown metric": (lambda d: d["fit"]["targets"].__setitem__(0, {"metric": "peak_force", "model": "double",
                                                                     "baseline": "single", "paper": 9.0}),
                       "fit.targets[0].metric"),
    "unknown model": (lambda d: d["fit"]["targets"].__setitem__(0, {"metric": "peak_wheel_rail_force_N",
                                                                    "model": "triple", "baseline": "single",
                                                                    "paper": 9.0}), "fit.targets[0].model"),
    "claim with neither number nor expect": (lambda d: d["fit"]["targets"].__setitem__(0, {"claim": "Spectrum"}),
                                             "fit.targets[0].paper"),
    "unknown expect": (lambda d: d["fit"]["targets"].__setitem__(0, {"claim": "Attenuation", "expect": "larger"}),
                       "fit.targets[0].expect"),
    "expect on a value": (lambda d: d["fit"]["targets"].__setitem__(0, {"claim": "Spectrum", "expect": "increase"}),
                          "fit.targets[0].kind"),
    "negative min_effect": (lambda d: d["fit"]["targets"].__setitem__(0, {"claim": "Attenuation",
                                                                          "min_effect": -1.0}),
                            "fit.targets[0].min_effect"),
    "unknown key in [fit]": (lambda d: d["fit"].update(popsiz=5), "fit.popsiz"),
    "unknown key in a parameter": (lambda d: d["fit"]["parameters"][0].update(bound=1.0), "fit.parameters[0].bound"),
    "unknown key in a target": (lambda d: d["fit"]["targets"][0].update(wieght=1.0), "fit.targets[0].wieght"),
    "popsize too small": (lambda d: d["fit"].update(popsize=1), "fit.popsize"),
    "time-step share above the runner's": (lambda d: d["fit"].update(time_step_share=0.95), "fit.time_step_share"),
    "no parameters": (lambda d: d["fit"].update(parameters=[]), "fit.parameters"),
}


@pytest.mark.parametrize("case", list(BAD_CASES))
def test_an_invalid_fit_section_is_refused_naming_the_field_and_nothing_runs(case, two_models, monkeypatch):
    """Oracle: the study-file convention (workbench.errors): RailbenchInputError whose field is the
    dotted ``fit.`` path of the bad entry; workbench.engine.runner.prepare and run_batch are never
    called (they raise here if they are)."""
    import workbench.engine.runner as runner

    def forbidden(*a, **k):
        raise AssertionError("a run was started before the fit section was valid")
    monkeypatch.setattr(runner, "prepare", forbidden)
    monkeypatch.setattr(runner, "run_batch", forbidden)
    mutate, field = BAD_CASES[case]
    with pytest.raises(RailbenchInputError) as exc:
        F.run_fit(_bad(mutate), two_models)
    assert exc.value.field == field, str(exc.value)


def test_a_list_element_can_be_fitted():
    """Oracle: the polygon level of the configuration (26 dB re 1 um, set here) is replaced at
    index 0 only; an index beyond the list is refused as a path."""
    extra = ('\n[excitation.wheel]\nkind = "polygon"\norders = [19, 20]\nlevels_dB = [26.0, 20.0]\nwheels = [1]\n')
    cfg = _tiny(extra=extra)
    assert F.current_value(cfg, "excitation.wheel.levels_dB[0]") == 26.0
    new = F.apply_value(cfg, "excitation.wheel.levels_dB[0]", 30.0)
    assert new.excitation.wheel.levels_dB == (30.0, 20.0)
    doc = {"fit": {"parameters": [{"path": "excitation.wheel.levels_dB[0]", "lower": -10.0, "upper": 40.0,
                                   "scale": "linear", "unit": "dB re 1 um"}],
                   "targets": [{"metric": "force_amplitude_N", "frequency_Hz": 586.0, "model": "base",
                                "kind": "value", "paper": 5e3}]}}
    spec = F.parse_fit_spec(doc, {"base": cfg})
    assert spec.targets[0].frequency_Hz == 586.0
    doc["fit"]["parameters"][0]["path"] = "excitation.wheel.levels_dB[2]"
    with pytest.raises(RailbenchInputError) as exc:
        F.parse_fit_spec(doc, {"base": cfg})
    assert exc.value.field == "fit.parameters[0].path"


def test_unit_coordinates_map_the_bounds_and_decades():
    """Oracle: u = 0 and 1 give the bounds; on a log scale u = 1/2 is the geometric mean and equal
    steps in u are equal ratios."""
    p = F.FitParameter(path=PAD, lower=1e7, upper=1e9, scale="log", unit="N/m")
    x = p.to_physical(np.array([0.0, 0.5, 1.0]))
    assert np.allclose(x, [1e7, 1e8, 1e9], rtol=1e-12)
    assert np.allclose(p.to_unit(x), [0.0, 0.5, 1.0])
    q = F.FitParameter(path="track.sleeper_mass_kg", lower=80.0, upper=200.0, scale="linear", unit="kg")
    assert q.reference() == pytest.approx(140.0)


def _recovery_doc(truth_values: dict, popsize: int, maxiter: int, seed: int) -> dict:
    return {"compare": {"window": "boxcar"},
            "fit": {"popsize": popsize, "maxiter": maxiter, "seed": seed, "tol": 1e-8,
                    "parameters": [{"path": PAD, "lower": 3e7, "upper": 3e8},
                                   {"path": BALLAST, "lower": 6e7, "upper": 6e8}],
                    "targets": [{"metric": m, "model": "single", "kind": "value", "paper": v}
                                for m, v in truth_values.items()]}}


METRICS = ("rms 200-1000 Hz", "rms 0-200 Hz", "peak_wheelset_displacement_m")


def test_differential_evolution_recovers_two_parameters_from_synthetic_targets(taichi_cpu):
    """Oracle: the engine itself. Targets are the three metrics of the tiny track at pad
    stiffness 1.0e8 N/m and ballast stiffness 3.0e8 N/m (noise-free; the pad mainly moves the
    200-1000 Hz force, the ballast the 0-200 Hz force and the wheelset displacement, measured
    with workbench.studies.fit.sensitivity); differential evolution started from the whole box
    (3e7..3e8, 6e7..6e8 N/m) must find both within 2 % (measured: 0.01 % and 0.03 %), with one
    kernel launch per generation (one rail model)."""
    models = {"single": _tiny()}
    truth = {PAD: 1.0e8, BALLAST: 3.0e8}
    probe = F.parse_fit_spec(_recovery_doc({m: 1.0 for m in METRICS}, 6, 25, 2), models)
    models = F.fix_time_steps(probe, models)
    assert models["single"].run.time_step_s > 0
    ev = F.evaluate(probe, models, np.array([[truth[PAD], truth[BALLAST]]]))
    assert not ev.failed.any() and np.all(np.isfinite(ev.ours))
    paper = dict(zip(METRICS, (float(x) for x in ev.ours[0])))
    res = F.run_fit(_recovery_doc(paper, 6, 25, 2), models)
    for path, want in truth.items():
        assert abs(res.best[path] / want - 1) < 0.02, (path, res.best[path], want)
    assert res.misfit < 1e-3
    assert all(abs(t["residual"]) < 0.05 for t in res.targets)
    assert res.n_batches == res.generations + 1            # the initial population and each generation
    assert res.n_evaluations == 12 * (res.generations + 1)   # popsize 6 x 2 parameters per call
    assert res.history == sorted(res.history, reverse=True)
    assert res.best_configs["single"].track.pad_stiffness_N_per_m == pytest.approx(res.best[PAD])


def test_a_rerun_resumes_from_its_cache_without_running(taichi_cpu, tmp_path):
    """Oracle: the first run of the same seeded fit. The rerun, given the first run's cache file,
    must propose the same members (same seed and misfits), find each in the cache and run no
    variant, and end at the same best point. The cache's folder need not exist yet (``railbench
    fit --out new/folder``)."""
    models = F.fix_time_steps(F.parse_fit_spec(_recovery_doc({METRICS[0]: 1e4}, 5, 2, 7), {"single": _tiny()}),
                              {"single": _tiny()})
    doc = _recovery_doc({METRICS[0]: 1.0e4}, 5, 2, 7)
    cache = tmp_path / "not" / "yet" / "fit-cache.json"
    first = F.run_fit(doc, models, cache_path=cache)
    assert first.n_variants == 10 * (first.generations + 1) and cache.is_file()
    again = F.run_fit(doc, models, cache_path=cache)
    assert again.n_variants == 0 and again.n_batches == 0
    assert again.best == first.best and again.misfit == first.misfit
    other = copy.deepcopy(doc)
    other["fit"]["targets"][0]["paper"] = 2.0e4            # a changed specification does not reuse the cache
    assert F._Cache(cache, F.spec_hash(F.parse_fit_spec(other, models), models), 1).rows == {}


def test_sensitivity_is_the_change_per_decade_and_independent_of_the_batch(taichi_cpu):
    """Oracle: each end point of each parameter evaluated on its own (a batch of one member). With
    two points per parameter the change per decade is (y(upper) - y(lower)) / log10(upper/lower),
    and the values of the shared batch must equal the single-member values (the time step is
    fixed, so a member does not depend on its batch) to 1e-9."""
    models = {"single": _tiny()}
    spec = F.parse_fit_spec(_recovery_doc({METRICS[0]: 1.0, METRICS[2]: 1.0}, 5, 2, 0), models)
    models = F.fix_time_steps(spec, models)
    rows = F.sensitivity(spec, models, points=2)
    assert len(rows) == 4
    x0 = F.reference_point(spec)
    for r in rows:
        j = [p.path for p in spec.parameters].index(r["parameter"])
        i = [t.name for t in spec.targets].index(r["target"])
        p = spec.parameters[j]
        ends = []
        for v in (p.lower, p.upper):
            x = x0.copy()
            x[j] = v
            ends.append(float(F.evaluate(spec, models, x[None, :]).ours[0, i]))
        assert np.allclose(r["ours"], ends, rtol=1e-9, atol=0)
        assert r["per_decade"] == pytest.approx((ends[1] - ends[0]) / math.log10(p.upper / p.lower), rel=1e-9)
        assert r["slope_unit"].endswith("per decade")
    assert "| parameter |" in F.sensitivity_markdown(rows)


def _web_fit(two_models) -> tuple:
    """(spec, models with fixed steps) of a one-parameter fit: the web stiffness 1e9-2e10 N/m^2,
    the peak force double vs single (+5 %) as its target."""
    doc = {"compare": {"window": "boxcar"},
           "fit": {"parameters": [{"path": "rail.web.stiffness_N_per_m2", "lower": 1e9, "upper": 2e10}],
                   "targets": [{"metric": "peak_wheel_rail_force_N", "model": "double", "baseline": "single",
                                "kind": "change", "paper": 5.0}]}}
    spec = F.parse_fit_spec(doc, two_models)
    return spec, F.fix_time_steps(spec, two_models)


def test_identical_runs_are_run_once_and_equal_to_running_them_again(taichi_cpu, two_models):
    """Oracle: the same members evaluated without sharing (a fresh memo per call). A scan of the
    web stiffness over 3 values runs the double rail 3 times and the single rail -- which has no
    web -- once (4 variants, not 6); the centre value given twice runs once more nowhere; a
    second call with the shared memo runs nothing; all three give equal values to 1e-12."""
    spec, models = _web_fit(two_models)
    X = np.array([[1e9], [4e9], [4e9], [2e10]])
    memo: dict = {}
    ev = F.evaluate(spec, models, X, memo=memo)
    assert ev.n_variants == 4 and len(memo) == 4
    again = F.evaluate(spec, models, X, memo=memo)
    assert again.n_variants == 0 and again.n_batches == 0
    alone = [F.evaluate(spec, models, x[None, :]) for x in X]
    assert all(a.n_variants == 2 for a in alone)
    ref = np.array([a.ours[0, 0] for a in alone])
    np.testing.assert_allclose(ev.ours[:, 0], ref, rtol=1e-12, atol=0)
    np.testing.assert_array_equal(again.ours, ev.ours)
    assert ev.ours[1, 0] == ev.ours[2, 0] and len(set(ev.ours[:, 0])) == 3


def test_a_fit_evaluation_in_shared_workers_equals_the_in_process_one(taichi_cpu, two_models, monkeypatch):
    """Oracle: the same members evaluated in this process, one batch after another. With the fit's
    pool of spawned workers (engine.executor.shared_workers) each batch is split over two workers
    and started without waiting, the next batch prepared meanwhile: the metrics must be equal
    within 1e-12 relative (the workers' one-thread kernel is a second compilation of the same sums,
    rounded differently in the last bits: measured 1e-13; bit for bit when this runtime has one
    thread too), and the pool must be spawned once for every batch of two evaluations (it was
    spawned again per batch: 1.7-1.9 s each)."""
    from workbench.engine import executor, runner
    spec, models = _web_fit(two_models)
    X = np.array([[1e9], [4e9], [2e10]])
    ref = F.evaluate(spec, models, X)
    pools = []
    real = executor.spawned_pool

    def counted(*a, **kw):
        pools.append(a)
        return real(*a, **kw)
    monkeypatch.setattr(executor, "spawned_pool", counted)
    monkeypatch.setattr(runner, "suggested_workers", lambda b, cores=None: min(2, b.V))
    with executor.shared_workers(2):
        ev = F.evaluate(spec, models, X)
        again = F.evaluate(spec, models, X[::-1])
    assert len(pools) == 1 and ev.n_batches == 2
    from workbench.engine.runtime import kernel_lanes
    same = np.testing.assert_array_equal if kernel_lanes() == 1 else \
        (lambda x, y: np.testing.assert_allclose(x, y, rtol=1e-12, atol=0))
    same(ev.ours, ref.ours)
    same(again.ours, ref.ours[::-1])


def test_implied_quantities_and_plausibility():
    """Oracles: the seed double rail's web was chosen for a 5.0 kHz head-foot antiphase cut-on
    (data/rail/seed_table2_double.toml: k_web = (2 pi 5000)^2 mu); the rail-on-pad frequency is
    Thompson's sqrt(s/m)/(2 pi); the verdicts follow the ranges file (Zhai's 60e6 N/m pad inside,
    2e9 N/m above; the web's 5 kHz inside the cross-section's derived range, a 2.3 kHz web below
    it). The ranges file's web bounds are those derived from the cross-section
    (data/rail/sections/web_cut_on_60kg.toml) and, for the stiffness, (2 pi f)^2 mu of the seed's
    head and foot at its ends (3 significant digits, rounded inwards). Two implied quantities
    against the engine's own solves of the discrete seed single track: the pinned-pinned closed
    form against the peak of the track's receptance (fit.pinned_pinned_of; within 0.5 %, measured
    0.017 %), and Hetenyi's point stiffness 8 EI beta^3 of the smeared support against the static
    deflection under 100 kN by the direct solve (tests/helpers.track_static, 400 modes): within 5 %
    at mid-span and above a sleeper (measured +2.2 % and +4.3 %: the discrete, shear-coupled
    supports are stiffer than the smeared Winkler bed)."""
    from workbench.analysis.rail_family import load_range
    (cfg,), _ = load_config_text(config_text(rail="double"))
    q = F.implied_quantities(cfg)
    assert q["web_cut_on_Hz"] == pytest.approx(5000.0, rel=1e-3)
    m = sum(s.mass_per_length_kg_per_m for s in cfg.rail.layers)
    assert q["rail_on_pad_Hz"] == pytest.approx(math.sqrt(60e6 / 0.6 / m) / (2 * math.pi))
    assert q["support_stiffness_N_per_m"] < 60e6
    # independent oracles: the engine's own solves of the discrete track (seed single rail)
    from helpers import rail_displacement, track_static
    single = configs(rail="single")[0]
    qs = F.implied_quantities(single)
    grid = {"fmin_Hz": 20.0, "fmax_Hz": 2500.0, "df_Hz": 0.0, "points_per_decade": 200, "bays": 60}
    assert qs["pinned_pinned_Hz"] == pytest.approx(F.pinned_pinned_of(single, grid), rel=5e-3)   # measured 0.017 %
    L, ls = 60.0, single.track.sleeper_spacing_m
    for x_load in (L / 2, L / 2 + ls / 2):            # mid-span, above a sleeper
        m, x, _ = track_static(single, L, ls, 400, x_load)
        k_engine = 1.0e5 / rail_displacement(m, x, 0, np.array([x_load]))[0]
        assert k_engine == pytest.approx(qs["track_point_stiffness_N_per_m"], rel=0.05), x_load
    ranges = F.load_ranges()
    for r in ranges.values():
        assert r["sources"] and r["status"] in ("bracket", "assumed", "derived", "blocked")
    web, derived = ranges["web_cut_on"], load_range()
    assert web["status"] == "derived"
    assert (web["lower"], web["upper"]) == (derived["lower_Hz"], derived["upper_Hz"])
    mh, mf = (x.mass_per_length_kg_per_m for x in cfg.rail.layers)
    mu = mh * mf / (mh + mf)
    for f, k in ((web["lower"], ranges["web_stiffness"]["lower"]), (web["upper"], ranges["web_stiffness"]["upper"])):
        assert k == pytest.approx((2 * math.pi * f) ** 2 * mu, rel=2e-3)
        # rounded inwards: a web at either stiffness bound has its cut-on inside the cut-on range
        f_k = F.implied_quantities(F.apply_value(cfg, "rail.web.stiffness_N_per_m2", k))["web_cut_on_Hz"]
        assert web["lower"] <= f_k <= web["upper"]
    spec = F.parse_fit_spec(_doc(), {"single": _tiny("single"), "double": cfg})
    verdicts = {(v["quantity"], v["model"]): v["verdict"] for v in F.plausibility({"single": cfg, "double": cfg}, spec)}
    assert verdicts[(PAD, "single")] == "inside"
    assert verdicts[("web_cut_on_Hz", "double")] == "inside"
    soft = F.apply_value(cfg, "rail.web.stiffness_N_per_m2", (2 * math.pi * 2300.0) ** 2 * mu)
    verdicts = {(v["quantity"], v["model"]): v["verdict"] for v in F.plausibility({"single": cfg, "double": soft}, spec)}
    assert verdicts[("web_cut_on_Hz", "double")] == "below"
    stiff = F.apply_value(cfg, PAD, 2e9)
    verdicts = {(v["quantity"], v["model"]): v["verdict"] for v in F.plausibility({"single": stiff, "double": cfg}, spec)}
    assert verdicts[(PAD, "single")] == "above"


@pytest.mark.parametrize("expect, min_effect, tol", [("increase", 10.0, 3.0), ("decrease", 1.0, 2.0),
                                                    ("close", 1.0, 5.0)])
def test_an_inequality_target_agrees_exactly_where_the_report_says_agrees(expect, min_effect, tol, two_models):
    """Oracle: the report's verdict rule for a claim with ``expect`` (workbench.studies.paper.
    evaluate_claims, one case): "increase" agrees iff ours >= min_effect, "decrease" iff
    ours <= -min_effect, "close" iff |ours| <= tolerance. The target's residual must satisfy
    |r| <= 1 exactly there, be 0 one tolerance inside the edge of an increase / decrease, grow by
    1 per tolerance outside, and be continuous (no jump at the edge)."""
    doc = _doc(targets=[{"claim": "Attenuation", "expect": expect, "min_effect": min_effect, "tolerance": tol}])
    t = F.parse_fit_spec(doc, two_models).targets[0]
    assert (t.expect, t.min_effect, t.tolerance, t.paper) == (expect, min_effect, tol, None)
    report_agrees = {"increase": lambda x: x >= min_effect, "decrease": lambda x: x <= -min_effect,
                     "close": lambda x: abs(x) <= tol}[expect]
    xs = np.linspace(-40.0, 40.0, 8001)
    for x in xs:
        assert (abs(t.residual(x)) <= 1.0 + 1e-12) == report_agrees(x) or abs(abs(t.residual(x)) - 1) < 1e-9, x
    r = np.array([t.residual(x) for x in xs])
    assert np.max(np.abs(np.diff(r))) <= (xs[1] - xs[0]) / tol * (1 + 1e-9)
    if expect == "increase":
        assert t.residual(min_effect) == pytest.approx(-1.0) and t.residual(min_effect + tol) == 0.0
        assert t.residual(min_effect - 2 * tol) == pytest.approx(-3.0)
        assert t.reachable([0.0, min_effect + 0.5]) and not t.reachable([-5.0, min_effect - 0.1])
    elif expect == "decrease":
        assert t.residual(-min_effect) == pytest.approx(1.0) and t.residual(-min_effect - tol) == 0.0
    else:
        assert t.residual(tol) == pytest.approx(1.0) and t.residual(-2 * tol) == pytest.approx(-2.0)
        assert t.reachable([12.0, 4.0]) and not t.reachable([12.0, -6.0])
    assert t.goal_text.endswith(f"({expect})")


def test_the_random_study_fits_its_three_claims_as_inequalities():
    """Oracle: studies/paper-random.toml's [[paper.claims]] (no numbers): 0-200 Hz "close" within
    5 %, 200-1000 Hz "increase" by at least 1 % (the report's default), pinned-pinned "increase"
    by at least 10 %; on seed 1 of the irregularity at both sizes."""
    from workbench.studies.study import load_study
    for size in ("quick", "full"):
        spec = load_study("paper-random", size=size).fit
        got = [(t.metric, t.expect, t.min_effect, t.tolerance, t.model, t.baseline) for t in spec.targets]
        assert got == [("rms 0-200 Hz", "close", 1.0, 5.0, "double[seed=1]", "single[seed=1]"),
                       ("rms 200-1000 Hz", "increase", 1.0, 3.0, "double[seed=1]", "single[seed=1]"),
                       ("rms pinned-pinned", "increase", 10.0, 3.0, "double[seed=1]", "single[seed=1]")]


def test_a_change_target_is_the_percent_change_against_its_baseline(taichi_cpu):
    """Oracle: the report's definition, 100 (m / b - 1), from the two models' values evaluated as
    separate value targets; both models run in the same launch (same rail model)."""
    base = _tiny()
    models = {"base": base, "heavy": F.apply_value(base, "track.sleeper_mass_kg", 200.0)}
    metric = "peak_wheel_rail_force_N"
    doc = {"compare": {"window": "boxcar"},
           "fit": {"parameters": [{"path": PAD, "lower": 3e7, "upper": 3e8}],
                   "targets": [{"metric": metric, "model": "heavy", "baseline": "base", "kind": "change", "paper": 5.0},
                               {"metric": metric, "model": "heavy", "kind": "value", "paper": 1e5},
                               {"metric": metric, "model": "base", "kind": "value", "paper": 1e5}]}}
    spec = F.parse_fit_spec(doc, models)
    models = F.fix_time_steps(spec, models)
    ev = F.evaluate(spec, models, np.array([[1e8]]))
    change, heavy, light = ev.ours[0]
    assert heavy != light
    assert change == pytest.approx(100.0 * (heavy / light - 1.0), rel=1e-12)
    assert ev.residuals[0, 0] == pytest.approx((change - 5.0) / 3.0)
    assert ev.residuals[0, 1] == pytest.approx((heavy / 1e5 - 1.0) / 0.25)
    assert ev.n_batches == 1 and ev.n_variants == 2
    assert ev.misfit[0] == pytest.approx(float(np.sum(ev.residuals[0] ** 2)))


def test_targets_resolve_the_cases_of_a_real_study():
    """Oracle: studies/paper-polygon.toml, whose claims name an order (case); a target naming
    such a claim by its text must run on that order's variant of the claim's model."""
    import tomllib

    from workbench.studies.study import STUDY_DIR, load_study
    path = STUDY_DIR / "paper-polygon.toml"
    doc = tomllib.loads(path.read_text())
    claim = next(c for c in doc["paper"]["claims"] if c.get("case") and "paper" in c)
    models = F.study_models(load_study("paper-polygon", size="quick"))
    doc["fit"] = {"parameters": [{"path": PAD, "lower": 3e7, "upper": 3e8}], "targets": [{"claim": claim["claim"]}]}
    spec = F.parse_fit_spec(doc, models)
    case = {k: str(v) for k, v in claim["case"].items()}
    assert spec.targets[0].model == F.model_key(claim["model"], case)
    assert spec.targets[0].model in models and "[" in spec.targets[0].model


TINY_STUDY = tiny_study_head("tiny-fit") + '''[compare]
baseline = "single"
window = "boxcar"
''' + PEAK_FORCE_CLAIM + '''[[paper.claims]]
claim = "Peak force, no number"
metric = "peak_wheel_rail_force_N"
kind = "change"
model = "double"
baseline = "single"
expect = "close"
tolerance = 50.0
[fit]
sensitivity_points = 2
[[fit.parameters]]
path = "rail.web.stiffness_N_per_m2"
lower = 1.714e8
upper = 1.714e10
[[fit.targets]]
claim = "Peak force"
[[fit.targets]]
claim = "Peak force, no number"
'''


def test_railbench_fit_writes_the_sensitivity_and_both_web_scans_and_the_report_shows_them(taichi_cpu, tmp_path,
                                                                                           monkeypatch):
    """Oracles: (1) the engine itself: the web scan's value at the continuous web's upper bound is
    the sensitivity table's value at that bound (same member, same batch rules: equal to 1e-9);
    (2) the web cut-on of each scan point is the closed form sqrt(k (1/m_h + 1/m_f)) / 2 pi of
    the Table 2 head and foot (1 kHz at the lower bound, 10 kHz at the upper); (3) a rerun with
    the same settings reuses the document (runs nothing); (4) with --plausible the scans span the
    cross-section's cut-on range (data/fit/plausible_ranges.toml) in their own document, the plain
    one untouched; (5) the study's report carries the section "What the paper's numbers imply"
    with the scan figure, and a part for the --plausible document with its bounds."""
    import json

    from typer.testing import CliRunner

    import workbench.engine.runner as runner_mod
    from workbench.cli import app
    study = tmp_path / "tiny-fit.toml"
    study.write_text(TINY_STUDY)
    cli = CliRunner()
    r = cli.invoke(app, ["fit", str(study), "--sensitivity-only", "--out", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "out" / "tiny-fit.fit.json").read_text())
    assert [s["web_kind"] for s in doc["scans"]] == ["continuous", "discrete"]
    from workbench.studies.study import load_study
    fs = load_study(study).fit                   # the optimiser's settings, seed included, are stored
    assert (doc["optimiser"]["seed"], doc["optimiser"]["popsize"], doc["optimiser"]["maxiter"]) == \
        (fs.seed, fs.popsize, fs.maxiter)
    cont = doc["scans"][0]
    np.testing.assert_allclose(cont["web_cut_on_Hz"][0], 1000.0, rtol=2e-3)
    np.testing.assert_allclose(cont["web_cut_on_Hz"][-1], 10000.0, rtol=2e-3)
    row = doc["sensitivity"][0]
    np.testing.assert_allclose(cont["ours"][-1][0], row["ours"][-1], rtol=1e-9, atol=1e-9)
    assert doc["scans"][1]["ours"] != cont["ours"]          # the discrete web answers differently
    # the inequality target ("close" within 50 %): residual ours / 50, the same change as the number's
    for ours, res in zip(cont["ours"], cont["residuals"]):
        assert res == pytest.approx([(ours[0] - 9.0) / 3.0, ours[1] / 50.0], rel=1e-12)
        assert ours[1] == pytest.approx(ours[0], rel=1e-12)
    assert [t["goal_text"] for t in doc["targets"]] == ["+9 %", "within ±50 % (close)"]
    from workbench.studies.fit_run import summary_sentences
    met = [all(abs(x) <= 1 for x in r) for r in cont["residuals"]]
    assert ("every claim agrees at cut-on" in summary_sentences(doc)[0]) == any(met)
    assert "Web scan, continuous web" in r.output and "Web scan, discrete web" in r.output
    with monkeypatch.context() as mp:
        mp.setattr(runner_mod, "prepare", lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran again")))
        r2 = cli.invoke(app, ["fit", str(study), "--sensitivity-only", "--out", str(tmp_path / "out")])
        assert r2.exit_code == 0 and "up to date" in r2.output, r2.output
        # the cited ranges change: the document is not rerun, its verdicts and conflicts are re-derived
        real = F.load_ranges()
        moved = {**real, "web_cut_on": {**real["web_cut_on"], "lower": 1000.0, "upper": 1500.0}}
        mp.setattr(F, "load_ranges", lambda path=None: moved)
        r2b = cli.invoke(app, ["fit", str(study), "--sensitivity-only", "--out", str(tmp_path / "out")])
        assert r2b.exit_code == 0 and "re-derived" in r2b.output, r2b.output
        again = json.loads((tmp_path / "out" / "tiny-fit.fit.json").read_text())
        assert again["ranges_hash"] == F.ranges_hash(moved) != doc["ranges_hash"]
        assert (again["hash"], again["scans"], again["sensitivity"]) == (doc["hash"], doc["scans"], doc["sensitivity"])
    # back to the shipped ranges: re-derived once more, to the first document's conflicts
    r2c = cli.invoke(app, ["fit", str(study), "--sensitivity-only", "--out", str(tmp_path / "out")])
    assert "re-derived" in r2c.output
    assert json.loads((tmp_path / "out" / "tiny-fit.fit.json").read_text())["conflicts"] == doc["conflicts"]
    # --plausible: the web scans span the cross-section's cut-on range, in their own document
    r3 = cli.invoke(app, ["fit", str(study), "--sensitivity-only", "--plausible", "--out", str(tmp_path / "out")])
    assert r3.exit_code == 0, r3.output
    pdoc = json.loads((tmp_path / "out" / "tiny-fit.plausible.fit.json").read_text())
    from workbench.studies.fit import load_ranges
    web = load_ranges()["web_cut_on"]
    np.testing.assert_allclose([pdoc["scans"][0]["web_cut_on_Hz"][i] for i in (0, -1)], [web["lower"], web["upper"]],
                               rtol=2e-3)
    assert json.loads((tmp_path / "out" / "tiny-fit.fit.json").read_text())["hash"] == doc["hash"]
    r = cli.invoke(app, ["study", "run", str(study), "--out", str(tmp_path / "out"), "--quiet", "--workers", "1"])
    assert r.exit_code == 0, r.output
    r = cli.invoke(app, ["report", str(tmp_path / "out" / "tiny-fit.h5"), "--out", str(tmp_path / "rep")])
    assert r.exit_code == 0, r.output
    html = (tmp_path / "rep" / "tiny-fit.html").read_text()
    assert '<section id="implications">' in html and "What the paper&#39;s numbers imply" in html
    assert "of 2 checkable statement(s) agree with ours" in html       # both claims can agree or not
    assert "within ±50 % (close)" in html
    for fig in ("implications-web-scan", "implications-sensitivity"):
        assert (tmp_path / "rep" / "tiny-fit_figures" / f"{fig}.png").is_file(), fig
    # the --plausible document beside it gets its own part, with the cut bounds
    assert "Inside the cited plausible ranges (tiny-fit, railbench fit --plausible)" in html
    assert f"rail.web.stiffness_N_per_m2 {load_ranges()['web_stiffness']['lower']:.3g} .. " in html


def test_a_bad_fit_section_stops_the_study_before_anything_runs(tmp_path):
    """Oracle: the study-file convention: `railbench study show` and `study run` refuse a study
    whose [fit] names a parameter path that does not exist, with exit 2 naming the field, and no
    result file is written."""
    from typer.testing import CliRunner

    from workbench.cli import app
    study = tmp_path / "tiny-fit.toml"
    study.write_text(TINY_STUDY.replace('path = "rail.web.stiffness_N_per_m2"', 'path = "rail.web.stifness_N_per_m2"'))
    for args in (["study", "show", str(study)], ["study", "run", str(study), "--out", str(tmp_path / "o")],
                 ["fit", str(study), "--out", str(tmp_path / "o")]):
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 2 and "fit.parameters[0].path" in r.output, (args, r.output)
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_fit_refuses_an_out_that_is_a_file_before_any_work(tmp_path, monkeypatch):
    """Oracle: the output convention (--out is a folder; a bad one is refused before any work,
    exit 2 naming --out): `railbench fit STUDY --out FILE` used to run the whole sensitivity
    table and then fail writing its document with a traceback."""
    from typer.testing import CliRunner

    import workbench.engine.runner as runner_mod
    from workbench.cli import app
    study = tmp_path / "tiny-fit.toml"
    study.write_text(TINY_STUDY)
    afile = tmp_path / "base.h5"
    afile.write_bytes(b"not a folder")
    monkeypatch.setattr(runner_mod, "prepare", lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran")))
    r = CliRunner().invoke(app, ["fit", str(study), "--sensitivity-only", "--out", str(afile)])
    assert r.exit_code == 2 and "--out" in r.output and "is a file" in r.output, r.output
    assert afile.read_bytes() == b"not a folder"


def test_a_fit_document_written_before_inequality_targets_still_renders():
    """Oracle: the document format of the previous version (targets and sensitivity rows with
    ``paper`` only, scans without ``residuals``): the report's section, the CLI tables and the
    index sentences show the paper's number as before instead of failing."""
    from workbench.cli import _fit_tables
    from workbench.report.content import _implications
    from workbench.studies.fit_run import goal_of, summary_sentences
    par = {"path": PAD, "lower": 3e7, "upper": 3e8, "scale": "log", "unit": "N/m"}
    tgt = {"name": "Peak force (double vs single)", "unit": "%", "kind": "change", "metric": "peak_wheel_rail_force_N",
           "paper": 9.0}
    row = {"parameter": PAD, "unit": "N/m", "target": tgt["name"], "target_unit": "%", "values": [3e7, 3e8],
           "ours": [1.0, 4.0], "paper": 9.0, "per_decade": 3.0, "slope_unit": "% per decade", "span": 3.0,
           "misfit": [7.1, 2.8]}
    scan = {"web_kind": "continuous", "stiffness_N_per_m2": [1e9, 2e9], "web_cut_on_Hz": [2400.0, 3400.0],
            "ours": [[8.0], [5.0]], "misfit": [0.11, 1.78], "failed": [False, False]}
    doc = {"targets": [tgt], "parameters": [par], "sensitivity": [row], "scans": [scan], "fit": None,
           "reference": {PAD: 9.5e7}, "conflicts": []}
    assert goal_of(tgt) == (9.0, "+9 %") and goal_of(row) == (9.0, "+9 %")
    assert _implications(doc) is not None
    assert len(_fit_tables(doc)) == 2
    assert "(paper +9 %)" in summary_sentences(doc)[0]


def test_a_joint_fit_is_each_studys_own_evaluation_with_one_track(taichi_cpu, two_models):
    """Oracle: each study's own evaluation. Two "studies" on the same tiny rails but different
    [compare] windows (boxcar, hann) and claims; the joint evaluation of one parameter vector
    must give each claim exactly the value its own study gives (each model's metrics with its
    study's window), the parameter must act on every model of both studies, and bounds that
    differ between the studies are refused naming the path."""
    def part(window, paper, web):
        doc = {"compare": {"window": window},
               "fit": {"parameters": [{"path": PAD, "lower": 3e7, "upper": 3e8}]
                       + ([{"path": "rail.web.stiffness_N_per_m2", "lower": 1e9, "upper": 2e10}] if web else []),
                       "targets": [{"metric": "rms 0-200 Hz", "model": "double", "baseline": "single", "kind": "change",
                                    "paper": paper}]}}
        return F.parse_fit_spec(doc, two_models)
    a, b = part("boxcar", 5.0, True), part("hann", 1.0, False)
    spec, models = F.joint_spec([("A", a, two_models), ("B", b, two_models)])
    assert [p.path for p in spec.parameters] == [PAD, "rail.web.stiffness_N_per_m2"]
    assert set(spec.parameters[0].models) == {"A:single", "A:double", "B:single", "B:double"}
    assert set(spec.parameters[1].models) == {"A:double", "B:double"}     # the web of B's double as well
    assert spec.compare_of("B:double")["window"] == "hann" and spec.compare_of("A:single")["window"] == "boxcar"
    assert [t.claim for t in spec.targets] == ["A: rms 0-200 Hz", "B: rms 0-200 Hz"]
    x = np.array([[1.2e8, 4e9]])
    models = F.fix_time_steps(spec, models)
    joint = F.evaluate(spec, models, x)
    own_a = F.evaluate(a, {"single": models["A:single"], "double": models["A:double"]}, x)
    own_b = F.evaluate(dataclasses.replace(b, parameters=a.parameters),
                       {"single": models["B:single"], "double": models["B:double"]}, x)
    assert joint.ours[0, 0] == own_a.ours[0, 0] and joint.ours[0, 1] == own_b.ours[0, 0]
    assert joint.ours[0, 0] != joint.ours[0, 1]                           # the windows differ
    bad = part("hann", 1.0, False)
    bad = dataclasses.replace(bad, parameters=(dataclasses.replace(bad.parameters[0], upper=1e9),))
    with pytest.raises(RailbenchInputError) as exc:
        F.joint_spec([("A", a, two_models), ("B", bad, two_models)])
    assert PAD in exc.value.field


def test_railbench_fit_of_two_studies_writes_one_joint_document(taichi_cpu, tmp_path):
    """Oracle: the single-study document of each part. ``railbench fit A B --sensitivity-only``
    writes joint-A+B.fit.json whose targets are both studies' claims (named with the study) and
    whose sensitivity value of each claim at the web's upper bound equals that study's own
    document's (same member, same step rules; 1e-9); a study without [fit] is refused by name."""
    import json

    from typer.testing import CliRunner

    from workbench.cli import app
    a = tmp_path / "tiny-a.toml"
    a.write_text(TINY_STUDY.replace('name = "tiny-fit"', 'name = "tiny-a"'))
    b = tmp_path / "tiny-b.toml"
    b.write_text(TINY_STUDY.replace('name = "tiny-fit"', 'name = "tiny-b"').replace('window = "boxcar"',
                                                                                 'window = "hann"'))
    cli = CliRunner()
    out = tmp_path / "out"
    r = cli.invoke(app, ["fit", str(a), str(b), "--sensitivity-only", "--out", str(out)])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "joint-tiny-a+tiny-b.fit.json").read_text())
    assert [t["name"].split(":")[0] for t in doc["targets"]] == ["tiny-a", "tiny-a", "tiny-b", "tiny-b"]
    for part in (a, b):
        r = cli.invoke(app, ["fit", str(part), "--sensitivity-only", "--out", str(out)])
        assert r.exit_code == 0, r.output
        own = json.loads((out / f"{part.stem}.fit.json").read_text())
        for row in own["sensitivity"]:
            joint = next(x for x in doc["sensitivity"] if x["target"].startswith(f"{part.stem}: ")
                         and x["target"].split(" (")[0].endswith(row["target"].split(" (")[0]))
            np.testing.assert_allclose(joint["ours"], row["ours"], rtol=1e-9, atol=1e-9)
    c = tmp_path / "no-fit.toml"
    c.write_text(TINY_STUDY.replace('name = "tiny-fit"', 'name = "no-fit"').split("[fit]")[0])
    r = cli.invoke(app, ["fit", str(a), str(c), "--out", str(out)])
    assert r.exit_code == 2 and "no [fit] table" in r.output, r.output


def test_the_index_page_shows_a_current_joint_fit_and_ignores_a_stale_one(tmp_path):
    """Oracle: the joint specification's own hash (workbench.studies.fit.spec_hash of joint_spec
    of the quick harmonic and random studies). A joint fit document in the output folder is
    shown on the index page of ``railbench paper`` only when it holds a fit made with today's
    specification; a missing or stale one (other hash) is not; nothing is run."""
    import json

    from workbench.report.reportindex import write_index
    from workbench.studies.fit_run import FORMAT, JOINT_PAPER_STUDIES, current_joint_doc, joint_fit_path
    from workbench.studies.study import load_study
    studies = [load_study(n, "quick") for n in JOINT_PAPER_STUDIES]
    assert current_joint_doc(studies, tmp_path) is None
    spec, models = F.joint_spec([(st.name, st.fit, F.study_models(st)) for st in studies])
    fit = {"targets": [{"claim": t.name, "unit": t.unit, "goal": t.goal, "goal_text": t.goal_text, "ours": t.goal,
                        "residual": 0.0} for t in spec.targets],
           "plausibility": [{"quantity": PAD, "value": 1.3e8, "unit": "N/m", "verdict": "inside"}]}
    doc = {"format": FORMAT, "study": "joint-paper-harmonic+paper-random", "size": "quick",
           "hash": F.spec_hash(spec, models), "targets": [t.summary() for t in spec.targets], "scans": [],
           "sensitivity": [], "fit": fit, "conflicts": []}
    path = joint_fit_path(studies, tmp_path)
    assert path.name == "joint-paper-harmonic+paper-random.quick.fit.json"
    path.write_text(json.dumps(doc))
    assert current_joint_doc(studies, tmp_path) == path
    page = write_index(tmp_path / "report" / "index.html", [], [path]).read_text()
    assert "joint fit: paper-harmonic + paper-random" in page and "railbench fit paper-harmonic paper-random --quick" in page
    assert "The fit reproduces every targeted claim" in page
    path.write_text(json.dumps({**doc, "hash": "0" * 64}))
    assert current_joint_doc(studies, tmp_path) is None


PP_STUDY = tiny_study_head("tiny-pp", duration_s=0.03, rate_Hz=10000.0, cutoff_Hz=2000.0,
                           extra_set='"run.time_step_s" = 5e-6\n',
                           double_extra=', "rail.web.stiffness_N_per_m2" = 5.4e8') + '''[compare]
baseline = "single"
window = "boxcar"
[receptance]
fmin_Hz = 100.0
fmax_Hz = 2000.0
points_per_decade = 120
bays = 30
[[paper.claims]]
claim = "Force around pinned-pinned"
metric = "rms pinned-pinned"
kind = "change"
model = "double"
baseline = "single"
expect = "increase"
[fit]
sensitivity_points = 2
[[fit.parameters]]
path = "track.pad_stiffness_N_per_m"
lower = 3.0e7
upper = 1.5e9
scale = "log"
unit = "N/m"
[[fit.targets]]
claim = "Force around pinned-pinned"
'''


def test_a_pinned_pinned_claim_is_the_reports_value_at_the_studys_own_parameters(taichi_cpu, tmp_path):
    """Oracle: the study's own report (workbench.studies.paper.evaluate_claims on the study file),
    which places each rail's pinned-pinned band (+-10 %) at the peak of that rail's receptance on
    the study's grid. A fit member with the study's own pad stiffness (same configuration, same
    fixed time step) must give the same claim value to 1e-9: each member's band comes from its
    own receptance peak (fit.pinned_pinned_of, solved only inside the +-25 % window the peak
    search reads), equal to the detection on the whole grid. The double rail's peak (web cut-on
    1.8 kHz) lies ~5 % below the closed-form estimate of its head, so the estimate's band would
    give another value: checked, so the test fails if the receptance is bypassed."""
    from typer.testing import CliRunner

    from workbench.cli import app
    from workbench.schema.results import load
    from workbench.studies.paper import evaluate_claims
    from workbench.studies.study import load_study, receptance_frequencies
    from workbench.studies.fit_run import _implied
    from workbench.studies.study_run import execute_receptance
    study = tmp_path / "tiny-pp.toml"
    study.write_text(PP_STUDY)
    r = CliRunner().invoke(app, ["study", "run", str(study), "--out", str(tmp_path), "--quiet", "--workers", "1"])
    assert r.exit_code == 0, r.output
    report = next(c for c in evaluate_claims(load(tmp_path / "tiny-pp.h5")) if c["metric"] == "rms pinned-pinned")
    st = load_study(study)
    spec, models = st.fit, F.study_models(st)
    for k in ("single", "double"):
        cfg = models[k]
        whole = execute_receptance(cfg, cfg.rail.model, receptance_frequencies(st), 30)[1]["pinned_pinned_peak_Hz"]
        assert F.pinned_pinned_of(cfg, spec.receptance) == whole
        assert _implied(spec, k, cfg)["pinned_pinned_peak_Hz"] == whole     # the fit document's implied table
    x = np.array([[models["single"].track.pad_stiffness_N_per_m]])
    ev = F.evaluate(spec, models, x)
    assert ev.ours[0, 0] == pytest.approx(report["value"], rel=1e-9, abs=1e-9)
    est = F.evaluate(dataclasses.replace(spec, receptance={}), models, x)
    assert abs(est.ours[0, 0] - report["value"]) > 1e-3


def test_a_claim_met_only_by_an_implausible_web_is_named():
    """Oracle: linear interpolation in log cut-on. Scans whose claim rises from +12 % at a 1 kHz
    cut-on to -2 % at 10 kHz reach the paper's +9 % only between 1 and 2.2 kHz; inside the cross-section's
    range (its ends interpolated) they give about 0 %, so the conflict is named with the range
    and where the scans do reach it; a claim the scans meet inside the range is not named."""
    from workbench.studies.fit_run import web_range_conflicts
    spec = F.parse_fit_spec(_doc(), {"single": _tiny("single"), "double": _tiny("double")})
    f = [1000.0, 2154.0, 4642.0, 10000.0]
    ranges = {"web_cut_on": {"status": "derived", "lower": 4320.0, "upper": 5200.0}}
    far = [{"web_kind": "continuous", "web_cut_on_Hz": f, "ours": [[12.0], [4.0], [0.5], [-2.0]]}]
    text = web_range_conflicts(spec, far, ranges)
    assert len(text) == 1 and "4.32–5.2 kHz" in text[0] and "continuous-web scan between 1 and 2.2 kHz" in text[0]
    lo = np.interp(np.log(4320.0), np.log(f), [12.0, 4.0, 0.5, -2.0])
    hi = np.interp(np.log(5200.0), np.log(f), [12.0, 4.0, 0.5, -2.0])
    assert f"{min(lo, hi):+.3g} .. {max(lo, hi):+.3g}" in text[0]
    near = [{"web_kind": "continuous", "web_cut_on_Hz": f, "ours": [[12.0], [10.0], [9.0], [-2.0]]}]
    assert web_range_conflicts(spec, near, ranges) == []
    close = [{"web_kind": "continuous", "web_cut_on_Hz": f, "ours": [[12.0], [10.0], [7.0], [-2.0]]}]
    assert web_range_conflicts(spec, close, ranges) == []
    assert web_range_conflicts(spec, far, {"web_cut_on": {**ranges["web_cut_on"], "status": "blocked"}}) == []


def test_plausible_fit_cuts_every_bound_to_its_cited_range():
    """Oracle: the ranges file. --plausible keeps the intersection of each parameter's bounds with
    its cited range (the pad's 3e7..3e8 inside 3e7..1.5e9 unchanged; the web's 1e9..2e10 cut to
    the cross-section's stiffness range), leaves parameters without a range or with a blocked
    one alone, refuses bounds that miss the range (naming the parameter and both intervals), and
    writes beside the plain document as <name>.plausible.fit.json."""
    from pathlib import Path

    from workbench.studies.fit_run import plausible_path
    spec = F.parse_fit_spec(_doc(), {"single": _tiny("single"), "double": _tiny("double")})
    ranges = F.load_ranges()
    cut = F.within_plausible(spec)
    pad, web = cut.parameters
    assert (pad.lower, pad.upper) == (3e7, 3e8)
    assert (web.lower, web.upper) == (ranges["web_stiffness"]["lower"], ranges["web_stiffness"]["upper"])
    assert cut.targets == spec.targets and cut.popsize == spec.popsize
    blocked = {k: {**r, "status": "blocked"} if k == "web_stiffness" else r for k, r in ranges.items()}
    assert F.within_plausible(spec, blocked).parameters[1] == spec.parameters[1]
    far = F.parse_fit_spec(_doc(parameters=[{"path": PAD, "lower": 2e9, "upper": 5e9}]),
                           {"single": _tiny("single"), "double": _tiny("double")})
    with pytest.raises(RailbenchInputError, match="track.pad_stiffness_N_per_m.*overlap the cited range"):
        F.within_plausible(far)
    assert plausible_path(Path("r/paper-harmonic.quick.fit.json")) == Path("r/paper-harmonic.quick.plausible.fit.json")


def test_every_plausible_range_names_a_real_quantity():
    """Oracle: the run-configuration schema (workbench.inputs.params) and implied_quantities. Each
    range's quantity is a field of the seed single or double rail's configuration (list elements
    without index) or an implied quantity; its bounds are ordered and hold the shipped default
    where the default has the field (the seed tracks' values are among the anchors)."""
    (single,), _ = load_config_text(config_text())
    (double,), _ = load_config_text(config_text(rail="double"))
    implied = set(F.implied_quantities(double))
    for name, r in F.load_ranges().items():
        assert r["lower"] < r["upper"], name
        q = r["quantity"]
        if q in implied:
            continue
        values = []
        for cfg in (single, double):
            try:
                values.append(F.current_value(cfg, q if "." in q else q))
            except (AttributeError, TypeError):
                try:
                    values.append(F.current_value(cfg, q + "[0]"))
                except (AttributeError, TypeError, IndexError):
                    pass
        assert values, f"{name}: {q} is no configuration field"
        if q.startswith(("track.", "rail.")) and "web" not in q:
            assert all(r["lower"] <= float(v) <= r["upper"] for v in values), (name, values)


def test_conflict_sentences_lead_with_the_fit_where_there_is_one():
    """Oracle: the fit document. Without a fit, a claim outside the one-at-a-time envelope
    (+1 .. +5 % against the paper's +9 %) is named as outside everything found; with a fit that
    misses it (+5.1 %, -1.3 tolerances) the sentence leads with the best fit's value and residual;
    a claim the fit meets (|residual| <= 1) is not named although the envelope misses it."""
    from workbench.studies.fit_run import conflicts
    spec = F.parse_fit_spec(_doc(parameters=[{"path": PAD, "lower": 3e7, "upper": 3e8, "scale": "log", "unit": "N/m"}]),
                            {"single": _tiny("single"), "double": _tiny("double")})
    name = spec.targets[0].name
    sens = [{"target": name, "parameter": PAD, "values": [3e7, 9.5e7, 3e8], "ours": [1.0, 3.0, 5.0], "span": 4.0,
             "per_decade": 4.0, "goal": 9.0, "slope_unit": "% per decade"}]
    ref = {PAD: 9.5e7}
    none = conflicts(spec, sens, [], None, ref)
    assert len(none) == 1 and none[0].startswith(f"{name}: the paper's +9 % lies outside everything found")
    missed = {"targets": [{"claim": name, "ours": 5.1, "residual": -1.3}]}
    text = conflicts(spec, sens, [], missed, ref)
    assert len(text) == 1 and text[0].startswith(f"{name}: not met at the best fit (+5.1 %, -1.30 tolerances")
    assert "not reaching the paper's value either" in text[0]
    met = {"targets": [{"claim": name, "ours": 8.0, "residual": -0.33}]}
    assert conflicts(spec, sens, [], met, ref) == []


def test_a_reused_fit_document_has_its_verdicts_and_conflicts_rederived_when_the_ranges_change(monkeypatch):
    """Oracle: the ranges file decides the verdicts and the web-range conflicts, nothing else.
    A document reused by its spec hash (which does not hold the ranges) keeps every evaluated
    number, but its best fit's verdicts and its conflict sentences are made again from today's
    ranges: a 5 kHz web is 'inside' a 4.32-5.2 kHz cut-on range and 'above' a 1-2 kHz one, and
    scans that reach the paper's +9 % only below 2.2 kHz are named as a conflict against the
    first range and not against the second (web_range_conflicts). The document records the
    ranges' hash it was derived with."""
    from workbench.studies.fit_run import rederive_with_ranges
    models = {"single": _tiny("single"), "double": _tiny("double")}
    spec = F.parse_fit_spec(_doc(), models)
    mh, mf = (x.mass_per_length_kg_per_m for x in models["double"].rail.layers)
    k5 = (2 * math.pi * 5000.0) ** 2 * mh * mf / (mh + mf)
    name = spec.targets[0].name
    f = [1000.0, 2154.0, 4642.0, 10000.0]
    doc = {"sensitivity": [], "reference": {PAD: 9.5e7, "rail.web.stiffness_N_per_m2": k5},
           "scans": [{"web_kind": "continuous", "web_cut_on_Hz": f, "ours": [[12.0], [4.0], [0.5], [-2.0]]}],
           "fit": {"best": {PAD: 9.5e7, "rail.web.stiffness_N_per_m2": k5},
                   "targets": [{"claim": name, "ours": 0.5, "residual": -2.8}], "plausibility": "stale"},
           "conflicts": ["stale"], "ranges_hash": "stale", "wall_s": 12.5}
    real = F.load_ranges()
    for (lo, hi), verdict, named in (((4320.0, 5200.0), "inside", True), ((1000.0, 2000.0), "above", False)):
        ranges = {**real, "web_cut_on": {**real["web_cut_on"], "lower": lo, "upper": hi}}
        monkeypatch.setattr(F, "load_ranges", lambda path=None, r=ranges: r)
        new = rederive_with_ranges(spec, models, doc)
        web = next(v for v in new["fit"]["plausibility"] if v["quantity"] == "web_cut_on_Hz")
        assert web["verdict"] == verdict and web["value"] == pytest.approx(5000.0, rel=1e-3)
        assert any(f"({lo / 1e3:.3g}–{hi / 1e3:.3g} kHz" in c for c in new["conflicts"]) == named
        assert new["ranges_hash"] == F.ranges_hash(ranges)
        assert (new["scans"], new["wall_s"], new["fit"]["targets"]) == (doc["scans"], 12.5, doc["fit"]["targets"])
    assert doc["conflicts"] == ["stale"]                      # the input document is not changed in place


def test_the_polygon_level_and_amplitude_ranges_are_one_bracket():
    """Oracle: the roughness level's definition, L = 10 log10(r_rms^2 / r0^2) with r0 = 1 um and
    r_rms = A / sqrt(2) for a sinusoid of amplitude A (ISO 3095 / EN 15610 use the rms level;
    workbench.inputs.irregularity.level_dB_to_amplitude_m). The amplitude range of the ranges file
    is its level range converted by that definition (3 significant digits, rounded inwards), so a
    polygon's verdict does not depend on whether it is given as levels_dB or amplitudes_m; the
    1 um x 10^(L/20) reading (3 dB off) would give 0.316 .. 100 um and fails."""
    from workbench.inputs.irregularity import level_dB_to_amplitude_m
    r = F.load_ranges()
    lv, am = r["polygon_level"], r["polygon_amplitude"]
    lo, hi = level_dB_to_amplitude_m(np.array([lv["lower"], lv["upper"]]))
    assert lo <= am["lower"] <= lo * 1.005 and hi / 1.005 <= am["upper"] <= hi
    assert am["lower"] == pytest.approx(math.sqrt(2) * 10 ** (-0.5) * 1e-6, rel=5e-3)


def test_rail_on_pad_frequency_against_the_assembled_track():
    """Oracle: the eigenvalues of the engine's assembled track (seed single rail on its pads,
    sleepers held: track.support_layers = 1, 60 m, 200 modes with static-correction shapes). Its
    lowest modes (the rail bouncing on the pads, wavelength of the whole track) lie at the
    quasi-static value for discrete pads, f = sqrt(s_eff / (l_s m)) / 2 pi with
    1/s_eff = 1/k_p + c_loc, c_loc = (2/l_s) sum_n [1/(EI k_n^4) + 1/(kappa G A k_n^2)],
    k_n = 2 pi n / l_s: the rail's own compliance between periodic point supports (Fourier series
    of the periodic point loads; within 0.05 %, measured 0.006 %). implied_quantities' smeared
    rail_on_pad_Hz (Thompson, Railway Noise and Vibration, eq. 3.5) leaves c_loc out and is
    0.65 % high here: within 1 %, and above the assembled value."""
    import scipy.linalg as sla

    from workbench.inputs.params import with_override
    from workbench.model.rail_modal import geometry
    from workbench.model.system import assemble_linear, build_variant_model
    c = with_override(configs(rail="single")[0], "track.support_layers", 1)
    L, ls = 60.0, c.track.sleeper_spacing_m
    m = build_variant_model(c, geometry(L, ls, 200), np.full(4, L / 2))
    M, K, _ = assemble_linear(m)
    free = m.free_mask()
    free[:10] = False                                       # the track alone
    s = 1.0 / np.sqrt(M[free])
    lam = sla.eigh(K[np.ix_(free, free)] * np.outer(s, s), eigvals_only=True, subset_by_index=[0, 0])
    f_track = math.sqrt(lam[0]) / (2 * math.pi)
    sec = c.rail.layers[0]
    kn = 2 * math.pi * np.arange(1, 200001) / ls
    c_loc = 2.0 / ls * np.sum(1.0 / (sec.bending_stiffness_N_m2 * kn ** 4) + 1.0 / (sec.shear_stiffness_N * kn ** 2))
    s_eff = 1.0 / (1.0 / c.track.pad_stiffness_N_per_m + c_loc)
    f_discrete = math.sqrt(s_eff / (ls * sec.mass_per_length_kg_per_m)) / (2 * math.pi)
    assert f_track == pytest.approx(f_discrete, rel=5e-4)
    smeared = F.implied_quantities(c)["rail_on_pad_Hz"]
    assert f_track < smeared < 1.01 * f_track


def test_plausibility_reads_only_the_models_the_targets_use():
    """Oracle: the fit's members run only the models its targets read (FitSpec.model_keys). A
    study case no target uses (here 'other', listed first) has the fitted fields too, so the
    parameters apply to it; the verdicts must come from the targets' models, not fail on the
    case the fit never ran (a KeyError after the whole optimisation, before this was mended)."""
    tiny = {"other": _tiny("double"), "single": _tiny("single"), "double": _tiny("double")}
    spec = F.parse_fit_spec(_doc(), tiny)
    assert spec.parameters[0].models[0] == "other" and "other" not in spec.model_keys()
    best = {k: tiny[k] for k in spec.model_keys()}
    verdicts = F.plausibility(best, spec)
    assert {v["model"] for v in verdicts} <= set(spec.model_keys())
    assert {v["quantity"] for v in verdicts} >= {PAD, "web_cut_on_Hz"}


def test_a_change_of_the_metrics_definitions_changes_the_fit_hash(monkeypatch):
    """Oracle: the reuse rule (a fit document is reused only when it was made from the same
    specification, input and metric definitions): raising compare.METRICS_VERSION changes
    spec_hash, so documents computed with an older definition are not reused silently."""
    import workbench.analysis.compare as C
    models = {"single": _tiny("single"), "double": _tiny("double")}
    spec = F.parse_fit_spec(_doc(), models)
    before = F.spec_hash(spec, models)
    monkeypatch.setattr(C, "METRICS_VERSION", C.METRICS_VERSION + 1)
    assert F.spec_hash(spec, models) != before


def test_conflict_sentences_say_only_what_the_evaluations_show():
    """Oracle: the report's "agrees" (|residual| <= 1 tolerance) and the evaluations at hand.
    (1) A metric that could not be computed (NaN) fails an inequality target instead of meeting
    it (min(0, nan) was 0); (2) a claim met within its tolerance one parameter at a time is no
    conflict (7 .. 8.5 % against +9 +- 3); (3) the two web kinds are judged each on its own: a
    claim that neither kind meets inside the cross-section's range is named even though the
    paper's value lies between them; (4) separate intervals where a scan meets the claim are
    named separately (not one interval spanning the range); (5) an inequality's shortfall is
    |r| - 1 tolerances; (6) without scans no sentence mentions them."""
    from workbench.studies.fit_run import conflicts, web_range_conflicts
    spec = F.parse_fit_spec(_doc(parameters=[{"path": PAD, "lower": 3e7, "upper": 3e8, "scale": "log", "unit": "N/m"}]),
                            {"single": _tiny("single"), "double": _tiny("double")})
    t = spec.targets[0]
    inc = dataclasses.replace(t, expect="increase", min_effect=1.0, paper=None)
    assert math.isnan(inc.residual(float("nan"))) and math.isnan(t.residual(float("nan")))
    sens = [{"target": t.name, "parameter": PAD, "values": [3e7, 6e7, 1.5e8, 3e8], "ours": [7.0, 7.5, 8.0, 8.5],
             "span": 1.5, "per_decade": 1.5, "goal": 9.0, "slope_unit": "% per decade"}]
    assert conflicts(spec, sens, [], None, {PAD: 9.5e7}) == []
    far = [dict(sens[0], ours=[1.0, 2.0, 3.0, 4.0])]
    (text,) = conflicts(spec, far, [], None, {PAD: 9.5e7})
    assert "web scan" not in text
    f = [1000.0, 2154.0, 4642.0, 10000.0]
    ranges = {"web_cut_on": {"status": "derived", "lower": 4320.0, "upper": 5200.0}}
    scans = [{"web_kind": "continuous", "web_cut_on_Hz": f, "ours": [[12.0], [9.0], [5.2], [9.5]]},
             {"web_kind": "discrete", "web_cut_on_Hz": f, "ours": [[20.0], [18.0], [13.4], [13.0]]}]
    (w,) = web_range_conflicts(spec, scans, ranges)
    assert "continuous-web scan between 1 and 4.3 kHz; continuous-web scan between 5.2 and 10 kHz" in w
    assert "between 1 and 10 kHz" not in w and "discrete" not in w.split("only outside")[1]
    missed = {"targets": [{"claim": t.name, "ours": -0.5, "residual": -1.5}]}
    spec_inc = dataclasses.replace(spec, targets=(inc,))
    (text,) = conflicts(spec_inc, [dict(sens[0], target=inc.name, ours=[-2.0, -1.0, -0.5, 0.0])], [], missed, {PAD: 9.5e7})
    assert "0.50 tolerances short of the paper's ≥ +1 % (increase)" in text
