"""Wheel-rail contact on a truncated modal rail.

Hertz (Zhai): delta_H = G P^(2/3), G = 3.86 R^-0.115 1e-8 (worn) or 4.57 R^-0.149 1e-8 (conical).

Residual compliance in series: G P^(2/3) + c P = delta. For modal rails c = c_rem(x_w), the static
compliance of the omitted modes that the static-correction shapes do not carry
(workbench.model.rail_residual); for FE rails the element's clamped-clamped compliance at the load point
(workbench.model.fe_rail.interior_compliance_m_per_N). Both are quasi-static.
"""

from __future__ import annotations

import numpy as np


def contact_force(delta: np.ndarray, G: float, c_res: float, steps: int = 6) -> np.ndarray:
    """P solving G P^(2/3) + c_res P = delta (delta > 0), 0 otherwise; same Newton as the kernel."""
    d = np.maximum(np.asarray(delta, dtype=float), 0.0)
    u = np.sqrt(d / G)
    c = np.asarray(c_res, dtype=float)
    u = np.where(c > 0, np.minimum(u, np.cbrt(d / np.where(c > 0, c, 1.0))), u)   # the tighter upper bound
    for _ in range(steps):
        f = G * u * u + c_res * u**3 - d
        fp = 2.0 * G * u + 3.0 * c_res * u * u
        u = u - f / np.maximum(fp, 1e-300)
    u = np.maximum(u, 0.0)
    return u**3


def contact_stiffness(P: np.ndarray, G: float, c_res: float) -> np.ndarray:
    """dP/d delta = 1 / (2/3 G P^(-1/3) + c_res) for P > 0."""
    P = np.asarray(P, dtype=float)
    c = np.broadcast_to(np.asarray(c_res, dtype=float), P.shape)    # one compliance, or one per wheel
    out = np.zeros_like(P)
    pos = P > 0
    out[pos] = 1.0 / ((2.0 / 3.0) * G * P[pos] ** (-1.0 / 3.0) + c[pos])
    return out


def contact_potential(P: np.ndarray, G: float, c_res: float) -> np.ndarray:
    """U = int P d delta = (2G/5) u^5 + (c_res/2) u^6 with u = P^(1/3) [J]."""
    u = np.cbrt(np.maximum(np.asarray(P, dtype=float), 0.0))
    return 0.4 * G * u**5 + 0.5 * c_res * u**6
