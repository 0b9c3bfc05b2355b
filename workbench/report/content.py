"""The report's content: each section's text, tables and figures, chosen from the result file
and its comparison Dataset (workbench.analysis.compare.compare_file) alone."""

from __future__ import annotations

import datetime as _dt
import json
import math
import textwrap
from collections.abc import Sequence

import numpy as np

from .blocks import Bullets, Fig, Para, Pre, Section, Table, num, sig, unit_html
from .select import band_names, case_groups, palette, case_title, grid_words, model_names, model_pairs, nominal_label, report_outputs, style_of, table_value
from .plots import RESONANCE_KEYS, difference_figure, new_figure, receptance_figures, spectrum_figure, time_figure, zoom_figure


MAX_CASE_FIGURES = 8


def _summary(rf, tables: dict, claims: list[dict]) -> Section:
    s = Section("summary")
    kind = {"study": "study", "simulation": "simulation (railbench simulate)", "receptance": "receptance"}.get(
        rf.kind, rf.kind)
    s.blocks.append(Para(f"Report of {rf.path.name}: {rf.title} ({kind} file)."))
    try:
        doc = json.loads(rf.attrs.get("input_json", "{}"))
    except ValueError:
        doc = {}
    doc = doc if isinstance(doc, dict) else {}
    if rf.kind != "study" and doc.get("name"):
        s.blocks.append(Para(f"Input configuration: {doc['name']}."))
    desc = str(rf.attrs.get("study_description") or doc.get("description") or "")
    if desc:
        s.blocks.append(Para(desc))
    facts = []
    if rf.variants:
        models = model_names(rf)
        cases = case_groups(rf)
        ax = f" (study axis {rf.model_axis!r})" if rf.model_axis else " (rail.model)"
        facts.append(f"Compared: {len(rf.variants)} variant(s); models{ax}: {', '.join(models)}; "
                     f"{len(cases)} case(s)" + (": " + "; ".join(case_title(c) for c, _ in cases[:MAX_CASE_FIGURES])
                                               if cases[0][0] else "") + ("; ..." if len(cases) > MAX_CASE_FIGURES
                                                                          else "") + ".")
        v0 = rf.variants[0]
        facts.append(f"Record: {v0.time_s[-1] - v0.time_s[0]:.4g} s at {v0.fs_Hz:.6g} Hz output rate "
                     f"(first variant); outputs compared: {', '.join(tables) or 'none'}.")
        if tables:
            t0 = next(iter(tables.values()))
            how = ("the variant of the baseline model in the same case" if t0.attrs["baseline"].startswith("model")
                   else "that variant")
            facts.append(f"Baseline: {t0.attrs['baseline']}; each variant is compared with {how}.")
    if rf.receptance is not None:
        facts.append(f"Receptance of {len(rf.receptance.labels)} model(s): {', '.join(rf.receptance.labels)}, "
                     f"{rf.receptance.freqs_Hz[0]:.6g}-{rf.receptance.freqs_Hz[-1]:.6g} Hz.")
    s.blocks.append(Bullets(facts))
    diffs = []
    for out, t in tables.items():
        pairs = model_pairs(t)
        for b in band_names(t):
            cand = [(v, w) for v, w in pairs if math.isfinite(table_value(t, "band_difference_dB", v, band=b))]
            if not cand:
                continue
            v, w = max(cand, key=lambda p: abs(table_value(t, "band_difference_dB", p[0], band=b)))
            diffs.append(f"{out}, {b}: largest difference {v} vs {w}: "
                         f"{table_value(t, 'band_difference_dB', v, band=b):+.2f} dB "
                         f"({table_value(t, 'band_change_percent', v, band=b):+.1f} %).")
    if tables:
        t = next(iter(tables.values()))
        for key, what in (("peak_wheel_rail_force_N", "peak wheel-rail force"),
                          ("peak_frame_acceleration_g", "peak frame acceleration"),
                          ("force_attenuation_time_s", "force attenuation time")):
            cand = [(v, w) for v, w in model_pairs(t) if math.isfinite(table_value(t, "metric_change_percent", v, metric=key))]
            if cand:
                v, w = max(cand, key=lambda p: abs(table_value(t, "metric_change_percent", p[0], metric=key)))
                diffs.append(f"{what}: largest difference {v} vs {w}: "
                             f"{table_value(t, 'metric_change_percent', v, metric=key):+.1f} %.")
    rec = rf.receptance
    if rec is not None and len(rec.labels) > 1:
        for key, what, _ in RESONANCE_KEYS:
            fr = rec.resonances.get(key)
            if fr is None or not np.isfinite(fr).any():
                continue
            lo, hi = int(np.nanargmin(fr)), int(np.nanargmax(fr))
            edge = ""
            if np.isclose(fr[lo], rec.freqs_Hz[0]) or np.isclose(fr[hi], rec.freqs_Hz[-1]):
                edge = " (at the edge of the computed range: the true peak may lie outside it)"
            if fr[hi] - fr[lo] < 0.05:
                diffs.append(f"receptance, {what}: {fr[lo]:.1f} Hz for every model{edge}.")
            else:
                diffs.append(f"receptance, {what}: {fr[lo]:.1f} Hz ({rec.labels[lo]}) to {fr[hi]:.1f} Hz "
                             f"({rec.labels[hi]}), a spread of {fr[hi] - fr[lo]:.1f} Hz{edge}.")
    if claims:
        n_ok = sum(c["verdict"] == "agrees" for c in claims)
        checkable = [c for c in claims if c["verdict"] in ("agrees", "disagrees")]
        others = len(claims) - len(checkable)
        n_file = len(rf.paper.get("claims", [])) if rf.paper else len(claims)
        text = f"seed paper: {n_ok} of {len(checkable)} checkable statement(s) agree with ours"
        extra = []
        if others:
            extra.append(f"{others} without a verdict (figure only, inconclusive or not comparable)")
        if n_file > len(claims):
            extra.append(f"{n_file - len(claims)} need models this size of the study does not run")
        diffs.append(text + (f"; {'; '.join(extra)}" if extra else "") + " (see below).")
    if diffs:
        s.blocks.append(Para("Largest differences between models:" if len(model_names(rf)) > 1 or rec is not None
                             else "Largest differences between variants:"))
        s.blocks.append(Bullets(diffs))
    elif rf.variants:
        s.blocks.append(Para("No variant has a baseline partner other than itself: nothing to compare."))
    return s


