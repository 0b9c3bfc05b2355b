"""What longer double-rail steps would take: Zhai's scheme with the static-correction coordinates'
own damping integrated exactly (a design study for a later issue, not used by the engine).

Every double-rail step is set by the damping limit of Zhai's explicit scheme, dt lambda_max(M^-1 C)
<= 2 / (1 + 2 phi) (workbench.model.system._analyse_stability): the eigenvector lies mostly on the
static-correction coordinates (their Ritz mass is small, the pad and web dampers act on them at
every sleeper). This script measures, with the exact spectral radius of the linearised scheme, how
much longer the step could be if the diagonal damping rate d_i of those coordinates were taken
out of the explicit update and integrated exactly over each step (an exponential split):

    g_n     = a_n + d v_n                              (the acceleration without the split part)
    x_{n+1} = x_n + h p1(hd) v_n + h^2 p2(hd) ((1/2 + psi) g_n - psi g_{n-1})
    v_{n+1} = e^{-hd} v_n + h p1(hd) ((1 + phi) g_n - phi g_{n-1})

with p1(z) = (1 - e^{-z}) / z and p2(z) = 2 (z - 1 + e^{-z}) / z^2 (both 1 at z = 0, where the
update is Zhai's own; exact for v' = -d v + g with g constant over the step). The coordinates
split are the static-correction coordinates whose own damping rate exceeds their own frequency,
d_i > w_i = sqrt(Kt_ii / m_i) (overdamped alone); on the single rail there are none.

Printed per case: the exact limit of Zhai's scheme, of the split scheme and their ratio, and two
estimates of the split limit (the present estimate, criteria (1) and (2) of _analyse_stability on
the full damping; 1 / lambda_max of the damping left explicit). A second table integrates the seed
harmonic double rail (the assembled equations with Hertz contact, in NumPy) by both schemes and
compares the contact force with Zhai's at a fine step. Run: python benchmarks/step_split.py
(about 2 minutes on 2 cores).
"""

import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import scipy.linalg as sla

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from workbench.engine.runner import family_of, prepare  # noqa: E402
from workbench.inputs.config import load_config  # noqa: E402
from workbench.inputs.params import with_override  # noqa: E402
from workbench.model.system import _analyse_stability  # noqa: E402

PSI = PHI = 0.5
CORNER = {"track.pad_stiffness_N_per_m": 1.5e9, "track.ballast_stiffness_N_per_m": 5.0e8,
          "rail.web.stiffness_N_per_m2": 1.714e10}      # the random fit's stiffest corner (studies/paper-random.toml)
CASES = [("seed harmonic, single rail", "data/configs/seed_harmonic_single.toml", {}),
         ("seed harmonic, double rail", "data/configs/seed_harmonic_double.toml", {}),
         ("double rail, stiffest corner of the random fit's box", "data/configs/seed_harmonic_double.toml", CORNER)]


def prepared(path: str, overrides: dict):
    """(batch, M, K, C) of the first variant of a configuration (dense assembled matrices)."""
    cfg = load_config(ROOT / path)[0][0]
    for k, v in overrides.items():
        cfg = with_override(cfg, k, v)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        b = prepare([cfg])
    M, K, C = (np.asarray(A.toarray() if hasattr(A, "toarray") else A, dtype=float)
               for A in family_of(cfg.rail).assemble(b.models[0]))
    return b, M, K, C


def linear_system(path: str, overrides: dict):
    """(m_free [kg], Kt [N/m], C [N s/m], mask of the static-correction coordinates) of the first
    variant of a configuration, linearised at its static state (contact tangent included)."""
    b, M, K, C = prepared(path, overrides)
    m, st = b.models[0], b.statics[0]
    free = m.free_mask()
    Bv = m.contact_vectors()[:, free]
    Kt = K[np.ix_(free, free)] + (Bv.T * st.contact_stiffness_N_per_m) @ Bv
    mdiag = np.diag(M) if M.ndim == 2 else M
    return mdiag[free], Kt, C[np.ix_(free, free)], augmentation_mask(m)[free]


def augmentation_mask(m) -> np.ndarray:
    """[n_dof] True on the model's static-correction coordinates."""
    aug = np.zeros(m.n_dof, dtype=bool)
    for s in range(m.n_sets):
        aug[m.aug_index(s)] = True
    return aug


