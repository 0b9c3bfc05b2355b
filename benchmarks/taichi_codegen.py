"""What Taichi makes of the modal kernel's two loop shapes on this machine (issue 13): the
numbers behind docs/performance.md's "Why the kernel is not 4x faster".

1. A Zhai-predictor loop (4 loads, 3 stores, ~10 flops per element) over a [V, 4, C, K]
   ndarray, over a flat [V, 4 C K] view, and with explicit variant lanes (elements that are
   vectors of W variants), in ns per variant-element; NumPy's whole-array update beside them.
2. The sleeper product pair (displacement and velocity, N_s = 100) with the full table and with
   the mirror-symmetric half table (the kernel's method until 2026-12-25), in us per variant.
3. The kernel's sleeper products today (kernels.modal_rail: the recursive split of
   workbench.engine.sleeper_transform) against that mirror split, at N_s = 100, 200, 400: the
   displacement-and-velocity pair and the load projection, us per variant and multiply-adds per ns.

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
    # H [ns/2, ns] (ns even): first rows, even columns then odd; g rows 0, 1 already in that column order
    ns = H.shape[1]
    for v in range(g.shape[0]):
        for _ in range(n):
            for i in range(ns // 2):
                ed, ev, od, ov = 0.0, 0.0, 0.0, 0.0
                for m in range(ns // 2):
                    ed += H[i, m] * g[v, 0, m]
                    ev += H[i, m] * g[v, 1, m]
                for m in range(ns // 2, ns):
                    od += H[i, m] * g[v, 0, m]
                    ov += H[i, m] * g[v, 1, m]
                g[v, 2, i], g[v, 2, ns - 1 - i] = ed + od, ed - od
                g[v, 3, i], g[v, 3, ns - 1 - i] = ev + ov, ev - ov


@ti.kernel
def projection_half(n: ti.i32, Ht: ti.types.ndarray(dtype=ti.f64, ndim=2), g: ti.types.ndarray(dtype=ti.f64, ndim=3)):
    # the mirror split's load projection: Ht [ns, ns/2] the half table transposed; g row 0 the loads
    ns = Ht.shape[0]
    nr = Ht.shape[1]
    for v in range(g.shape[0]):
        for _ in range(n):
            for i in range(nr):
                a, b = g[v, 0, i], g[v, 0, ns - 1 - i]
                g[v, 1, i], g[v, 2, i] = a + b, a - b
            for c in range(ns):
                src = 1 + c % 2
                h = 0.0
                for i in range(nr):
                    h += Ht[c, i] * g[v, src, i]
                g[v, 3, c] = h


def split_kernels():
    """The kernel's own sleeper_values (a pair: two rows, as the mirror split's pair) and
    project_loads in a bare time loop, on the work rows' flat view [V, N_SCR Ns]."""
    from kernels.layout import SCR_FOLD_H, SCR_FOLD_P, SCR_LOAD_P, SCR_PAD_W, SCR_PROJ_P, SCR_WEB_F
    from kernels.modal_rail import project_loads, sleeper_values
    F1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
    I1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
    I2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
    F2 = ti.types.ndarray(dtype=ti.f64, ndim=2)

    @ti.kernel
    def synth(n: ti.i32, tab: F1, lv: I2, perm: I1, scr: F2):
        for v in range(scr.shape[0]):
            for _ in range(n):
                sleeper_values(v, tab, lv, perm, scr, 1.0, SCR_FOLD_P, SCR_PAD_W, True)
                sleeper_values(v, tab, lv, perm, scr, 1.0, SCR_FOLD_H, SCR_WEB_F, True)

    @ti.kernel
    def proj(n: ti.i32, tab: F1, lv: I2, perm: I1, scr: F2):
        for v in range(scr.shape[0]):
            for _ in range(n):
                project_loads(v, tab, lv, perm, scr, SCR_LOAD_P, SCR_PROJ_P, True)
    return synth, proj


def split_rows() -> list[str]:
    """Section 3: the recursive split (even blocks direct, and by the FFT where the plan says so)
    against the mirror split, same process, in turn; the kernel's results checked against the
    plan's NumPy twin."""
    from kernels.layout import N_SCR, SCR_FOLD_P, SCR_LOAD_P, SCR_PAD_W, SCR_PROJ_P
    from workbench.engine.sleeper_transform import plan, projection, synthesis
    synth, proj = split_kernels()
    rng = np.random.default_rng(1)
    out = []
    for ns in (100, 200, 400):
        S = np.sin(np.pi * np.outer(np.arange(ns) + 0.5, np.arange(1, ns + 1)) / ns)
        H = np.ascontiguousarray(np.concatenate([S[:ns // 2, 0::2], S[:ns // 2, 1::2]], axis=1))
        Ht = np.ascontiguousarray(S[:ns // 2].T)
        g = rng.standard_normal((V, 4, ns))
        scr = rng.standard_normal((V, N_SCR, ns))
        steps = max(STEPS * 100 * 100 // (ns * ns), 50)
        per = V * steps
        t_half = best(lambda: products_half(steps, H, g)) / per * 1e6
        t_phalf = best(lambda: projection_half(steps, Ht, g)) / per * 1e6
        mirror = ns * ns // 2
        row = f"N_s = {ns:3d}  mirror: pair {t_half:6.2f} us, projection {t_phalf:6.2f} us, {mirror} multiply-adds"
        for label, p in (("split", plan(ns, fft=False)), ("split + FFT", plan(ns))):
            flat = scr.reshape(V, -1)
            t_s = best(lambda: synth(steps, p.table, p.levels, p.perm, flat)) / per * 1e6
            t_p = best(lambda: proj(steps, p.table, p.levels, p.perm, flat)) / per * 1e6
            chk = scr.copy()
            synth(1, p.table, p.levels, p.perm, chk.reshape(V, -1))
            proj(1, p.table, p.levels, p.perm, chk.reshape(V, -1))
            err = max(np.max(np.abs(chk[:, SCR_PAD_W] - synthesis(p, scr[:, SCR_FOLD_P]))),
                      np.max(np.abs(chk[:, SCR_PROJ_P] - projection(p, scr[:, SCR_LOAD_P]))))
            row += (f"   {label}: pair {t_s:6.2f} us ({t_half / t_s:4.2f}x), projection {t_p:6.2f} us "
                    f"({t_phalf / t_p:4.2f}x), {p.multiply_adds} multiply-adds, |kernel - twin| {err:.0e}")
        out.append(row)
    return out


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
    print()
    print(f"the kernel's sleeper products (recursive split) against the mirror split, V = {V}, one thread:")
    for row in split_rows():
        print(row)


if __name__ == "__main__":
    main()