def _paper(claims: list[dict]) -> Section | None:
    if not claims:
        return None
    s = Section("paper")
    s.blocks.append(Table(["statement", "paper", "ours", "verdict"],
                          [[c["claim"], c["paper"], c["ours"], c["verdict"]] for c in claims],
                          "The seed paper's reported figures beside ours (verdict computed from the tolerance)."))
    s.blocks.append(Bullets([c["sentence"] for c in claims]))
    return s


def _range_position(value: float, par: dict) -> float:
    """Where ``value`` lies in the parameter's cited range: 0 at the lower bound, 1 at the upper
    (in log10 for log-scaled parameters, as the optimiser sees it)."""
    lo, hi = par["lower"], par["upper"]
    if par.get("scale") == "log":
        return math.log10(value / lo) / math.log10(hi / lo)
    return (value - lo) / (hi - lo)


def _goal_lines(ax, target: dict) -> None:
    """The claim on a panel (dotted red): the paper's number, the edge of an inequality
    ("increase" / "decrease"), or the +-tolerance band of "close"."""
    from ..studies.fit_run import goal_of
    goal, text = goal_of(target)
    label = f"paper {text}"
    if target.get("expect") == "close":
        tol = float(target["tolerance"])
        ax.axhspan(-tol, tol, color="#b22222", alpha=0.08, label=label)
    else:
        ax.axhline(goal, color="#b22222", lw=1.0, ls=":", label=label)


