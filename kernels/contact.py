"""Wheel-rail contact: Hertz spring (Zhai's form) in series with the rail's residual compliance.

delta [m] is the gap closure from the modal rail (wheel minus rail minus irregularities). The
contact force P >= 0 solves  G P^(2/3) + c_res P = delta  (delta > 0), P = 0 otherwise, where
G [m/N^(2/3)] is the Hertz constant and c_res [m/N] the quasi-static compliance of the rail modes
above the truncation (see workbench.model.contact). With u = P^(1/3) the equation is the convex cubic
f(u) = G u^2 + c_res u^3 - delta; each term alone bounds the root from above (u* <= sqrt(delta/G),
u* <= cbrt(delta/c_res)), so Newton from the smaller bound (where f >= 0) decreases monotonically
to the root and starts within 26 % of it (the two terms equal at the root): a fixed number of
steps suffices for any G and c_res. c_res = 0 gives P = (delta/G)^1.5.
"""

import taichi as ti

NEWTON_STEPS = 6


@ti.func
def contact_force(delta: ti.f64, G: ti.f64, c_res: ti.f64) -> ti.f64:
    d = ti.max(delta, 0.0)
    u = ti.sqrt(d / G)
    if c_res > 0.0:
        u = ti.min(u, ti.pow(d / c_res, 1.0 / 3.0))
    for _ in range(NEWTON_STEPS):          # a runtime loop: one copy of the step in every kernel
        f = G * u * u + c_res * u * u * u - d
        fp = 2.0 * G * u + 3.0 * c_res * u * u
        u = u - f / ti.max(fp, 1e-300)
    u = ti.max(u, 0.0)
    return u * u * u
