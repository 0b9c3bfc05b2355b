"""Benchmark: the batched Taichi kernel against its NumPy twin, side by side in one process.

Reference problem (issue 2): double Timoshenko modal rail (continuous web), 60 m (100 sleeper
bays of 0.6 m), modes to 3 kHz, every sleeper on a three-layer support, 4 wheels, dt = 4e-6 s (the double rail's limit is 5.9e-6 s since issue 9),
seed harmonic (0.1 m, 0.2 mm) at 300 km/h; V = 1, 8, 64 variants (pad stiffness varied).

Beside the NumPy twin (the oracle) it runs a tuned NumPy baseline (benchmarks/numpy_batched.py:
no loop over variants, folded products as BLAS GEMMs) and today's kernel against the kernel of
BASELINE_COMMIT built from git, each side by side with its force difference.

Prints variant-steps per second for each implementation, their ratio, and the floating-point
rate reached (the folded algorithm's operation count per variant-step, divided by the time) as a
share of this machine's dense matrix-multiply rate (NumPy/BLAS float64 GEMM, measured in the
same run, on one core in a child process with single-threaded BLAS, and on all cores). The Taichi
rows use the default output filter (box average); the first launch (compile + warm-up) is timed
and reported separately; the two implementations' forces are compared after the same steps
(last column); ti.sync() is called before the clock is read, and every figure is the best of
three runs, with the spread of the three (max / min - 1). These rows run on one Taichi thread.
Last rows: V = 64 on spawned worker processes (one Taichi runtime and one thread each) and in one
fresh process with Taichi's default threads (one per core, the variants spread one task each),
both as marginal rates from two run lengths (start-up and compile drop out), against workers=1
on one thread measured the same way, the three timed in turn round after round (a ratio above the
core count is flagged as noise, not counted as met). The output filter and the static correction
rows also time their pairs in turn.

    python benchmarks/bench_modal.py            # full
    python benchmarks/bench_modal.py --quick    # fewer steps
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from numpy_batched import run_batched  # noqa: E402
from numpy_twin import run_twin  # noqa: E402

from workbench.inputs.config import load_config_text  # noqa: E402
from workbench.inputs.params import with_override  # noqa: E402
from workbench.engine.modal_rails import run_arrays  # noqa: E402
from workbench.engine.runner import make_arrays, prepare, run_batch  # noqa: E402
from workbench.engine.runtime import import_taichi, init_taichi  # noqa: E402

CONFIG = """
[run]
speed_km_per_h = 300.0
duration_s = 0.3
time_step_s = 4e-6
output_rate_Hz = 10000.0
[vehicle]
file = "data/vehicle/seed_table1.toml"
[track]
file = "data/track/zhai_ballasted.toml"
[rail]
file = "data/rail/seed_table2_double.toml"
length_m = 60.0
end_margin_m = 5.0
cutoff_frequency_Hz = 3000.0
[contact]
tread = "worn"
[excitation]
kind = "harmonic"
wavelength_m = 0.1
depth_m = 0.2e-3
start_m = 0.2
n_periods = 20
"""


def batch_for(V: int, n_steps: int, model: str = ""):
    base, _ = load_config_text(CONFIG if not model else
                               CONFIG.replace("time_step_s = 4e-6", "time_step_s = 0.0") + "")
    if model:
        base = [with_override(base[0], "rail.model", model)]
    variants = [dataclasses.replace(with_override(base[0], "track.pad_stiffness_N_per_m", 6e7 * (0.8 + 0.4 * i / max(V - 1, 1))),
                                    label=f"v{i}") for i in range(V)]
    b = prepare(variants)
    b.n_steps = n_steps
    b.decim = 10
    b.arrays = make_arrays(b)
    return b


def batch_of_length(V: int, n_steps: int, length_m: float):
    """The reference batch on a rail of ``length_m`` (same cutoff, so the mode count grows with L)."""
    base, _ = load_config_text(CONFIG.replace("length_m = 60.0", f"length_m = {length_m}"))
    variants = [dataclasses.replace(base[0], label=f"v{i}") for i in range(V)]
    b = prepare(variants)
    b.n_steps = n_steps
    b.decim = 10
    b.arrays = make_arrays(b)
    return b


def flops_per_variant_step(b) -> float:
    """Operation count of the folded algorithm with the full sleeper table (the kernel of
    BASELINE_COMMIT): sleeper products 6 Ns^2 (displacement and velocity at the sleepers, load
    projection), wheel sine recurrences and modal updates ~116 NM, supports and predictor ~46 Ns,
    vehicle 400. Kept as the unit of the "% of GEMM" column so that it measures speed in the
    same units as before issue 13; today's kernel does half the sleeper products (the table's
    mirror symmetry), so the flop rate it actually executes is lower than the column says."""
    ns, nm = b.geom.n_sleepers, b.geom.n_modes
    return 6 * ns * ns + 116 * nm + 46 * ns + 400


def gemm_rate(n: int = 2000, reps: int = 5) -> float:
    """float64 GEMM rate of this process's BLAS (all its threads), best of ``reps``."""
    a = np.random.default_rng(0).standard_normal((n, n))
    a @ a
    best = np.inf
    for _ in range(reps):
        t = time.perf_counter()
        a @ a
        best = min(best, time.perf_counter() - t)
    return 2 * n**3 / best


