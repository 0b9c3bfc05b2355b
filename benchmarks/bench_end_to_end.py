"""Benchmark: what a user waits for outside the kernel, measured side by side in one run.

Rows (each the best of REPEATS runs, with the spread max/min - 1 of the repeats):

* process start-up: a fresh interpreter importing the engine, then also initialising Taichi;
* the README example's kernel, first launch in a fresh process: with an empty Taichi offline cache
  (the full compile) and with the cache (Taichi's Python AST transform, whose cost grows with each
  inlined copy of a ti.func, and the machine code from the cached IR), and its AST node count;
* the README's ``railbench simulate`` example end to end (one process, and the default workers),
  with an empty disk cache (workbench.cache: every run a fresh folder) and with the cache holding
  its stability check (the second run of the same model);
* the report of the README example's result file: its figures drawn once each (one Agg raster
  for the PNG file, the HTML image and the PDF page) beside the previous path (a 110-dpi PNG for
  the HTML, then a second draw at 150 dpi encoded as PNG and read back for the PDF), and the whole
  ``write_report`` (HTML + PDF);
* set-up (``runner.prepare``: model, static solve, stability check, kernel arrays) of the seed's
  modal double rail and FE double rail;
* receptance: milliseconds per frequency point per rail model on a 120-bay track (issue 13
  target: <= 5 ms), for the modal and FE single and double rails: the marginal cost from two grid
  sizes (the model's set-up, paid once per model, in the note), each beside the previous path;
  and the semi-analytical reference (161 supports) beside its 3N x 3N support solve;
* CUDA: the modal kernel on the reference problem of bench_modal.py at V = 4096 against the CPU
  at V = 64, where a CUDA device is present (skipped otherwise, and said so);
* the main job, ``railbench paper`` (quick, default workers, a fresh output folder each run): with
  empty railbench and Taichi caches (a fresh clone's first run, install excluded), then with the
  caches that run left (issue 13 target: <= 90 s on 2 cores), its own account of where the time
  went in the note. Last, because it takes minutes; ``--no-main-job`` leaves it out.

    python benchmarks/bench_end_to_end.py            # full
    python benchmarks/bench_end_to_end.py --quick    # fewer repeats and points
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

REPEATS = 3


def timed(fn, repeats: int) -> tuple[float, float]:
    """(best wall time, spread max/min - 1) of ``repeats`` calls of fn()."""
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts), max(ts) / min(ts) - 1.0


def run(cmd: list[str], env: dict | None = None) -> None:
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True,
                   env=None if env is None else {**os.environ, **env})


def railbench() -> list[str]:
    exe = Path(sys.executable).with_name("railbench")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "workbench.cli"]


def row(name: str, best: float, spread: float, unit: str = "s", note: str = "") -> None:
    print(f"{name:<58} {best:10.3f} {unit:<9} spread {100 * spread:5.1f} %  {note}")


FIRST_LAUNCH = """
import os, sys
sys.path.insert(0, {root!r}); sys.path.insert(0, os.path.join({root!r}, "benchmarks"))
import bench_modal as B
from workbench.inputs.config import load_config
from workbench.engine.runtime import init_taichi, import_taichi
b = B.prepare(load_config(os.path.join({root!r}, "data/configs/seed_harmonic_double.toml"))[0])
init_taichi("cpu"); ti = import_taichi()
count = [0]
try:                                  # Taichi's AST builder (private API): count the nodes it builds
    from taichi.lang.ast import ast_transformer_utils as U
    orig = U.Builder.__call__
    def counted(self, ctx, node):
        count[0] += 1
        return orig(self, ctx, node)
    U.Builder.__call__ = counted
except (ImportError, AttributeError):
    count[0] = -1