def _sensitivity_figure(doc: dict, names: list[str]) -> Fig:
    """One panel per claim: the claim against each parameter's position in its range, one
    parameter at a time (the sensitivity table's values), with the paper's number."""
    fig = new_figure(10, 4.2)
    axes = fig.subplots(1, len(names), squeeze=False)[0]
    pars = {p["path"]: p for p in doc["parameters"]}
    colours = palette()
    for j, (ax, n) in enumerate(zip(axes, names)):
        tj = doc["targets"][j]
        rows = [r for r in doc["sensitivity"] if r["target"] == n]
        for i, r in enumerate(rows):
            x = [_range_position(v, pars[r["parameter"]]) for v in r["values"]]
            ax.plot(x, r["ours"], marker="o", ms=3.5, color=colours[i % len(colours)], label=r["parameter"])
        _goal_lines(ax, tj)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xlabel("position in the cited range (0: lower, 1: upper bound)")
        ax.set_ylabel(f"{'change to the baseline' if tj['kind'] == 'change' else tj['metric']} [{tj['unit']}]")
        ax.set_title(textwrap.fill(n, 48), fontsize=9)
        ax.grid(True, alpha=0.25)
        ax.legend(fontsize=7, loc="best")
    return Fig("implications-sensitivity", fig,
               "Each claim against each parameter across its cited range, one parameter at a time, the others "
               "at the range centres; red: the paper's claim (dotted: its number or the edge of an increase / "
               "decrease; shaded: the band of 'close'). A claim whose red line no curve reaches is "
               "out of reach one parameter at a time.")


def _plausibility_table(rows: list[dict], caption: str) -> Table:
    """Best-fit parameters (and implied quantities) against their cited ranges, with the verdicts."""
    return Table(["quantity", "model", "value", "cited range", "verdict"],
                 [[x["quantity"], x["model"], f"{x['value']:.3g} {x['unit']}",
                   f"{x['lower']:.3g} .. {x['upper']:.3g}" if x["lower"] is not None else "–", x["verdict"]]
                  for x in rows], caption)


def _joint_blocks(doc: dict, study: str) -> list:
    """The part of the implications section for one joint fit document that includes ``study``:
    what was fitted together, every claim's residual at the one best-fit track (this study's and
    the others'), and the plausibility of that track."""
    from ..studies.fit_run import goal_of, joint_command, joint_studies_of
    others = [n for n in joint_studies_of(doc) if n != study]
    fit = doc["fit"]
    agree = all(abs(x["residual"]) <= 1.0 for x in fit["targets"])
    mine = [x for x in fit["targets"] if x["claim"].startswith(f"{study}: ")]
    blocks = [Para(
        f"One track for the claims of this study and of {' and '.join(others)} together ({joint_command(doc)}): "
        "every member applies the same parameters to every study's models, each study's claims measured with its own [compare] settings. "
        + (f"The best track meets all {len(fit['targets'])} claims" if agree else
           f"The best track does not meet all {len(fit['targets'])} claims")
        + f" (misfit {fit['misfit']:.3g}); this study's {len(mine)}: "
        + "; ".join(f"{x['claim'].removeprefix(study + ': ')} {x['ours']:+.3g} {x['unit']} (paper {goal_of(x)[1]})"
                    for x in mine) + ".")]
    blocks.append(Table(["study", "claim", "paper", "joint best fit", "residual [tolerances]"],
                        [[x["claim"].split(": ", 1)[0], x["claim"].split(": ", 1)[-1], goal_of(x)[1],
                          f"{x['ours']:+.3g} {x['unit']}", f"{x['residual']:+.2f}"] for x in fit["targets"]],
                        f"Joint fit of {' + '.join(joint_studies_of(doc))} ({doc.get('size', 'full')} size) after "
                        f"{fit['generations']} generation(s), {fit['n_evaluations']} members: "
                        + ", ".join(f"{k} = {v:.3g}" for k, v in fit["best"].items()) + "."))
    blocks.append(_plausibility_table(fit["plausibility"], "The joint best-fit track against the cited ranges."))
    return blocks


def _plausible_blocks(doc: dict, study: str) -> list:
    """The part of the implications section for one ``--plausible`` fit document (the study's own
    or a joint one): what was cut to which range, the best fit inside the ranges with every claim's
    residual (where it was run), and the claims no plausible set meets."""
    from ..studies.fit_run import goal_of
    joint = doc.get("study", "").startswith("joint-")
    bounds = ", ".join(f"{p['path']} {p['lower']:.3g} .. {p['upper']:.3g} {p['unit']}" for p in doc.get("parameters", []))
    blocks = [Para(f"Inside the cited plausible ranges ({'joint fit ' + doc['study'].removeprefix('joint-') if joint else study}, "
                   f"railbench fit --plausible): every parameter's bounds cut to its cited range, the web's from the "
                   f"cross-section (head-foot antiphase cut-on of 60 kg/m sections by SAFE){': ' + bounds if bounds else ''}.")]
    fit = doc.get("fit")
    if fit:
        agree = all(abs(x["residual"]) <= 1.0 for x in fit["targets"])
        blocks.append(Table(["claim", "paper", "best plausible fit", "residual [tolerances]"],
                            [[x["claim"], goal_of(x)[1], f"{x['ours']:+.3g} {x['unit']}", f"{x['residual']:+.2f}"]
                             for x in fit["targets"]],
                            ("Every claim is met by a plausible set" if agree else "No plausible set found meets every claim")
                            + f" (best misfit {fit['misfit']:.3g} after {fit['generations']} generation(s), "
                            f"{fit['n_evaluations']} members): " + ", ".join(f"{k} = {v:.3g}" for k, v in fit["best"].items())
                            + "."))
    if doc.get("conflicts"):
        blocks.append(Bullets(doc["conflicts"]))
    return blocks