def gemm_rate_one_core() -> float:
    """The same on one core: a child process with every BLAS pool limited to one thread."""
    import subprocess
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    code = (f"import sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); import bench_modal as b; "
            "print(b.gemm_rate())")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def agreement(b, n_steps: int) -> float:
    """Largest relative difference between the Taichi kernel and the NumPy twin after the same
    n_steps on the same batch (wheel-rail forces, instantaneous samples), relative to the largest
    force: the two implementations are compared, not only timed."""
    kw = dict(n_layers=b.models[0].n_layers, web=b.web, n_steps=n_steps, decim=b.decim, dt=b.dt_s, psi=0.5,
              phi=0.5, L=b.geom.length_m, dx=b.tables.dx_m, chunk=n_steps)
    a_ti = {k: np.array(v, copy=True) for k, v in b.arrays.items()}
    run_arrays(a_ti, **kw)
    a_np = run_twin(b.arrays, b.models[0].n_layers, b.web, n_steps, b.decim, b.dt_s, 0.5, 0.5, b.geom.length_m,
                    b.tables.dx_m, b.geom.sleeper_x_m)
    n_out = n_steps // b.decim + 1
    f_ti, f_np = a_ti["o_force"][:, :n_out], a_np["o_force"][:, :n_out]
    return float(np.max(np.abs(f_ti - f_np)) / np.max(np.abs(f_np)))


BASELINE_COMMIT = "eef0cdb"   # the modal kernel as landed before issue 13's kernel work (this repository's history)


def baseline_kernels(b):
    """The modal kernel at BASELINE_COMMIT for batch ``b``'s layout, built from the files git
    holds for that commit (copied into a temporary package ``kernels_baseline``, since Taichi reads
    kernel source from real files), as one advance callable for today's time loop
    (:func:`one_kernel`); None without the repository's history."""
    import importlib
    import subprocess
    import tempfile
    try:
        names = subprocess.run(["git", "-C", str(ROOT), "ls-tree", "--name-only", BASELINE_COMMIT, "kernels/"],
                               capture_output=True, text=True, check=True).stdout.split()
        pkg = Path(tempfile.mkdtemp(prefix="railbench-bench-")) / "kernels_baseline"
        pkg.mkdir()
        for name in names:
            text = subprocess.run(["git", "-C", str(ROOT), "show", f"{BASELINE_COMMIT}:{name}"],
                                  capture_output=True, text=True, check=True).stdout
            (pkg / Path(name).name).write_text(text)
    except (OSError, subprocess.CalledProcessError):
        return None
    sys.path.insert(0, str(pkg.parent))
    mod = importlib.import_module("kernels_baseline.modal_vtcd")
    return one_kernel(*mod.build_kernels(mod.KernelSettings(n_layers=b.models[0].n_layers, web=b.web,
                                                            static_correction=any(m.aug is not None for m in b.models))))


