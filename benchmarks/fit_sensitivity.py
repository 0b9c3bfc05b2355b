"""One-at-a-time sensitivity of the seed harmonic's claims to the unprinted track and web data
(issue 14, workbench.fit.sensitivity), with the time it takes.

Models: the ``single`` and ``double`` levels of studies/paper-harmonic.toml (its quick size, or a
shortened record with ``--tiny``). Parameters: pad, ballast and subgrade stiffness and sleeper
mass over their cited ranges (data/fit/plausible_ranges.toml) and the web stiffness over its
provisional (blocked) range. Targets: the study's claims with a paper number on these two models.
Every point of every parameter, for both models, is one ``evaluate`` call: one kernel launch
per rail model.

    python benchmarks/fit_sensitivity.py --tiny     # 0.03 s record, modes to 1 kHz: about a minute
    python benchmarks/fit_sensitivity.py            # the study's quick size (0.08 s, 3 kHz): minutes
"""

from __future__ import annotations

import argparse
import sys
import time
import tomllib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from workbench import fit as F  # noqa: E402
from workbench.params import with_override  # noqa: E402
from workbench.study import STUDY_DIR, load_study  # noqa: E402

PARAMETERS = ("track.pad_stiffness_N_per_m", "track.ballast_stiffness_N_per_m", "track.subgrade_stiffness_N_per_m",
              "track.sleeper_mass_kg", "rail.web.stiffness_N_per_m2")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiny", action="store_true", help="0.03 s record, modes to 1 kHz")
    ap.add_argument("--points", type=int, default=3, help="values per parameter")
    args = ap.parse_args()
    study = load_study("paper-harmonic", size="quick")
    all_models = F.study_models(study)
    models = {k: all_models[k] for k in ("single", "double")}
    if args.tiny:
        for k, c in models.items():
            for path, v in (("run.duration_s", 0.03), ("rail.cutoff_frequency_Hz", 1000.0),
                            ("excitation.start_m", 1.0), ("rail.end_margin_m", 3.0)):
                c = with_override(c, path, v)
            models[k] = c
    doc = tomllib.loads((STUDY_DIR / "paper-harmonic.toml").read_text())
    ranges = {r["quantity"]: r for r in F.load_ranges().values()}
    claims = [c for c in doc["paper"]["claims"] if "paper" in c and c.get("model") == "double"
              and c.get("baseline") == "single"]
    doc["fit"] = {"parameters": [{"path": p, "lower": ranges[p]["lower"], "upper": ranges[p]["upper"]}
                                 for p in PARAMETERS],
                  "targets": [{"claim": c["claim"]} for c in claims]}
    spec = F.parse_fit_spec(doc, models)
    t0 = time.perf_counter()
    rows = F.sensitivity(spec, models, points=args.points)
    wall = time.perf_counter() - t0
    print(F.sensitivity_markdown(rows))
    n = len(spec.parameters) * args.points * len(spec.model_keys())
    print(f"\n{n} variants ({len(spec.parameters)} parameters x {args.points} points x {len(spec.model_keys())} "
          f"models) in {wall:.1f} s, {'tiny' if args.tiny else 'quick'} size")


if __name__ == "__main__":
    main()