def _implications(doc: dict | None, joints: Sequence[dict] = (), study: str = "",
                  plausible: Sequence[dict] = ()) -> Section | None:
    """Section from the study's fit document (workbench.studies.fit_run, ``<stem>.fit.json`` beside the
    study file): sensitivity table, web scans of both web kinds (figure), the best fit with its
    residuals, implied quantities and plausibility verdicts, and the conflicts; then, per joint fit
    document in ``joints`` that includes ``study``, one track for several studies' claims; then the
    ``--plausible`` documents (the fit inside the cited ranges)."""
    if not doc:
        if not joints and not plausible:
            return None
        s = Section("implications")
        for j in joints:
            s.blocks.extend(_joint_blocks(j, study))
        for p in plausible:
            s.blocks.extend(_plausible_blocks(p, study))
        return s
    from ..studies.fit_run import goal_of
    s = Section("implications")
    names = [t["name"] for t in doc["targets"]]
    s.blocks.append(Para(
        "The seed paper does not print its track, its web or its polygon amplitudes. Below, each claim's "
        "sensitivity to those parameters across ranges cited from the literature (data/fit/plausible_ranges.toml, "
        "docs/fit.md), the claims against the web stiffness for both web kinds, and "
        + ("the differential-evolution fit of the parameters to the paper's numbers."
           if doc.get("fit") else "(at the full size, railbench paper --full) a differential-evolution fit.")))
    s.blocks.append(Table(["parameter", "claim", "change per decade", "span across the range", "paper"],
                          [[f"{r['parameter']} [{r['unit']}]", r["target"], f"{r['per_decade']:+.3g} {r['slope_unit']}",
                            f"{r['span']:.3g} {r['target_unit']}", goal_of(r)[1]]
                           for r in doc["sensitivity"]],
                          "One parameter at a time across its range, the others at the range centres "
                          "(geometric mean): " + ", ".join(f"{k} = {v:.3g}" for k, v in doc["reference"].items())
                          + ". Change per decade: least-squares slope against log10 of the parameter."))
    if doc["sensitivity"]:
        s.blocks.append(_sensitivity_figure(doc, names))
    if doc["scans"]:
        fig = new_figure(10, 4.2)
        axes = fig.subplots(1, len(names), squeeze=False)[0]
        styles = {"continuous": "-", "discrete": "--"}
        for j, (ax, n) in enumerate(zip(axes, names)):
            for sc in doc["scans"]:
                ax.semilogx(sc["web_cut_on_Hz"], [row[j] for row in sc["ours"]], styles.get(sc["web_kind"], ":"),
                            marker="o", ms=3.5, color="#1f4e9c", label=f"{sc['web_kind']} web")
            _goal_lines(ax, doc["targets"][j])
            ax.axhline(0.0, color="k", lw=0.6)
            ax.set_xlabel("web antiphase cut-on [Hz]")
            tj = doc["targets"][j]
            ax.set_ylabel(f"{'change to the baseline' if tj['kind'] == 'change' else tj['metric']} [{tj['unit']}]")
            ax.set_title(textwrap.fill(n, 48), fontsize=9)
            ax.grid(True, which="both", alpha=0.25)
            ax.legend(fontsize=8, loc="best")
        s.blocks.append(Fig("implications-web-scan", fig,
                            "Each claim against the web's head-foot antiphase cut-on frequency "
                            "(sqrt(k_web (1/m_h + 1/m_f)) / 2 pi), for the continuous web and the seed's literal "
                            "discrete web (springs at the sleepers), other parameters at the range centres; "
                            "red: the paper's claim (dotted: number or edge of an inequality; shaded: 'close')."))
        rows = []
        for sc in doc["scans"]:
            for k, f, ours, m in zip(sc["stiffness_N_per_m2"], sc["web_cut_on_Hz"], sc["ours"], sc["misfit"]):
                rows.append([sc["web_kind"], f"{k:.3g}", f"{f:.0f}"] + [num(y, "+.3g") for y in ours] + [num(m, ".3g")])
        units = [t["unit"] for t in doc["targets"]]
        s.blocks.append(Table(["web", "k_web [N/m²]", "cut-on [Hz]"] + [f"{n} [{u}]" for n, u in zip(names, units)]
                              + ["misfit"],
                              rows, "Web scans (misfit: sum of weighted squared residuals in tolerances; 1 per claim "
                              "is the edge of 'agrees')."))
    fit = doc.get("fit")
    if fit:
        s.blocks.append(Table(["claim", "paper", "best fit", "residual [tolerances]"],
                              [[x["claim"], goal_of(x)[1], f"{x['ours']:+.3g} {x['unit']}",
                                f"{x['residual']:+.2f}"] for x in fit["targets"]],
                              f"Best fit after {fit['generations']} generation(s), {fit['n_evaluations']} members "
                              f"(misfit {fit['misfit']:.3g}): " + ", ".join(f"{k} = {v:.3g}" for k, v in fit["best"].items())
                              + "."))
        s.blocks.append(_plausibility_table(fit["plausibility"], "Best-fit parameters against their cited ranges "
                                            "(the web's: the head-foot antiphase cut-on of 60 kg/m cross-sections "
                                            "by SAFE, data/rail/sections/web_cut_on_60kg.toml)."))
        imp = fit["implied"]
        keys = list(next(iter(imp.values())))
        s.blocks.append(Table(["model"] + keys, [[m] + [num(v, ".4g") for v in q.values()] for m, q in imp.items()],
                              "Physical quantities implied by the best fit (closed-form estimates, workbench.studies.fit."
                              "implied_quantities)."))
    if doc["conflicts"]:
        s.blocks.append(Bullets(doc["conflicts"]))
    else:
        s.blocks.append(Para("Every claim is reached by some parameter set inside the cited ranges."))
    for j in joints:
        s.blocks.extend(_joint_blocks(j, study))
    for p in plausible:
        s.blocks.extend(_plausible_blocks(p, study))
    return s