def one_kernel(start, advance):
    """The baseline's separate start kernel behind today's convention (workbench.engine.timeloop:
    the advance launch from n0 = -1 is the start): same signature as its advance kernel."""
    import functools
    import inspect
    names = list(inspect.signature(advance).parameters)
    start_names = list(inspect.signature(start).parameters)

    @functools.wraps(advance)
    def launch(*args):
        if args[0] != -1:
            return advance(*args)
        values = dict(zip(names, args))
        values["w0"] = 1.0 / values["decim"] if values["out_mean"] else 1.0
        return start(*[values[n] for n in start_names])
    return launch


def baseline_arrays(b) -> dict:
    """The batch's arrays plus what the baseline kernel reads under other names (the full sleeper
    table and its transpose) and in its own layout (the static-correction tables with the bay's
    table points innermost); the larger work arrays of today's layout hold the old ones."""
    return {**{k: np.array(v, copy=True) for k, v in b.arrays.items()},
            "atab": np.ascontiguousarray(np.swapaxes(b.arrays["atab"], 2, 3)),
            "sl_sin": np.ascontiguousarray(b.geom.sleeper_sin), "sl_sin_t": np.ascontiguousarray(b.geom.sleeper_sin.T)}


def time_baseline(b, ti, kernels) -> tuple[float, float, float]:
    """(best run time of today's kernel, best run time of the baseline kernel, their largest force
    difference after the same steps relative to the largest force), default output filter, the two
    timed in turn (today, baseline, today, ...) for 2 REPEATS rounds: their ratio is then not the
    drift of a shared machine between two blocks of repeats. The baseline's spread goes to SPREAD."""
    from workbench.engine.timeloop import time_loop
    scalars = {"L": b.geom.length_m, "dx": b.tables.dx_m}
    args = (scalars, b.n_steps, b.decim, b.dt_s, 0.5, 0.5, b.n_steps)
    arrays0 = baseline_arrays(b)
    time_loop(kernels, baseline_arrays(b), scalars, b.decim, b.decim, b.dt_s, 0.5, 0.5, b.decim,
              output_mean=True)                                    # compile + warm-up, not timed
    kw = _taichi_kw(b)
    _warm_up(b, ti, kw)
    t_new, t_old = [], []
    for _ in range(2 * REPEATS):
        t_new.append(_timed_once(lambda arrays: run_arrays(arrays, **kw), b.arrays, ti))
        t_old.append(_timed_once(lambda arrays: time_loop(kernels, arrays, *args, output_mean=True), arrays0, ti))
    SPREAD.append(max(t_old) / min(t_old) - 1.0)
    old = time_loop(kernels, baseline_arrays(b), *args, output_mean=True)
    new = run_arrays({k: np.array(v, copy=True) for k, v in b.arrays.items()}, **kw)
    return min(t_new), min(t_old), float(np.max(np.abs(new["o_force"] - old["o_force"])) / np.max(np.abs(old["o_force"])))


REPEATS = 3   # best of REPEATS for every timing: this machine shares its cores (run-to-run spread ~2x)


def _taichi_kw(b, output_mean: bool = True) -> dict:
    return dict(n_layers=b.models[0].n_layers, web=b.web, n_steps=b.n_steps, decim=b.decim, dt=b.dt_s, psi=0.5,
                phi=0.5, L=b.geom.length_m, dx=b.tables.dx_m, chunk=b.n_steps, output_mean=output_mean)


def _warm_up(b, ti, kw: dict) -> float:
    """Compile + warm-up of a one-output-interval launch: its wall time."""
    warm = {k: np.array(v, copy=True) for k, v in b.arrays.items()}
    ti.sync()
    t0 = time.perf_counter()
    run_arrays(warm, **{**kw, "n_steps": b.decim, "chunk": b.decim})
    ti.sync()
    return time.perf_counter() - t0


def time_taichi(b, ti, output_mean: bool = True) -> tuple[float, float]:
    """(best run time, first-launch time = compile + warm-up of a one-output-interval launch).
    ``output_mean`` True: the default output filter (box average), as users run it."""
    kw = _taichi_kw(b, output_mean)
    first = _warm_up(b, ti, kw)
    return best_time(lambda arrays: run_arrays(arrays, **kw), b.arrays, ti), first