print(B._warm_up(b, ti, B._taichi_kw(b)), count[0])    # one output interval, the default filter
"""


def report_rows(h5: Path, out_dir: Path, reps: int) -> None:
    """The report rows (module docstring): the figure pipeline on fresh figures each time (built
    outside the clock), the two paths alternating, best of max(reps, 3) each."""
    import io

    from matplotlib.image import imread

    from workbench.report import report as R
    from workbench.report.blocks import HTML_DPI
    from workbench.schema.results import load
    rf = load(h5)

    def figures():
        return [b for s in R.build_sections(rf, None, [], h5.stem, []) for b in s.blocks if isinstance(b, R.Fig)]

    def one_draw(figs):
        for f in figs:
            R.png_bytes(R.render_rgba(f.figure, R.FIG_DPI), R.FIG_DPI)

    def two_draws(figs):                      # the path before 2026-12-25 (report.py and pdf.py)
        for f in figs:
            f.figure.savefig(io.BytesIO(), format="png", dpi=HTML_DPI)
            f.figure.set_layout_engine("none")
            buf = io.BytesIO()
            f.figure.savefig(buf, format="png", dpi=R.FIG_DPI)
            buf.seek(0)
            imread(buf, format="png")
    ts: dict = {one_draw: [], two_draws: []}
    for _ in range(max(reps, 3)):
        for fn in ts:
            figs = figures()
            t = time.perf_counter()
            fn(figs)
            ts[fn].append(time.perf_counter() - t)
    new, old = min(ts[one_draw]), min(ts[two_draws])
    n = len(figures())
    row(f"report figures of the README example ({n}): one draw each", new, max(ts[one_draw]) / new - 1.0,
        note="one raster: PNG file, HTML image, PDF page")
    row("  ... vs the previous two draws (110 and 150 dpi)", old / new, 0.0, "x",
        f"two draws: {old:.3f} s")
    row("report (write_report: HTML + PDF) of the README example", *timed(
        lambda: R.write_report(h5, out_dir, overwrite=True), reps))


def first_launch(taichi_cache: str) -> tuple[float, int]:
    """(seconds, AST nodes) of the README example kernel's first launch (one output interval) in a
    fresh process whose Taichi offline cache is ``taichi_cache``."""
    out = subprocess.run([sys.executable, "-c", FIRST_LAUNCH.format(root=str(ROOT))], capture_output=True,
                         text=True, check=True, env={**os.environ, "TI_OFFLINE_CACHE_FILE_PATH": taichi_cache})
    t, n = out.stdout.split()[-2:]
    return float(t), int(n)


def main_job_rows(warm_runs: int) -> None:
    """The main job's rows (module docstring): one run with empty caches, then warm_runs with them."""
    import re
    with tempfile.TemporaryDirectory() as tmp:
        env = {"RAILBENCH_CACHE_DIR": str(Path(tmp) / "cache"), "TI_OFFLINE_CACHE_FILE_PATH": str(Path(tmp) / "ti")}
        fresh = iter(range(1000))

        def once() -> tuple[float, str]:
            t = time.perf_counter()
            out = subprocess.run(railbench() + ["paper", "--out", str(Path(tmp) / f"out{next(fresh)}"), "--quiet"],
                                 cwd=ROOT, check=True, capture_output=True, text=True, env={**os.environ, **env})
            wall = time.perf_counter() - t
            m = re.search(r"done in .*", out.stdout + out.stderr)          # the job says it on stderr
            return wall, m.group(0) if m else ""
        wall, said = once()
        row("railbench paper (quick), empty railbench and Taichi caches", wall, 0.0, note=said)
        runs = [once() for _ in range(warm_runs)]
        best = min(runs)
        row("railbench paper (quick), warm caches", best[0], max(runs)[0] / best[0] - 1.0,
            note=f"target <= 90 s; {best[1]}")