def _case_sections(rf) -> tuple[Section | None, Section | None]:
    if not rf.variants:
        return None, None
    style = style_of(rf)
    cases = case_groups(rf)
    shown = cases[:MAX_CASE_FIGURES]
    th, sp = Section("time-histories"), Section("spectra")
    note = (f"Showing {len(shown)} of {len(cases)} cases; the band tables below cover every variant."
            if len(cases) > len(shown) else "")
    for sec in (th, sp):
        if note:
            sec.blocks.append(Para(note))
    for i, (case, vs) in enumerate(shown):
        th.blocks.append(time_figure(rf, case, vs, style, i))
        zoom = zoom_figure(rf, case, vs, style, i)
        if zoom is not None:
            th.blocks.append(zoom)
        sp.blocks.append(spectrum_figure(rf, case, vs, style, i))
    return th, sp


def _receptance(rf) -> Section | None:
    rec = rf.receptance
    if rec is None or not rec.labels:
        return None
    s = Section("receptance")
    keys = [k for k, _, _ in RESONANCE_KEYS if k in rec.resonances]
    keys += [k for k in rec.resonances if k not in keys]
    names = [rec.model_names[i] if i < len(rec.model_names) else lb for i, lb in enumerate(rec.labels)]
    show_def = names != list(rec.labels)
    header = ["model"] + (["rail model"] if show_def else []) + [
        k.replace("_Hz", "").replace("_", " ") + " [Hz]" for k in keys]
    rows = [[lb] + ([names[i]] if show_def else []) + [num(rec.resonances[k][i], ".1f") for k in keys]
            for i, lb in enumerate(rec.labels)]
    s.blocks.append(Table(header, rows, "Detected resonances (peaks of |point receptance|) and closed-form "
                                        f"estimates per model; computed from {rec.freqs_Hz[0]:.6g} to "
                                        f"{rec.freqs_Hz[-1]:.6g} Hz, {grid_words(rec.freqs_Hz)}."))
    s.blocks.extend(receptance_figures(rec))
    return s