def time_taichi_interleaved(batches: list, ti, rounds: int) -> list[float]:
    """Best run time of each batch, the batches timed in turn (A B C A B C ...) for ``rounds``
    rounds: a ratio between them is then not the drift of a shared machine between two blocks of
    repeats. Each batch's spread goes to SPREAD."""
    kws = [_taichi_kw(b) for b in batches]
    for b, kw in zip(batches, kws):
        _warm_up(b, ti, kw)
    return best_times_in_turn([(lambda arrays, kw=kw: run_arrays(arrays, **kw), b.arrays)
                               for b, kw in zip(batches, kws)], ti, rounds)


def best_times_in_turn(calls: list, ti, rounds: int) -> list[float]:
    """Best wall time of each (fn, arrays0) of ``calls``, fn run on a fresh copy of arrays0, the
    calls timed in turn (A B C A B C ...) for ``rounds`` rounds: a ratio between them is not the
    drift of a shared machine between two blocks of repeats. Each call's spread goes to SPREAD."""
    ts = [[] for _ in calls]
    for _ in range(rounds):
        for i, (fn, arrays0) in enumerate(calls):
            ts[i].append(_timed_once(fn, arrays0, ti))
    for t in ts:
        SPREAD.append(max(t) / min(t) - 1.0)
    return [min(t) for t in ts]


SPREAD: list[float] = []    # max/min - 1 of the repeats of every timing, in the order taken


def best_time(fn, arrays0: dict, ti) -> float:
    """Best of REPEATS wall times of fn(fresh copy of arrays0), ti.sync() on both sides; the
    repeats' spread (max / min - 1) is appended to SPREAD."""
    ts = [_timed_once(fn, arrays0, ti) for _ in range(REPEATS)]
    SPREAD.append(max(ts) / min(ts) - 1.0)
    return min(ts)


def _timed_once(fn, arrays0: dict, ti) -> float:
    """Wall time of fn(fresh copy of arrays0), ti.sync() on both sides."""
    arrays = {k: np.array(v, copy=True) for k, v in arrays0.items()}
    ti.sync()
    t = time.perf_counter()
    fn(arrays)
    ti.sync()
    return time.perf_counter() - t


def time_batched(b, bt, ti) -> tuple[float, float, float]:
    """(best run time of the tuned NumPy baseline on batch b, its largest force difference to the
    Taichi kernel after the same steps relative to the largest force, the Taichi kernel's run time
    with the same instantaneous samples on batch bt: the same variants over more steps, so that
    its launch overhead is not what is timed). NumPy runs with one BLAS thread (the Taichi rows
    are one thread too): the ratio compares implementations, not thread counts."""
    from threadpoolctl import threadpool_limits
    kw = dict(n_layers=b.models[0].n_layers, web=b.web, n_steps=b.n_steps, decim=b.decim, dt=b.dt_s, psi=0.5,
              phi=0.5, L=b.geom.length_m, dx=b.tables.dx_m)
    best = np.inf
    with threadpool_limits(1):
        for _ in range(REPEATS):
            t = time.perf_counter()
            out = run_batched(b.arrays, **kw)
            best = min(best, time.perf_counter() - t)
    kw_t = dict(kw, n_steps=bt.n_steps)
    t_ti = best_time(lambda arrays: run_arrays(arrays, **kw_t, chunk=bt.n_steps, output_mean=False), bt.arrays, ti)
    ref = run_arrays({k: np.array(v, copy=True) for k, v in b.arrays.items()}, **kw, chunk=b.n_steps)
    return best, float(np.max(np.abs(out["o_force"] - ref["o_force"])) / np.max(np.abs(ref["o_force"]))), t_ti


def time_twin(b) -> float:
    best = np.inf
    for _ in range(REPEATS):
        t = time.perf_counter()
        run_twin(b.arrays, b.models[0].n_layers, b.web, b.n_steps, b.decim, b.dt_s, 0.5, 0.5, b.geom.length_m,
                 b.tables.dx_m, b.geom.sleeper_x_m)
        best = min(best, time.perf_counter() - t)
    return best


