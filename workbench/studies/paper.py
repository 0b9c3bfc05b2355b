"""The seed paper's reported figures beside ours (for the report).

A study lists the paper's statements under ``[[paper.claims]]``::

    claim   = "peak wheel-rail force, double vs single"     # what the paper says, in words
    metric  = "peak_wheel_rail_force_N"    # a compare-table metric, "rms <band>", or
                                           # "force_amplitude_N" (spectral amplitude of the wheel-1
                                           # force at frequency_Hz, the largest bin within +-5 %)
    model   = "double"                     # level of the study's model axis
    baseline = "single"                    # for kind = "change"
    case    = { order = "10" }             # other axes' levels (default: every case, averaged)
    kind    = "change" | "value"           # percent change against the baseline, or an absolute value
    paper   = 9.0                          # the paper's number (% for change), or omit and give
    expect  = "increase" | "decrease" | "close"   # a qualitative statement
    paper_text = "Figure 10 only"          # or neither: the paper shows it without a number (ours listed)
    tolerance = 3.0                        # agreement band: percentage points (change) or relative
                                           # fraction (value); default 3 pp / 25 %; "close": every case
                                           # within it (default 5 %)
    min_effect = 1.0                       # "increase"/"decrease": every case must change by at least
                                           # this many percent in that direction to agree; all the
                                           # other way: disagrees; mixed: inconclusive
    frequency_Hz = 92.7                    # for force_amplitude_N
    unit    = "g"                          # display unit of a value claim

``[paper] note`` says why ours may differ (the seed does not give its track or web data).
The verdict is computed, never written into the study: agrees / disagrees / inconclusive /
figure only / not comparable. ``reason`` (per claim) or the note is added to every disagreement.
"""

from __future__ import annotations

import math

import numpy as np

from ..analysis.compare import amplitude_spectrum, claim_value, compare_file, metric_unit, percent_change

CLOSE_PP = 5.0
DEFAULT_TOLERANCE = {"change": 3.0, "value": 0.25}    # percentage points (change), relative (value)


def force_amplitude_N(v, f_Hz: float, wheel: int = 0, window: float = 0.05, run_in_s: float = 0.0) -> float:
    """Largest Hann-corrected amplitude of the wheel force within f (1 +- window), from the
    study's run-in (``[compare] run_in_s``) on, on an 8x zero-padded grid (a peak between the
    record's bins is read within 0.3 %, not up to 15 % low)."""
    x = v.results["wheel_rail_force"][int(np.searchsorted(v.time_s, run_in_s)):, wheel]
    f, a = amplitude_spectrum(x, v.fs_Hz, oversample=8)
    sel = (f >= f_Hz * (1 - window)) & (f <= f_Hz * (1 + window))
    return float(a[sel].max()) if sel.any() else float("nan")


def _metric(ds, v, claim: dict) -> float:
    m = claim["metric"]
    if m == "force_amplitude_N":
        return force_amplitude_N(v, float(claim["frequency_Hz"]), run_in_s=float(ds.attrs.get("run_in_s", 0.0)))
    return claim_value(ds, v.label, m)


def _fmt(x: float, unit: str) -> str:
    if not math.isfinite(x):
        return "n/a"
    if unit == "%":
        return f"{x:+.1f} %"
    if unit == "N":
        return f"{x / 1e3:.3g} kN"
    if unit == "m":
        return f"{x * 1e3:.3f} mm"
    if unit == "s":
        return f"{x * 1e3:.1f} ms"
    return f"{x:.3g} {unit}".strip()


def evaluate_claims(rf) -> list[dict]:
    """One dict per claim: claim, paper, ours, verdict, sentence, metric (strings) and value (our
    number as a float: the mean over the claim's cases; NaN where not comparable)."""
    claims = rf.paper.get("claims", []) if rf.paper else []
    if not claims or not rf.variants:
        return []
    note = rf.paper.get("note", "")
    ds = compare_file(rf)
    ma = rf.model_axis
    out = []
    for c in claims:
        kind = c.get("kind", "change")
        case = {k: str(val) for k, val in c.get("case", {}).items()}
        sel = [v for v in rf.variants if v.group_label(ma) == c.get("model")
               and all(v.levels.get(k) == val for k, val in case.items())]
        if not sel:                    # a model this size of the study does not run
            continue
        ours_vals = []
        for v in sel:
            val = _metric(ds, v, c)
            if kind == "change":
                base = [w for w in rf.variants if w.group_label(ma) == c.get("baseline") and w.case(ma) == v.case(ma)]
                if not base:
                    continue
                b = _metric(ds, base[0], c)
                val = percent_change(val, b)
            ours_vals.append(val)
        unit = "%" if kind == "change" else c.get("unit", metric_unit(c["metric"]))
        ours = float(np.mean(ours_vals)) if ours_vals else float("nan")
        spread = (f" (range {_fmt(min(ours_vals), unit)} .. {_fmt(max(ours_vals), unit)} over {len(ours_vals)} cases)"
                  if len(ours_vals) > 1 else "")
        paper = c.get("paper")
        expect = c.get("expect")
        tol = float(c.get("tolerance", DEFAULT_TOLERANCE[kind]))
        if not ours_vals or not math.isfinite(ours):
            verdict = "not comparable"
        elif paper is not None:
            err = ours - float(paper)
            ok = abs(err) <= tol if kind == "change" else abs(err) <= tol * abs(float(paper))
            verdict = "agrees" if ok else "disagrees"
        elif expect in ("increase", "decrease"):
            sign = 1.0 if expect == "increase" else -1.0
            effect = float(c.get("min_effect", 1.0))
            if all(sign * x >= effect for x in ours_vals):
                verdict = "agrees"
            elif all(sign * x <= 0 for x in ours_vals):
                verdict = "disagrees"
            else:
                verdict = "inconclusive"
        elif expect == "close":
            tol_c = float(c.get("tolerance", CLOSE_PP))
            verdict = "agrees" if all(abs(x) <= tol_c for x in ours_vals) else "disagrees"
        else:
            verdict = "figure only" if c.get("paper_text") else "not comparable"
        paper_txt = _fmt(float(paper), unit) if paper is not None else (expect or c.get("paper_text", "-"))
        if kind == "change" and paper is None and expect == "close":
            paper_txt = f"close (within {float(c.get('tolerance', CLOSE_PP)):g} %)"
        ours_txt = _fmt(ours, unit) + spread
        what = f"{c.get('model')} vs {c.get('baseline')}" if kind == "change" else str(c.get("model"))
        sentence = f"{c['claim']} ({what}): the paper reports {paper_txt}, we obtain {ours_txt}; {verdict}"
        if paper is not None and verdict in ("agrees", "disagrees") and kind == "change":
            sentence += f" (tolerance {tol:g} percentage points)"
        sentence += "."
        if verdict == "inconclusive":
            sentence += (f" Not every case changes by at least {float(c.get('min_effect', 1.0)):g} % in the paper's "
                         "direction, and not every case goes the other way.")
        if verdict in ("disagrees", "inconclusive"):
            sentence += " " + (c.get("reason") or note)
        out.append({"claim": c["claim"], "paper": paper_txt, "ours": ours_txt, "verdict": verdict,
                    "sentence": sentence.strip(), "metric": c["metric"], "value": ours})
    return out