def _bands(rf, tables: dict) -> Section | None:
    if not tables:
        return None
    s = Section("bands")
    for out, t in tables.items():
        bands = band_names(t)
        u = unit_html(t.attrs["units"])
        s.blocks.append(Table(["variant", "model", "pinned-pinned [Hz]"] + [f"RMS {b} [{u}]" for b in bands],
                              [[str(v), str(m), num(float(pp), ".0f")]
                               + [sig(table_value(t, "band_rms", str(v), band=b)) for b in bands]
                               for v, m, pp in zip(t["variant"].values, t["model"].values, t["pinned_pinned_Hz"].values)],
                              f"{out}: RMS in the named bands (wheel {t.attrs['wheel']}; pinned-pinned band: "
                              "(1 ± 0.1) × that variant's pinned-pinned frequency)."))
    for out, t in tables.items():
        lv = t["third_octave_level_dB"]
        keep = [j for j in range(lv.sizes["third_octave"]) if np.isfinite(lv.values[:, j]).any()]
        if keep:
            nominal = t["third_octave"].values
            s.blocks.append(Table(["variant"] + [f"{nominal_label(nominal[j])} Hz" for j in keep],
                                  [[str(v)] + [num(float(lv.values[i, j]), ".1f") for j in keep]
                                   for i, v in enumerate(t["variant"].values)],
                                  f"{out}: third-octave band levels [{unit_html(lv.attrs['units'])}], bands "
                                  "labelled by their nominal ISO 266 centre frequency (n/a: the record is too "
                                  "short to resolve the band)."))
    t = next(iter(tables.values()))
    mv = lambda v, k: table_value(t, "metric_value", v, metric=k)  # noqa: E731
    s.blocks.append(Table(["variant", "model", "peak force [kN]", "peak wheelset displacement [mm]",
                           "peak frame acceleration [g]", "peak wheelset acceleration [g]", "attenuation time [ms]"],
                          [[str(v), str(m), num(mv(v, "peak_wheel_rail_force_N"), ".2f", 1e-3),
                            num(mv(v, "peak_wheelset_displacement_m"), ".4f", 1e3),
                            num(mv(v, "peak_frame_acceleration_g"), ".4f"),
                            num(mv(v, "peak_wheelset_acceleration_g"), ".3f"),
                            num(mv(v, "force_attenuation_time_s"), ".2f", 1e3)]
                           for v, m in zip(t["variant"].values, t["model"].values)],
                          f"Time-domain metrics of wheel {t.attrs['wheel']} (from the moment a local rail "
                          "excitation reaches it, and after the study's run-in; wheelset displacement from its "
                          "initial static value; attenuation time: from the largest force peak before the next "
                          "wheel reaches the same rail position until |F - F_static| stays below 10 % of it; n/a "
                          "when it never settles in that window)."))
    return s


def _differences(rf, tables: dict) -> Section | None:
    if not any(model_pairs(t) for t in tables.values()):
        return None
    s = Section("differences")
    for out, t in tables.items():
        bands = band_names(t)
        s.blocks.append(Table(["variant", "baseline"] + [f"{b} [dB]" for b in bands] + [f"{b} [%]" for b in bands],
                              [[v, w] + [num(table_value(t, "band_difference_dB", v, band=b), "+.2f") for b in bands]
                               + [num(table_value(t, "band_change_percent", v, band=b), "+.1f") for b in bands]
                               for v, w in model_pairs(t)],
                              f"{out}: band level difference to the baseline partner (20 log10 of the RMS ratio) "
                              f"and relative RMS difference; baseline {t.attrs['baseline']}."))
    t = next(iter(tables.values()))
    keys = (("peak_wheel_rail_force_N", "peak force"), ("peak_wheelset_displacement_m", "peak wheelset displacement"),
            ("peak_frame_acceleration_g", "peak frame acceleration"), ("force_attenuation_time_s", "attenuation time"))
    s.blocks.append(Table(["variant", "baseline"] + [f"{w} [%]" for _, w in keys],
                          [[v, w] + [num(table_value(t, "metric_change_percent", v, metric=k), "+.1f") for k, _ in keys]
                           for v, w in model_pairs(t)],
                          "Time-domain metrics: relative difference to the baseline partner."))
    fig = difference_figure(tables)
    if fig is not None:
        s.blocks.append(fig)
    return s