THREADED = """
import sys, time, dataclasses
sys.path.insert(0, {bench!r}); sys.path.insert(0, {root!r})
import bench_modal as B
from workbench.engine.runtime import init_taichi
from workbench.engine.runner import make_arrays, run_batch
init_taichi("cpu")                      # Taichi's default: one thread per core
b = B.batch_for({V}, {n_max})
def timed(n):
    bw = dataclasses.replace(b, n_steps=n)
    bw.arrays = make_arrays(bw)
    t = time.perf_counter()
    run_batch(bw, workers=1)
    return time.perf_counter() - t
timed(10)                               # compile and warm up
print("ready", flush=True)
for line in sys.stdin:                  # one run length per line: its wall time back
    print(timed(int(line)), flush=True)
"""


class ThreadedRunner:
    """A fresh process whose Taichi runtime has its default threads (one per core), kept open and
    asked for one run_batch(workers=1) of V variants at a time (``time(n_steps)``: its wall
    time), so that its runs can be timed in turn with this process's."""

    def __init__(self, V: int, n_max: int):
        import subprocess
        code = THREADED.format(bench=str(ROOT / "benchmarks"), root=str(ROOT), V=V, n_max=n_max)
        self.proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True)
        while self.proc.stdout.readline().strip() != "ready":
            if self.proc.poll() is not None:
                raise RuntimeError("the threaded benchmark process ended before it was ready")

    def time(self, n_steps: int) -> float:
        self.proc.stdin.write(f"{n_steps}\n")
        self.proc.stdin.flush()
        return float(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def scaling_rates(bt, V: int, lengths: tuple[int, int], workers: int) -> dict:
    """Marginal variant-steps/s and fixed cost per run (s) of three ways to run the same V
    variants: ``workers`` spawned worker processes (one thread each), run_batch(workers=1) in this
    process (one thread) and in a fresh process with Taichi's default threads (ThreadedRunner).
    Marginal rates from two run lengths, so that process start-up, Taichi init and the cached
    compile drop out; the three are timed in turn, round after round (best of REPEATS each), so
    that a ratio between them is not the drift of a shared machine between blocks."""
    thr = ThreadedRunner(V, max(lengths))
    ways = {"workers": None, "one": None, "threads": None}
    times = {(w, n): np.inf for w in ways for n in lengths}
    try:
        for _ in range(REPEATS):
            for n in lengths:
                for w in ways:
                    if w == "threads":
                        t = thr.time(n)
                    else:
                        bw = dataclasses.replace(bt, n_steps=n)
                        bw.arrays = make_arrays(bw)
                        t0 = time.perf_counter()
                        run_batch(bw, workers=workers if w == "workers" else 1)
                        t = time.perf_counter() - t0
                    times[w, n] = min(times[w, n], t)
    finally:
        thr.close()
    n1, n2 = sorted(lengths)
    out = {}
    for w in ways:
        rate = V * (n2 - n1) / (times[w, n2] - times[w, n1])
        out[w] = (rate, times[w, n1] - V * n1 / rate)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    scale = 0.25 if args.quick else 1.0
    init_taichi("cpu", threads=1)          # the per-core rows; all cores: ThreadedRunner, a child process
    ti = import_taichi()
    gemm = gemm_rate()
    gemm1 = gemm_rate_one_core()
    rows, firsts, agree, base = [], [], [], []
    bt_steps, bl_spread, kernels0, tuned = {}, {}, None, []
    for V, n_ti, n_np in ((1, 4000, 300), (8, 2000, 200), (64, 600, 60)):
        n_ti, n_np = max(20, int(n_ti * scale)), max(10, int(n_np * scale))
        bt = batch_for(V, n_ti)
        fl = flops_per_variant_step(bt)
        bn = dataclasses.replace(bt, n_steps=n_np)
        bn.arrays = {k: np.array(v, copy=True) for k, v in bt.arrays.items()}
        t_ti, first = time_taichi(bt, ti)
        spread_ti = SPREAD[-1]
        kernels0 = baseline_kernels(bt) if V == 1 else kernels0
        base.append(None if kernels0 is None else time_baseline(bt, ti, kernels0))
        bt_steps[f"V={V}"] = n_ti
        bl_spread[f"V={V}"] = SPREAD[-1] if kernels0 is not None else 0.0
        t_np = time_twin(bn)
        tuned.append((V, n_np, n_ti, *time_batched(bn, bt, ti)))
        r_ti, r_np = V * n_ti / t_ti, V * n_np / t_np
        rows.append((f"V={V}", r_ti, r_np, r_ti / r_np, r_ti * fl / gemm1, r_np * fl / gemm1, spread_ti))
        firsts.append(first)
        agree.append(agreement(bn, min(n_np, 60)))
    # V = 64 over worker processes (one thread each): marginal rate from two run lengths, so that
    # process start-up, Taichi init and the cached compile (paid once per run) drop out
    # and the same measurement with workers=1 (run_batch in this process), so that the ratio compares like with like
    V = 64
    workers = os.cpu_count() or 1

    # full lengths in both modes: the workers' fixed cost (spawn, init, cached compile: ~2 s, +-0.5 s
    # between runs) must be small against the stepping the two lengths differ by (at the quick
    # mode's 250 / 2500 steps that was ~0.7 s, and two workers read 3.8-4.2x one thread)
    sc = scaling_rates(bt, V, (1000, 10000), workers)
    (r_w, overhead), (r_w1, overhead1), (r_thr, overhead_thr) = sc["workers"], sc["one"], sc["threads"]
    # FE double rail on the same track (automatic step: its stability limit is lower)
    bf = batch_for(8, max(40, int(1000 * scale)), model="fe-double-timoshenko")
    from workbench.engine.fe_rails import run_arrays as run_arrays_fe
    kw_fe = dict(n_layers=2, n_nodes=bf.models[0].n_nodes, n_steps=bf.n_steps, decim=bf.decim, dt=bf.dt_s,
                 psi=0.5, phi=0.5, dx=bf.tables.dx_m, chunk=bf.n_steps)
    warm = {k: np.array(v, copy=True) for k, v in bf.arrays.items()}
    run_arrays_fe(warm, **{**kw_fe, "n_steps": bf.decim, "chunk": bf.decim})
    r_fe = 8 * bf.n_steps / best_time(lambda arrays: run_arrays_fe(arrays, **kw_fe), bf.arrays, ti)
    r_mod8 = rows[1][1]
    # output anti-alias filter (box average: outputs accumulated every step) vs instantaneous
    # samples every decim steps, modal double rail, V = 8
    b8 = batch_for(8, max(20, int(2000 * scale)))
    kw8 = dict(n_layers=b8.models[0].n_layers, web=b8.web, n_steps=b8.n_steps, decim=b8.decim, dt=b8.dt_s,
               psi=0.5, phi=0.5, L=b8.geom.length_m, dx=b8.tables.dx_m, chunk=b8.n_steps)
    # and the static correction of the truncated modes (issue 9) on vs compiled out, same batch:
    # the four timed in turn (2 REPEATS rounds), each kernel compiled and warmed up first
    kw_c = dict(kw8, chunk=b8.n_steps)
    variants8 = [dict(output_mean=False), dict(output_mean=True),
                 dict(output_mean=True, static_correction=True), dict(output_mean=True, static_correction=False)]
    for extra in variants8:
        warm = {k: np.array(v, copy=True) for k, v in b8.arrays.items()}
        run_arrays(warm, **{**kw_c, "n_steps": b8.decim, "chunk": b8.decim, **extra})
    t_sample, t_mean, t_on, t_off = best_times_in_turn(
        [(lambda arrays, extra=extra: run_arrays(arrays, **kw_c, **extra), b8.arrays) for extra in variants8],
        ti, 2 * REPEATS)
    # cost per variant-step against rail length (issue 13 target: 240 m <= 4.5x the 60 m cost)
    lengths = {}
    bls = [batch_of_length(8, max(20, int(400 * scale)), Lm) for Lm in (60.0, 120.0, 240.0)]
    for Lm, bl, t in zip((60.0, 120.0, 240.0), bls, time_taichi_interleaved(bls, ti, 2 * REPEATS)):
        lengths[Lm] = (t / (8 * bl.n_steps), bl.geom.n_sleepers, bl.geom.n_modes)
    geom = bt.geom
    print(f"reference problem: double Timoshenko modal rail, L = {geom.length_m:.0f} m, {geom.n_sleepers} sleepers, "
          f"{geom.n_modes} modes per layer, dt = {bt.dt_s:g} s, 4 wheels")
    print(f"operation count {fl:,.0f} flop per variant-step; float64 GEMM here (numpy/BLAS, best of 5): "
          f"{gemm1 / 1e9:.1f} GFLOP/s on one core, {gemm / 1e9:.1f} GFLOP/s on all {os.cpu_count()} cores")
    print("Taichi rows: one thread, the default output filter (box average); NumPy rows: the NumPy twin, the "
          "oracle (instantaneous samples; the tuned baseline is the next table); % of one core's GEMM rate")
    print()
    print(f"{'batch':<8} {'taichi vs/s':>12} {'spread':>7} {'numpy vs/s':>12} {'ratio':>7} {'taichi %GEMM1':>14} "
          f"{'numpy %GEMM1':>13} {'compile+warm-up s':>18} {'max |diff| / max|P|':>20}")
    for (name, a, b_, r, fa, fb, sp), first, d in zip(rows, firsts, agree):
        print(f"{name:<8} {a:12.0f} {100 * sp:6.1f}% {b_:12.0f} {r:7.1f} {100 * fa:13.1f}% {100 * fb:12.1f}% "
              f"{first:18.2f} {d:20.1e}")
    print()
    print("tuned NumPy baseline (benchmarks/numpy_batched.py: batched over variants, folded products as BLAS "
          "GEMMs, one thread) against the Taichi kernel with the same instantaneous samples:")
    print(f"{'batch':<8} {'numpy tuned vs/s':>17} {'numpy twin vs/s':>16} {'taichi vs/s':>12} {'taichi/tuned':>13} "
          f"{'max |diff| / max|P|':>20}")
    for (V, n_np, n_t, t_b, d_b, t_t), (_, _, r_np, *_rest) in zip(tuned, rows):
        r_b, r_t = V * n_np / t_b, V * n_t / t_t
        print(f"{'V=' + str(V):<8} {r_b:17.0f} {r_np:16.0f} {r_t:12.0f} {r_t / r_b:13.2f} {d_b:20.1e}")
    print()
    print(f"today's kernel against the kernel of commit {BASELINE_COMMIT} (before issue 13's kernel work), same batch, "
          f"same process, default output filter, timed in turn ({2 * REPEATS} rounds, best of each):")
    print(f"{'batch':<8} {'today vs/s':>12} {'baseline vs/s':>14} {'spread':>7} {'speed-up':>9} {'max |diff| / max|P|':>20}")
    for (name, a, *_), bl in zip(rows, base):
        if bl is None:
            print(f"{name:<8} {a:12.0f}   baseline skipped: no git history of commit {BASELINE_COMMIT}")
            continue
        n_v = int(name.split("=")[1])
        r_new, r0 = n_v * bt_steps[name] / bl[0], n_v * bt_steps[name] / bl[1]
        print(f"{name:<8} {r_new:12.0f} {r0:14.0f} {100 * bl_spread[name]:6.1f}% {r_new / r0:9.2f} {bl[2]:20.1e}")
    print(f"{'V=64':<8} {r_w:12.0f} {'':>12} {r_w / rows[-1][2]:7.1f}   taichi on {workers} spawned worker processes, "
          f"ratio vs numpy V=64")
    print(f"{'V=64':<8} {r_w1:12.0f} {'':>12} {r_w / r_w1:7.2f}   {workers} workers vs workers=1 (run_batch in this process), same method "
          f"(marginal rates from two run lengths; fixed start-up cost {overhead:.1f} s and {overhead1:.1f} s per run)")
    print(f"{'V=64':<8} {r_thr:12.0f} {'':>12} {r_thr / r_w1:7.2f}   one process, Taichi threads = {workers} cores, vs "
          f"workers=1 on one thread, same method (the default in-process run: one task per variant; fixed cost "
          f"{overhead_thr:.1f} s per run)")
    print(f"{'':<8} {'':>12} {'':>12} {'':>7}   the three timed in turn, round after round (best of {REPEATS}); a ratio "
          f"above {workers} ({workers} cores) means a busy spell slowed the one-thread runs: no evidence either way")
    print(f"{'':<8} {'':>12} {'':>12} {r_w / rows[-1][1]:7.2f}   {workers} workers vs the in-process runtime above "
          f"(one thread; a different measurement: read the line above for the scaling)")
    print()
    n_fe = bf.models[0].n_dof
    print(f"FE double rail ({bf.variants[0].rail.fe_element}, {bf.variants[0].rail.elements_per_bay} intervals per bay, "
          f"{n_fe} DOFs, lumped mass, automatic "
          f"dt = {bf.dt_s:g} s) vs modal double rail (dt = {bt.dt_s:g} s), V = 8, Taichi:")
    print(f"  FE {r_fe:10.0f} vs/s   modal {r_mod8:10.0f} vs/s   step-rate ratio modal/FE {r_mod8 / r_fe:5.2f}   "
          f"simulated-time ratio {r_mod8 * bt.dt_s / (r_fe * bf.dt_s):5.2f}")
    print()
    print(f"output filter, modal double rail, V = 8, decimation {b8.decim}: instantaneous samples "
          f"{8 * b8.n_steps / t_sample:10.0f} vs/s, box average {8 * b8.n_steps / t_mean:10.0f} vs/s, "
          f"cost of the filter {100 * (t_mean / t_sample - 1):+.0f} % (timed in turn, best of {2 * REPEATS} rounds)")
    c60 = lengths[60.0][0]
    print("cost per variant-step against rail length, modal double rail, V = 8: " + ", ".join(
        f"{Lm:.0f} m ({ns} sleepers, {nm} modes) {1e6 * c:.1f} us = {c / c60:.2f}x" for Lm, (c, ns, nm) in lengths.items())
        + f" (timed in turn, best of {2 * REPEATS} rounds; target: 240 m <= 4.5x)")
    print(f"static correction, modal double rail, V = 8: on {8 * b8.n_steps / t_on:10.0f} vs/s, compiled out "
          f"{8 * b8.n_steps / t_off:10.0f} vs/s, cost per step {100 * (t_on / t_off - 1):+.0f} % "
          f"(timed in turn with the filter rows, best of {2 * REPEATS} rounds)")
    # the kernel's rate at V = 64: the best of its two timings in this run, the block of repeats and the
    # rounds in turn with the eef0cdb kernel (same kernel, same batch; a shared machine only ever slows a
    # run down, so the faster reading is the kernel's and the slower one a busy spell's)
    r64 = rows[-1][1]
    if base[-1] is not None:
        r64 = max(r64, 64 * bt_steps["V=64"] / base[-1][0])
    g64 = r64 * rows[-1][4] / rows[-1][1]
    c240 = lengths[240.0][0] / c60
    print()
    print("issue 13 targets, as read in this run:")
    for what, value, target, met in (
            ("kernel per core, V = 64, default output filter, best timing", f"{r64:,.0f} vs/s",
             ">= 230,000 vs/s",
             r64 >= 230e3),
            ("share of one core's GEMM rate (same operation count)", f"{100 * g64:.1f} %", ">= 25 %", g64 >= 0.25),
            ("cost per variant-step, 240 m / 60 m", f"{c240:.2f}x", "<= 4.5x", c240 <= 4.5),
            (f"{workers} worker processes / workers=1, V = 64", f"{r_w / r_w1:.2f}x", ">= 1.8x",
             scaling_verdict(r_w / r_w1, workers)),
            (f"Taichi threads on {workers} cores / one thread, V = 64", f"{r_thr / r_w1:.2f}x", ">= 1.8x",
             scaling_verdict(r_thr / r_w1, workers))):
        verdict = met if isinstance(met, str) else ("met" if met else "NOT met")
        print(f"  {what:<58} {value:>16}  target {target:<16} {verdict}")


def scaling_verdict(ratio: float, cores: int) -> str:
    """'met' (>= 1.8x), 'NOT met', or, above the core count (+10 %), 'not shown (above the core
    count: noise)': a speed-up beyond the cores is a slowed one-core reading, not evidence."""
    if ratio > 1.1 * cores:
        return "not shown (above the core count: noise)"
    return "met" if ratio >= 1.8 else "NOT met"


if __name__ == "__main__":
    main()