def cuda_row(quick: bool) -> str:
    """Runs in a child process (one Taichi arch per process): V = 4096 on CUDA, V = 64 on CPU."""
    code = f"""
import sys, time, dataclasses
sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); sys.path.insert(0, {str(ROOT)!r})
from workbench.engine.runtime import cuda_available
if not cuda_available():
    print("SKIP"); raise SystemExit
import bench_modal as B
from workbench.engine.runtime import init_taichi, import_taichi
init_taichi("cuda"); ti = import_taichi()
n = {200 if quick else 1000}
b = B.batch_for(4096, n)
t, first = B.time_taichi(b, ti)
print(4096 * n / t)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    last = (out.stdout.strip().splitlines() or ["FAIL"])[-1]
    return last if out.returncode == 0 else "FAIL " + out.stderr.strip().splitlines()[-1][:120]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-main-job", action="store_true", help="leave out the railbench paper rows (minutes)")
    args = ap.parse_args()
    reps = 2 if args.quick else REPEATS
    import taichi
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.platform()}; python "
          f"{platform.python_version()}, numpy {np.__version__}, taichi {taichi.__version__}; "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print()
    py = sys.executable
    row("start-up: interpreter + import workbench.engine.runner",
        *timed(lambda: run([py, "-c", "import workbench.engine.runner"]), reps))
    row("start-up: ... + Taichi init (cpu)",
        *timed(lambda: run([py, "-c", "from workbench.engine.runtime import init_taichi; init_taichi('cpu')"]), reps))
    with tempfile.TemporaryDirectory() as tmp:          # the kernel's compile, in its own processes
        fresh = iter(range(1000))
        cold_runs = [first_launch(str(Path(tmp) / f"ti{next(fresh)}")) for _ in range(reps)]
        cached_runs = [first_launch(str(Path(tmp) / "ti0")) for _ in range(reps)]
        n_ast = cold_runs[0][1]
        for label, ts in (("empty Taichi cache (cold compile)", cold_runs), ("cached compile", cached_runs)):
            best = min(t for t, _ in ts)
            row(f"kernel first launch, README example, {label}", best, max(t for t, _ in ts) / best - 1.0,
                note=f"Python AST transform of {n_ast} nodes + machine code" if n_ast > 0 else "")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.h5"
        warm = {"RAILBENCH_CACHE_DIR": str(Path(tmp) / "warm")}
        for workers, label in (("1", "one process"), ("0", "default workers")):
            cmd = railbench() + ["simulate", "data/configs/seed_harmonic_double.toml", "--out", str(out),
                                 "--overwrite", "--quiet", "--workers", workers]
            cold = iter(range(1000))
            row(f"README simulate example, {label}, cold cache",
                *timed(lambda: run(cmd, {"RAILBENCH_CACHE_DIR": str(Path(tmp) / f"cold{next(cold)}")}), reps),
                note="target <= 2 s")
            run(cmd, warm)
            row(f"README simulate example, {label}, warm cache", *timed(lambda: run(cmd, warm), reps),
                note="target <= 2 s")
        report_rows(out, Path(tmp) / "report", reps)
    from workbench.analysis.receptance import track_receptance
    from workbench.engine.runner import prepare
    from workbench.inputs.config import load_config
    from workbench.inputs.params import with_override
    single = load_config(ROOT / "data/configs/seed_harmonic_single.toml")[0][0]
    double = load_config(ROOT / "data/configs/seed_harmonic_double.toml")[0][0]
    fe_double = with_override(double, "rail.model", "fe-double-timoshenko")
    os.environ["RAILBENCH_CACHE_DIR"] = "off"           # the set-up rows time the whole set-up
    prepare([single])                                  # imports and first-use caches outside the clock
    for name, cfg in (("modal double", double), ("FE double (spectral, 8 per bay)", fe_double)):
        from workbench.engine.runner import clear_caches
        row(f"set-up (prepare) {name}", *timed(lambda: (clear_caches(), prepare([cfg])), reps),
            note="stability caches cleared and off: the whole set-up")
    n_lo, n_hi = (4, 64) if args.quick else (10, 130)     # enough points that their cost exceeds the set-up's noise
    discrete = with_override(with_override(double, "rail.web.kind", "discrete"), "rail.web.stiffness_N_per_m2", 4.2857e9)
    def per_point(model, cfg, **kw):
        # the two grid sizes alternate, best of max(reps, 3) each: a slow spell hits both alike
        ts = {n_lo: [], n_hi: []}
        for _ in range(max(reps, 3)):
            for n in (n_lo, n_hi):
                ts[n].append(timed(lambda: track_receptance(model, cfg.rail, cfg.track, cfg.vehicle,
                                                            np.geomspace(20.0, 3000.0, n), n_bays=120, **kw), 1)[0])
        t_lo, t_hi = min(ts[n_lo]), min(ts[n_hi])
        spread = max(ts[n_hi]) / t_hi - 1.0
        per = (t_hi - t_lo) / (n_hi - n_lo)
        if per <= 0:                 # set-up noise larger than the points' cost: say so, never a negative rate
            raise RuntimeError(f"receptance {model}: {n_hi} points took no longer than {n_lo} "
                               f"({t_hi:.3f} s against {t_lo:.3f} s); rerun on an idle machine")
        return per, spread, t_lo - n_lo * per

    for name, cfg, model in (("modal single", single, single.rail.model), ("modal double", double, double.rail.model),
                             ("modal double, discrete web", discrete, double.rail.model),
                             ("FE single", single, "fe-timoshenko"), ("FE double", double, "fe-double-timoshenko")):
        per, spread, setup = per_point(model, cfg)
        row(f"receptance {name}, 120 bays, per point ({n_hi} - {n_lo} points)", 1e3 * per, spread, "ms/point",
            f"target <= 5 ms; set-up {setup:.2f} s")
        if model.startswith("modal-"):                 # side by side: the physical sleeper basis (the previous path)
            old, _, _ = per_point(model, cfg, modal_method="blocks")
            row("  ... sleeper rows in the sine basis vs the physical basis", old / per, 0.0, "x",
                f"physical basis: {1e3 * old:.2f} ms/point")
        else:                                          # side by side: the whole system in track order, and pivoted
            for label, kw in (("track-ordered unpivoted LU (the previous path)", dict(fe_method="ordered")),
                              ("pivoted COLAMD LU", dict(dense=True))):
                old, _, _ = per_point(model, cfg, **kw)
                row(f"  ... condensed vs {label}", old / per, 0.0, "x", f"{1e3 * old:.2f} ms/point")
    from threadpoolctl import threadpool_limits
    from workbench.analysis.receptance import reference_receptance
    sec = single.rail.layers[0]
    n_ref = 8 if args.quick else 30
    f_ref = np.geomspace(20.0, 3000.0, n_ref)
    with threadpool_limits(limits=1, user_api="blas"):        # as track_receptance runs it
        t_new, spread = timed(lambda: reference_receptance(sec, single.track, f_ref, 0.0, np.array([0.0])), reps)
        t_old, _ = timed(lambda: reference_receptance(sec, single.track, f_ref, 0.0, np.array([0.0]), reduced=False),
                         reps)
    row(f"receptance reference (Green's functions, 161 supports), per point ({n_ref} points)", 1e3 * t_new / n_ref,
        spread, "ms/point", "one drive point; the study's receptance solves two")
    row("  ... supports eliminated (N x N) vs the 3N x 3N system", t_old / t_new, 0.0, "x",
        f"3N system: {1e3 * t_old / n_ref:.2f} ms/point")
    cu = cuda_row(args.quick)
    if cu == "SKIP":
        print(f"{'CUDA: modal kernel, reference problem, V = 4096':<58} skipped: no CUDA device on this machine")
    else:
        print(f"{'CUDA: modal kernel, reference problem, V = 4096':<58} {cu} variant-steps/s")
    if not args.no_main_job:
        main_job_rows(1 if args.quick else 2)


if __name__ == "__main__":
    main()
