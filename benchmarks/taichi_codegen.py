"""What Taichi makes of the modal kernel's two loop shapes on this machine (issue 13): the
numbers behind docs/performance.md's "Why the kernel is not 4x faster".

1. A Zhai-predictor loop (4 loads, 3 stores, ~10 flops per element) over a [V, 4, C, K]
   ndarray, over a flat [V, 4 C K] view, and with explicit variant lanes (elements that are
   vectors of W variants), in ns per variant-element; NumPy's whole-array update beside them.
2. The sleeper product pair (displacement and velocity, N_s = 100) with the full table and with
   the mirror-symmetric half table of kernels.modal_rail, in us per variant.

One thread, V = 8, best of 5 runs of every row, all in this one process.

    python benchmarks/taichi_codegen.py
"""

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from workbench.engine.runtime import import_taichi, init_taichi  # noqa: E402

init_taichi("cpu")
ti = import_taichi()

V, C, K, NS, STEPS = 8, 4, 202, 100, 2000
DT, PSI, PHI = 1e-5, 0.5, 0.5


def best(fn, reps: int = 5) -> float:
    fn()
    out = np.inf
    for _ in range(reps):
        ti.sync()
        t = time.perf_counter()
        fn()
        ti.sync()
        out = min(out, time.perf_counter() - t)
    return out


@ti.kernel
def predictor_flat(n: ti.i32, a: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    for v in range(a.shape[0]):
        m = a.shape[1] // 4
        for _ in range(n):
            for k in range(m):
                acc, acc_prev, vel = a[v, 2 * m + k], a[v, 3 * m + k], a[v, m + k]
                a[v, k] += vel * DT + (0.5 + PSI) * DT * DT * acc - PSI * DT * DT * acc_prev
                a[v, m + k] = vel + (1.0 + PHI) * DT * acc - PHI * DT * acc_prev
                a[v, 3 * m + k] = acc


def predictor_kernel(W: int | None):
    """The predictor over a [V, 4, C, K] ndarray of scalars (W None) or of W-variant lanes."""
    vec = ti.f64 if W is None else ti.types.vector(W, ti.f64)

    @ti.kernel
    def predictor_lanes(n: ti.i32, a: ti.types.ndarray(dtype=vec, ndim=4)):
        for v in range(a.shape[0]):
            for _ in range(n):
                for c in range(a.shape[2]):
                    for k in range(a.shape[3]):
                        acc, acc_prev, vel = a[v, 2, c, k], a[v, 3, c, k], a[v, 1, c, k]
                        a[v, 0, c, k] += vel * DT + (0.5 + PSI) * DT * DT * acc - PSI * DT * DT * acc_prev
                        a[v, 1, c, k] = vel + (1.0 + PHI) * DT * acc - PHI * DT * acc_prev
                        a[v, 3, c, k] = acc
    return predictor_lanes


@ti.kernel
def products_full(n: ti.i32, S: ti.types.ndarray(dtype=ti.f64, ndim=2), g: ti.types.ndarray(dtype=ti.f64, ndim=3)):
    for v in range(g.shape[0]):
        for _ in range(n):
            for i in range(NS):
                d = 0.0
                w = 0.0
                for c in range(NS):
                    d += S[i, c] * g[v, 0, c]
                    w += S[i, c] * g[v, 1, c]
                g[v, 2, i] = d
                g[v, 3, i] = w


@ti.kernel
def products_half(n: ti.i32, H: ti.types.ndarray(dtype=ti.f64, ndim=2), g: ti.types.ndarray(dtype=ti.f64, ndim=3)):
    # H [NS/2, NS]: first rows, even columns then odd; g rows 0, 1 already in that column order
    for v in range(g.shape[0]):
        for _ in range(n):
            for i in range(NS // 2):
                ed, ev, od, ov = 0.0, 0.0, 0.0, 0.0
                for m in range(NS // 2):
                    ed += H[i, m] * g[v, 0, m]
                    ev += H[i, m] * g[v, 1, m]
                for m in range(NS // 2, NS):
                    od += H[i, m] * g[v, 0, m]
                    ov += H[i, m] * g[v, 1, m]
                g[v, 2, i], g[v, 2, NS - 1 - i] = ed + od, ed - od
                g[v, 3, i], g[v, 3, NS - 1 - i] = ev + ov, ev - ov


def main() -> None:
    rng = np.random.default_rng(0)
    per = V * C * K * STEPS
    rows = []
    a4 = rng.standard_normal((V, 4, C, K)) * 1e-3
    plain = predictor_kernel(None)
    rows.append(("predictor, [V, 4, C, K] ndarray", best(lambda: plain(STEPS, a4)) / per * 1e9))
    flat = a4.reshape(V, -1)
    rows.append(("predictor, flat [V, 4 C K] view", best(lambda: predictor_flat(STEPS, flat)) / per * 1e9))
    for W in (4, 8):
        k = predictor_kernel(W)
        al = np.ascontiguousarray(np.moveaxis(a4.reshape(V // W, W, 4, C, K), 1, -1))
        rows.append((f"predictor, variant lanes W = {W}", best(lambda: k(STEPS, al)) / per * 1e9))

    def numpy_step(a=a4.copy(), n=STEPS // 20):
        for _ in range(n):
            acc, acc_prev = a[:, 2], a[:, 3]
            a[:, 0] += a[:, 1] * DT + (0.5 + PSI) * DT * DT * acc - PSI * DT * DT * acc_prev
            a[:, 1] += (1.0 + PHI) * DT * acc - PHI * DT * acc_prev
            a[:, 3] = acc
    rows.append(("predictor, NumPy whole-array update", best(numpy_step) / (per / 20) * 1e9))
    print(f"Taichi code generation on this machine ({os.cpu_count()} cores, one thread), V = {V}:")
    print(f"{'loop':<42} {'ns per variant-element':>24}")
    for name, ns in rows:
        print(f"{name:<42} {ns:24.2f}")
    S = np.sin(np.pi * np.outer(np.arange(NS) + 0.5, np.arange(1, NS + 1)) / NS)
    H = np.ascontiguousarray(np.concatenate([S[:NS // 2, 0::2], S[:NS // 2, 1::2]], axis=1))
    g = rng.standard_normal((V, 4, NS))
    t_full = best(lambda: products_full(STEPS, S, g)) / (V * STEPS) * 1e6
    g_eo = g.copy()
    g_eo[:, :2] = np.concatenate([g[:, :2, 0::2], g[:, :2, 1::2]], axis=2)
    t_half = best(lambda: products_half(STEPS, H, g_eo)) / (V * STEPS) * 1e6
    products_full(1, S, g)
    products_half(1, H, g_eo)
    diff = np.max(np.abs(g[:, 2:] - g_eo[:, 2:])) / np.max(np.abs(g[:, 2:]))
    print()
    print(f"sleeper product pair, N_s = {NS}: full table {t_full:.2f} us per variant, mirror half table "
          f"{t_half:.2f} us ({t_full / t_half:.2f}x; results equal within {diff:.1e})")


if __name__ == "__main__":
    main()
