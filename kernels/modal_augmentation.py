"""Static-correction (modal truncation augmentation) coordinates of the modal rail.

One oscillator per sleeper column c and set s (workbench.model.rail_residual): u'' = -w_c^2 u - c_c u'
+ a_c h_c + sum_j P_j psi_c(x_wj) (the wheel term for set 0 only), where h_c = sum_i T[i, c] F_i is
the projection of the set's sleeper loads (already computed for the modes) and psi_c(x) =
sin(c' pi x / L) A_c(xi) + cos(c' pi x / L) B_c(xi) (xi = x / l_s mod 1, linear in the table).
At the sleepers the shapes add a_c u_c to the folded sine columns, so the sleeper products are
shared with the modes.

aug [V, 4, n_sets, Ns] (STATE_* rows, m kg^1/2); apar [V, N_AP, n_sets, Ns];
atab [V, n_sets * n_layers * 2, Ns, n_tab + 1] (1/sqrt(kg)); wpsi [V, 4, Ns] shapes of set 0 on the
head at the four wheels (1/sqrt(kg)), recomputed every step.
"""

import taichi as ti

from .layout import AP_C, AP_SL, AP_W2, SC_LS, STATE_V, STATE_X, WS_COS, WS_P, WS_SIN, WS_X


@ti.func
def shape_row(v: ti.i32, atab: ti.template(), row: ti.i32, c: ti.i32, i: ti.i32, fr: ti.f64,
              sk: ti.f64, ck: ti.f64) -> ti.f64:
    """sin A_c(xi) + cos B_c(xi) with the bay table rows (row: A, row + 1: B) at index i + fr."""
    a = atab[v, row, c, i] * (1.0 - fr) + atab[v, row, c, i + 1] * fr
    b = atab[v, row + 1, c, i] * (1.0 - fr) + atab[v, row + 1, c, i + 1] * fr
    return sk * a + ck * b


@ti.func
def bay_position(x: ti.f64, ls: ti.f64, n_tab: ti.i32):
    """Table index and fraction of xi = x / l_s mod 1 on n_tab intervals."""
    u = x / ls
    u = (u - ti.floor(u)) * n_tab
    i = ti.min(ti.cast(ti.floor(u), ti.i32), n_tab - 1)
    return i, u - i


@ti.func
def shapes_at_wheels(v: ti.i32, atab: ti.template(), scal: ti.template(), wheel_scr: ti.template(),
                     wpsi: ti.template(), n_layers: ti.template(), n_foot_sets: ti.template()):
    """wpsi[v, j, c] = psi_c(x_wj) of set 0 on the head (table rows 0, 1) and, for the outputs of a
    double beam, wpsi[v, 4 (1 + b) + j, c] the shapes of set b < n_foot_sets on the foot (rows
    (b n_layers + 1) 2, + 1); one bay position and one sine recurrence per wheel serve them all."""
    ns = wpsi.shape[2]
    n_tab = atab.shape[3] - 1
    for j in range(4):                      # a runtime loop: one copy of its code per kernel
        x = wheel_scr[v, WS_X, j]
        i, fr = bay_position(x, scal[v, SC_LS], n_tab)
        s1 = wheel_scr[v, WS_SIN, j]        # sin / cos(pi x / L): kernels.modal_rail.wheel_sines
        c1 = wheel_scr[v, WS_COS, j]
        sk = s1
        ck = c1
        for c in range(ns):
            wpsi[v, j, c] = shape_row(v, atab, 0, c, i, fr, sk, ck)
            for b in ti.static(range(n_foot_sets)):
                wpsi[v, 4 * (1 + b) + j, c] = shape_row(v, atab, (b * n_layers + 1) * 2, c, i, fr, sk, ck)
            sk, ck = sk * c1 + ck * s1, ck * c1 - sk * s1


@ti.func
def augmentation_at_wheel(v: ti.i32, wpsi: ti.template(), aug: ti.template(), row: ti.i32, s: ti.i32,
                          shape_row: ti.i32) -> ti.f64:
    """sum_c wpsi[v, shape_row, c] aug[v, row, s, c]: set s's displacement (row X) or acceleration
    (row A) under one wheel j, on the layer whose shapes are wpsi row shape_row (j: set 0 on the
    head; 4 (1 + s) + j: set s on the foot)."""
    out = 0.0
    for c in range(aug.shape[3]):
        out += wpsi[v, shape_row, c] * aug[v, row, s, c]
    return out


@ti.func
def fold_augmentation(v: ti.i32, aug: ti.template(), apar: ti.template(), s: ti.i32, inv_norm: ti.f64,
                      scratch: ti.template(), row_d: ti.i32, row_v: ti.i32):
    """Add the set's sleeper values a_c u_c (and rates) to the folded columns (divided by the layer's
    mode normalisation, which kernels.modal_rail.sleeper_values multiplies back)."""
    for c in range(aug.shape[3]):
        a = apar[v, AP_SL, s, c] * inv_norm
        scratch[v, row_d, c] = scratch[v, row_d, c] + (a * aug[v, STATE_X, s, c])
        scratch[v, row_v, c] = scratch[v, row_v, c] + (a * aug[v, STATE_V, s, c])


@ti.func
def augmentation_accelerations(v: ti.i32, aug: ti.template(), apar: ti.template(), s: ti.i32,
                               scratch: ti.template(), row_proj: ti.i32, wpsi: ti.template(),
                               wheel_scr: ti.template(), wheel_coupled: ti.template(), row_a: ti.i32):
    """u_c'' = -w_c^2 u_c - c_c u_c' + a_c h_c (+ sum_j P_j psi_c(x_wj) for the wheel-coupled set)."""
    pw = ti.Vector([wheel_scr[v, WS_P, j] for j in ti.static(range(4))])
    for c in range(aug.shape[3]):
        f = -apar[v, AP_W2, s, c] * aug[v, STATE_X, s, c] - apar[v, AP_C, s, c] * aug[v, STATE_V, s, c] \
            + apar[v, AP_SL, s, c] * scratch[v, row_proj, c]
        if ti.static(wheel_coupled):
            for j in ti.static(range(4)):
                f += pw[j] * wpsi[v, j, c]
        aug[v, row_a, s, c] = f