def split_rates(m_free: np.ndarray, Kt: np.ndarray, C: np.ndarray, aug: np.ndarray) -> np.ndarray:
    """[n_free] 1/s: the own damping rate C_ii / m_i of the static-correction coordinates that are
    overdamped alone (C_ii / m_i > sqrt(Kt_ii / m_i)), else 0 (Zhai's update)."""
    rate = np.diag(C) / m_free
    return np.where(aug & (rate > np.sqrt(np.maximum(np.diag(Kt), 0.0) / m_free)), rate, 0.0)


def coefficients(d: np.ndarray, h: float):
    """(e^{-hd}, h p1(hd), h^2 p2(hd)) of the split update (module docstring)."""
    z = h * d
    small = z < 1e-8
    zs = np.where(small, 1.0, z)
    p1 = np.where(small, 1.0 - z / 2, -np.expm1(-zs) / zs)
    p2 = np.where(small, 1.0 - z / 3, 2.0 * (zs - 1.0 + np.exp(-zs)) / zs**2)
    return np.exp(-z), h * p1, h * h * p2


def integrate(b, M, K, C, d_free: np.ndarray, dt: float, n_steps: int) -> np.ndarray:
    """[n_steps + 1, 4] contact forces [N] of variant 0 of batch b: the assembled equations
    M x'' = F_g - K x - C x' - B(t)^T P(B(t) x - eta) (as tests/numpy_twin.run_assembled), stepped
    by the split scheme with rates d_free (zeros: Zhai's scheme, psi = phi = 1/2)."""
    from workbench.inputs.excitation import rail_irregularity_at, wheel_irregularity_at
    from workbench.model.contact import contact_force
    m, st, tables = b.models[0], b.statics[0], b.tables
    free = m.free_mask()
    mf = (np.diag(M) if M.ndim == 2 else M)[free]
    Kf, Cf = K[np.ix_(free, free)], C[np.ix_(free, free)]
    Ff = np.zeros(m.n_dof)
    Ff[:10] = m.veh.gravity
    Ff = Ff[free]
    speed, G = m.cfg.run.speed_m_per_s, m.G_m_per_N2_3

    def g_of(t, x, xd):
        xw = m.wheel_x0_m + speed * t
        B = m.contact_vectors(xw)[:, free]
        eta = rail_irregularity_at(tables, 0, xw) + wheel_irregularity_at(tables, 0, speed * t)
        P = contact_force(B @ x - eta, G, m.contact_compliance_m_per_N(xw))
        return (Ff - Kf @ x - Cf @ xd - B.T @ P) / mf + d_free * xd, P

    E, P1, P2 = coefficients(d_free, dt)
    x, xd = st.x[free].copy(), np.zeros(int(free.sum()))
    g, P = g_of(0.0, x, xd)
    gp, out = g.copy(), [P]
    for n in range(1, n_steps + 1):
        x = x + P1 * xd + P2 * ((0.5 + PSI) * g - PSI * gp)
        xd = E * xd + P1 * ((1 + PHI) * g - PHI * gp)
        gp = g
        g, P = g_of(n * dt, x, xd)
        out.append(P)
    return np.array(out)