def _variants(rf) -> Section:
    from ..schema.export import variant_table_rows
    s = Section("variants")
    if rf.variant_table or rf.variants:
        header, units, rows = variant_table_rows(rf)
        shown = range(len(header))
        head = [h if units[j] in ("-", "") else f"{h} [{unit_html(units[j])}]" for j, h in enumerate(header)]
        out_rows = []
        for r in rows:
            cells = []
            for j in shown:
                x = r[j]
                if header[j] == "variant_hash":
                    cells.append(str(x)[:10])
                elif isinstance(x, float):
                    cells.append(num(x, ".6g"))
                else:
                    cells.append(str(x))
            out_rows.append(cells)
        s.blocks.append(Table(head, out_rows, "One row per variant: label, model and the input fields that differ "
                                              "(variant_hash: first 10 characters)."))
        if rf.variants:
            s.blocks.append(Table(["variant", "rail model", "time step [s]", "output rate [Hz]", "modes",
                                   "rail length [m]", "pinned-pinned [Hz]", "pinned-pinned from"],
                                  [[v.label, v.rail_model, num(v.batch_attrs.get("time_step_s")),
                                    num(v.batch_attrs.get("output_rate_Hz"), ".6g"),
                                    str(v.batch_attrs.get("n_modes", "")), num(v.batch_attrs.get("rail_length_m")),
                                    num(v.pinned_pinned_Hz, ".1f"), v.pinned_pinned_source] for v in rf.variants],
                                  "Model set-up of each variant (from its batch)."))
    elif rf.receptance is not None:
        rec = rf.receptance
        s.blocks.append(Table(["model", "definition"], [[lb, rec.model_names[i] if i < len(rec.model_names) else lb]
                                                         for i, lb in enumerate(rec.labels)],
                              "Receptance file: one track per model, no time-domain variants."))
    else:
        s.blocks.append(Para("The file holds no variants."))
    return s


PROVENANCE_KEYS = ("kind", "software_version", "git_commit", "created_utc", "schema_version", "study_name",
                   "study_kind", "study_size", "study_file", "study_hash", "rail_model", "arch", "workers",
                   "wall_time_s")


def _provenance_section(rf) -> Section:
    s = Section("provenance")
    rows = [[k, str(rf.attrs[k])] for k in PROVENANCE_KEYS if k in rf.attrs]
    rows.append(["report written", _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")])
    s.blocks.append(Table(["attribute", "value"], rows, f"Root attributes of {rf.path.name}."))
    try:
        seeds = json.loads(rf.attrs.get("seeds_json", "{}"))
    except ValueError:
        seeds = {}
    if seeds:
        keys = list(dict.fromkeys(k for d in seeds.values() if isinstance(d, dict) for k in d))
        s.blocks.append(Table(["variant"] + keys, [[lb] + [str(d.get(k, "")) if isinstance(d, dict) else str(d)
                                                           for k in keys] for lb, d in seeds.items()],
                              "Random seeds per variant."))
    toml = str(rf.attrs.get("input_toml", ""))
    if toml:
        s.blocks.append(Pre(toml, "Input TOML as stored in the file (attribute input_toml)."))
    return s


def build_sections(rf, fit_doc: dict | None = None, joint_docs: Sequence[dict] = (), study: str = "",
                   plausible_docs: Sequence[dict] = ()) -> list[Section]:
    """Every section of the report of ``rf`` (a workbench.schema.results.ResultFile), in order;
    ``fit_doc``: the study's fit document (workbench.studies.fit_run), if any; ``joint_docs``: the
    joint fit documents that include the study named ``study``."""
    from ..analysis.compare import compare_file
    tables = {}
    if rf.variants:
        for out in report_outputs(rf):
            tables[out] = compare_file(rf, output=out, baseline=None)
    claims = []
    if rf.variants:
        from ..studies.paper import evaluate_claims
        claims = evaluate_claims(rf)
    th, sp = _case_sections(rf)
    secs = [_summary(rf, tables, claims), _paper(claims), _implications(fit_doc, joint_docs, study, plausible_docs), th, sp, _receptance(rf), _bands(rf, tables),
            _differences(rf, tables), _variants(rf), _provenance_section(rf)]
    return [s for s in secs if s is not None]
