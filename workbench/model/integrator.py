"""Zhai's explicit two-step integration: formulas, start step, and stability limits.

Zhai, W.M., "Two simple fast integration methods for large-scale dynamic problems in
engineering", Int. J. Numer. Meth. Eng. 39 (1996) 4199-4214. With psi = alpha, phi = beta::

    X_{n+1} = X_n + V_n dt + (1/2 + psi) A_n dt^2 - psi A_{n-1} dt^2
    V_{n+1} = V_n + (1 + phi) A_n dt - phi A_{n-1} dt

(the seed's eq. 19 prints (1/2 + beta) in the velocity update: a typo; with phi = 1/2 the
velocity update is the second-order Adams-Bashforth formula). Start step: A_{-1} = A_0, which
turns the first step into X_1 = X_0 + V_0 dt + A_0 dt^2 / 2, V_1 = V_0 + A_0 dt (Zhai's
psi = phi = 0 start). Runs start from static equilibrium, where A_0 = 0.

Stability: for the test equation x'' = -w^2 x - 2 zeta w x' the one-step amplification matrix
on (x_n, v_n, a_{n-1}) has spectral radius <= 1 up to w dt = h_max(zeta); h_max(0) = 2 for
psi = phi = 1/2 and it shrinks with damping (about 1.81 at zeta = 0.05, 1.13 at 0.3).
"""

from __future__ import annotations

import functools

import numpy as np


def amplification_matrix(h: float, zeta: float, psi: float = 0.5, phi: float = 0.5) -> np.ndarray:
    """One Zhai step for x'' = -x - 2 zeta x' with w dt = h, state (x_n, v_n, a_{n-1})."""
    a_n = np.array([-1.0, -2.0 * zeta, 0.0])
    e_prev = np.array([0.0, 0.0, 1.0])
    x1 = np.array([1.0, h, 0.0]) + (0.5 + psi) * h * h * a_n - psi * h * h * e_prev
    v1 = np.array([0.0, 1.0, 0.0]) + (1.0 + phi) * h * a_n - phi * h * e_prev
    return np.vstack([x1, v1, a_n])


def spectral_radius(h, zeta, psi: float = 0.5, phi: float = 0.5):
    """Spectral radius of the amplification matrix; h and zeta broadcast together (arrays give
    an array: one batched eigenvalue call for all of them)."""
    h, zeta = np.broadcast_arrays(np.asarray(h, dtype=float), np.asarray(zeta, dtype=float))
    z = np.zeros_like(h)
    one = np.ones_like(h)
    a_n = np.stack([-one, -2.0 * zeta, z], axis=-1)                  # [..., 3]
    e_prev = np.stack([z, z, one], axis=-1)
    hh = h[..., None]
    x1 = np.stack([one, h, z], axis=-1) + (0.5 + psi) * hh * hh * a_n - psi * hh * hh * e_prev
    v1 = np.stack([z, one, z], axis=-1) + (1.0 + phi) * hh * a_n - phi * hh * e_prev
    rho = np.max(np.abs(np.linalg.eigvals(np.stack([x1, v1, a_n], axis=-2))), axis=-1)
    return float(rho) if rho.ndim == 0 else rho


def _stable(h, zeta, psi: float, phi: float):
    return spectral_radius(h, zeta, psi, phi) <= 1.0 + 1e-9


@functools.lru_cache(maxsize=64)
def _limit_table(psi: float, phi: float) -> tuple[np.ndarray, np.ndarray]:
    """h_max(zeta) on a fixed zeta grid: for every zeta at once, the first unstable h of the
    geometric scan h = 1e-3 * 1.1^k (< 10; the stable set starts at h = 0), then 50 bisection
    steps between the last stable and the first unstable h (10 where none is unstable)."""
    zetas = np.concatenate([np.linspace(0.0, 0.1, 11), np.linspace(0.12, 1.0, 23), np.geomspace(1.1, 100.0, 20)])
    grid = [1e-3]
    while grid[-1] * 1.1 < 10.0:
        grid.append(grid[-1] * 1.1)
    grid = np.array(grid)
    stable = _stable(grid[None, :], zetas[:, None], psi, phi)        # [n_zeta, n_h]
    first = np.where(~stable.all(axis=1), np.argmin(stable, axis=1), -1)
    lo = np.where(first > 0, grid[np.maximum(first - 1, 0)], 1e-6)
    hi = np.where(first >= 0, grid[np.maximum(first, 0)], 10.0)
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        ok = _stable(mid, zetas, psi, phi)
        lo = np.where(ok, mid, lo)
        hi = np.where(ok, hi, mid)
    return zetas, np.where(first >= 0, lo, 10.0)


def stability_limit_wdt(zeta: np.ndarray | float, psi: float = 0.5, phi: float = 0.5) -> np.ndarray:
    """Largest stable w*dt for damping ratio zeta (interpolated from a bisection table).

    The table is conservative between nodes (h_max decreases with zeta; linear interpolation
    of a convex decreasing curve overestimates slightly, so a 1 % margin is removed)."""
    z_tab, h_tab = _limit_table(float(psi), float(phi))
    z = np.clip(np.asarray(zeta, dtype=float), 0.0, z_tab[-1])
    return np.interp(z, z_tab, h_tab) * 0.99