def accuracy_table() -> None:
    """The contact force of the leading wheel over 30 ms of the seed harmonic double rail by each
    scheme at its step, against Zhai's at 1 us: the largest difference on a common 15 us grid,
    relative to the largest dynamic force (P - P_static) of the reference (a step that does not divide
    15 us: linearly interpolated onto the grid, which adds ~2e-4 at 8.5 us)."""
    b, M, K, C = prepared("data/configs/seed_harmonic_double.toml", {})
    m, st = b.models[0], b.statics[0]
    free = m.free_mask()
    Bv = m.contact_vectors()[:, free]
    mf = (np.diag(M) if M.ndim == 2 else M)[free]
    Kt = K[np.ix_(free, free)] + (Bv.T * st.contact_stiffness_N_per_m) @ Bv
    d = split_rates(mf, Kt, C[np.ix_(free, free)], augmentation_mask(m)[free])
    T, grid = 0.03, 15e-6
    ref = integrate(b, M, K, C, np.zeros_like(d), 1e-6, int(round(T / 1e-6)))[::15, 0]
    dyn = np.max(np.abs(ref - ref[0]))
    print(f"\nseed harmonic double rail, leading wheel's contact force over {T * 1e3:.0f} ms "
          f"(largest dynamic force {dyn / 1e3:.1f} kN); reference: Zhai at 1 us")
    print(f"{'scheme':8s} {'dt us':>6s} {'max |P - P_ref| / max |P_ref - P_0|':>38s}")
    for label, dd, dt in (("Zhai", 0 * d, 5e-6), ("Zhai", 0 * d, 6e-6), ("split", d, 5e-6), ("split", d, 7.5e-6),
                          ("split", d, 8.5e-6)):
        with np.errstate(all="ignore"):
            P = integrate(b, M, K, C, dd, dt, int(round(T / dt)))
        if not np.all(np.isfinite(P)) or np.max(np.abs(P)) > 1e3 * np.max(np.abs(ref)):
            print(f"{label:8s} {dt * 1e6:6.2f} {'diverged':>38s}", flush=True)
            continue
        P = P[::int(round(grid / dt)), 0] if round(grid / dt) * dt == grid else np.interp(
            np.arange(len(ref)) * grid, np.arange(len(P)) * dt, P[:, 0])
        n = min(len(P), len(ref))
        print(f"{label:8s} {dt * 1e6:6.2f} {np.max(np.abs(P[:n] - ref[:n])) / dyn:38.2e}", flush=True)


def split_radius(Ax: np.ndarray, Av: np.ndarray, d: np.ndarray, h: float) -> float:
    """Spectral radius of one step of the split scheme (module docstring) on the state
    (x, v, g_prev) for x'' = Ax x + Av x'; d [1/s] the split damping rates (0: Zhai's update)."""
    n = Ax.shape[0]
    E, P1, P2 = coefficients(d, h)
    Aw = Av + np.diag(d)                              # g = Ax x + Aw v
    eye = np.eye(n)
    A = np.block([[eye + (0.5 + PSI) * P2[:, None] * Ax, np.diag(P1) + (0.5 + PSI) * P2[:, None] * Aw,
                   -PSI * np.diag(P2)],
                  [(1 + PHI) * P1[:, None] * Ax, np.diag(E) + (1 + PHI) * P1[:, None] * Aw,
                   -PHI * np.diag(P1)],
                  [Ax, Aw, np.zeros((n, n))]])
    return float(np.max(np.abs(sla.eigvals(A, check_finite=False))))


def exact_limit(Ax, Av, d, lo=1e-6, hi=1e-4, steps=12) -> float:
    """Largest h in [lo, hi] (to 0.4 % of it) with spectral radius <= 1 + 1e-6, by bisection in log h."""
    if split_radius(Ax, Av, d, lo) > 1 + 1e-6:
        return math.nan
    for _ in range(steps):
        mid = math.sqrt(lo * hi)
        if split_radius(Ax, Av, d, mid) <= 1 + 1e-6:
            lo = mid
        else:
            hi = mid
    return lo


def main() -> None:
    t0 = time.perf_counter()
    print(f"{'case':54s} {'DOFs':>5s} {'split':>5s} {'Zhai us':>8s} {'split us':>9s} {'ratio':>6s} "
          f"{'estimate now us':>16s} {'1/lam(C-D) us':>14s}")
    for label, path, over in CASES:
        mf, Kt, C, aug = linear_system(path, over)
        Ax = -Kt / mf[:, None]
        Av = -C / mf[:, None]
        d = split_rates(mf, Kt, C, aug)
        split = d > 0
        zhai = exact_limit(Ax, Av, np.zeros_like(d))
        ours = exact_limit(Ax, Av, d) if split.any() else zhai
        s = 1.0 / np.sqrt(mf)
        Cs = C * np.outer(s, s)
        lam_rest = np.linalg.eigvalsh(Cs - np.diag(np.where(split, np.diag(Cs), 0.0)))[-1]
        est = _analyse_stability(mf, Kt, C, PSI, PHI, None, 0).dt_limit_s
        print(f"{label:54s} {mf.size:5d} {int(split.sum()):5d} {zhai * 1e6:8.2f} {ours * 1e6:9.2f} "
              f"{ours / zhai:6.2f} {est * 1e6:16.2f} {1e6 / lam_rest:14.2f}", flush=True)
    accuracy_table()
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
