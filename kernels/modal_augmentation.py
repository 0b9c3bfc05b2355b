"""Static-correction (modal truncation augmentation) coordinates of the modal rail.

One oscillator per sleeper column c and set s (workbench.model.rail_residual): u'' = -w_c^2 u - c_c u'
+ a_c h_c + sum_j P_j psi_c(x_wj) (the wheel term for set 0 only), where h_c = sum_i T[i, c] F_i is
the projection of the set's sleeper loads (already computed for the modes) and psi_c(x) =
sin(c' pi x / L) A_c(xi) + cos(c' pi x / L) B_c(xi) (xi = x / l_s mod 1, linear in the table).
At the sleepers the shapes add a_c u_c to the folded sine columns, so the sleeper products are
shared with the modes.

aug [V, 4, n_sets, Ns] (STATE_* rows, m kg^1/2); apar [V, N_AP, n_sets, Ns];
atab [V, n_sets * n_layers * 2, n_tab + 1, Ns] (1/sqrt(kg); atab_flat its [V, -1] view); wpsi
[V, 4, Ns] shapes of set 0 on the head at the four wheels (1/sqrt(kg)), recomputed every step (the
foot's shapes are summed, not stored).
"""

import taichi as ti

from .layout import (AP_C, AP_SL, AP_W2, N_SCR, SC_LS, STATE_V, STATE_X, WS_AUG_A, WS_AUG_FOOT, WS_AUG_Z, WS_COS, WS_P,
                     WS_SIN, WS_X)


@ti.func
def shapes_at_wheels(v: ti.i32, atab: ti.template(), atab_flat: ti.template(), aug_flat: ti.template(),
                     scal: ti.template(), wheel_scr: ti.template(), wpsi: ti.template(), n_layers: ti.template(),
                     n_foot_sets: ti.template(), n_sets: ti.template()):
    """wpsi[v, j, c] = psi_c(x_wj) of set 0 on the head (table rows 0, 1), the static-correction
    displacement under each wheel, sum_c psi_c(x_wj) u_c, to wheel_scr WS_AUG_Z and, for the
    outputs of a double beam, the same sums of the n_foot_sets sets' foot shapes (rows
    (b n_layers + 1) 2, + 1) to WS_AUG_FOOT: the foot shapes are never stored. The four wheels
    side by side as 4-vectors (bay positions, sine recurrences, table reads, shapes: one wheel at a
    time waited on the latency of its chain of dependent multiply-adds, and a 4-vector is one copy
    of the code where an unrolled wheel loop was four, kernels.modal_vtcd); the tables through
    their flat view atab_flat [V, -1] (two indices per load, not four). Call after the predictor
    (u is this step's displacement)."""
    ns = wpsi.shape[2]
    n_tab = atab.shape[2] - 1
    rs = (n_tab + 1) * ns                   # one table (A or B of one layer and set), flat
    # bay positions xi = x / l_s mod 1 on n_tab intervals: table point i (as an offset i Ns) and fraction
    u = ti.Vector([wheel_scr[v, WS_X, j] for j in ti.static(range(4))]) / scal[v, SC_LS]
    u = (u - ti.floor(u)) * n_tab
    i = ti.min(ti.cast(ti.floor(u), ti.i32), n_tab - 1)
    fr = u - ti.cast(i, ti.f64)
    gr = 1.0 - fr
    it = i * ns
    s1 = ti.Vector([wheel_scr[v, WS_SIN, j] for j in ti.static(range(4))])   # kernels.modal_rail.wheel_sines
    c1 = ti.Vector([wheel_scr[v, WS_COS, j] for j in ti.static(range(4))])
    sk = s1
    ck = c1
    z_head = ti.Vector([0.0, 0.0, 0.0, 0.0])
    z_foot = ti.Vector([0.0, 0.0, 0.0, 0.0])
    for c in range(ns):
        for g in range(1 + n_foot_sets):        # g = 0: set 0 on the head; g = 1 + b: set b on the foot
            s = 0
            row = 0
            if g > 0:
                s = g - 1
                row = (s * n_layers + 1) * 2
            o = row * rs + c                    # A at table point i: o + i Ns; point i + 1: + Ns; B: + rs
            a0 = ti.Vector([atab_flat[v, o + it[j]] for j in ti.static(range(4))])
            a1 = ti.Vector([atab_flat[v, o + ns + it[j]] for j in ti.static(range(4))])
            b0 = ti.Vector([atab_flat[v, o + rs + it[j]] for j in ti.static(range(4))])
            b1 = ti.Vector([atab_flat[v, o + rs + ns + it[j]] for j in ti.static(range(4))])
            p = sk * (a0 * gr + a1 * fr) + ck * (b0 * gr + b1 * fr)
            uc = aug_flat[v, aug_offset(n_sets, ns, STATE_X, s) + c]
            if g == 0:
                for j in ti.static(range(4)):
                    wpsi[v, j, c] = p[j]
                z_head += p * uc
            else:
                z_foot += p * uc
        sk, ck = sk * c1 + ck * s1, ck * c1 - sk * s1
    for j in ti.static(range(4)):
        wheel_scr[v, WS_AUG_Z, j] = z_head[j]
        wheel_scr[v, WS_AUG_FOOT, j] = z_foot[j]


@ti.func
def aug_offset(n_sets: ti.template(), ns: ti.i32, row: ti.i32, s: ti.i32) -> ti.i32:
    """Offset of set s's row (STATE_* of aug, or AP_* of apar: both [V, rows, n_sets, Ns]) in the
    array's flat [V, -1] view."""
    return (row * n_sets + s) * ns


@ti.func
def fold_augmentation(v: ti.i32, aug_flat: ti.template(), apar_flat: ti.template(), s: ti.i32, inv_norm: ti.f64,
                      scratch: ti.template(), row: ti.i32, kx: ti.f64, kv: ti.f64, n_sets: ti.template()):
    """Add the set's sleeper values a_c (kx u_c + kv u_c') times inv_norm to the folded columns (the
    combination kernels.modal_rail.fold_modes folds; the layer's normalisation is in the modes'
    coefficients, so inv_norm = 1 there); aug, apar through their flat views, scratch the work
    rows' flat view [V, N_SCR Ns]."""
    ns = scratch.shape[1] // N_SCR
    ox = aug_offset(n_sets, ns, STATE_X, s)
    ov = aug_offset(n_sets, ns, STATE_V, s)
    osl = aug_offset(n_sets, ns, AP_SL, s)
    for c in range(ns):
        a = apar_flat[v, osl + c] * inv_norm
        scratch[v, row * ns + c] = scratch[v, row * ns + c] \
            + (a * (kx * aug_flat[v, ox + c] + kv * aug_flat[v, ov + c]))


@ti.func
def augmentation_accelerations(v: ti.i32, aug_flat: ti.template(), apar_flat: ti.template(), s: ti.i32,
                               scratch: ti.template(), row_proj: ti.i32, wpsi: ti.template(),
                               wheel_scr: ti.template(), wheel_coupled: ti.template(), row_a: ti.i32,
                               n_sets: ti.template()):
    """u_c'' = -w_c^2 u_c - c_c u_c' + a_c h_c (+ sum_j P_j psi_c(x_wj) for the wheel-coupled set,
    whose acceleration under each wheel, sum_c psi_c(x_wj) u_c'', goes to wheel_scr WS_AUG_A for
    the outputs); aug, apar and the work rows (scratch) through their flat views."""
    pw = ti.Vector([wheel_scr[v, WS_P, j] for j in ti.static(range(4))])
    a_wheel = ti.Vector([0.0, 0.0, 0.0, 0.0])
    ns = wpsi.shape[2]
    ox = aug_offset(n_sets, ns, STATE_X, s)
    ov = aug_offset(n_sets, ns, STATE_V, s)
    oa = aug_offset(n_sets, ns, row_a, s)
    ow2 = aug_offset(n_sets, ns, AP_W2, s)
    oc = aug_offset(n_sets, ns, AP_C, s)
    osl = aug_offset(n_sets, ns, AP_SL, s)
    for c in range(ns):
        f = -apar_flat[v, ow2 + c] * aug_flat[v, ox + c] - apar_flat[v, oc + c] * aug_flat[v, ov + c] \
            + apar_flat[v, osl + c] * scratch[v, row_proj * ns + c]
        if ti.static(wheel_coupled):
            psi = ti.Vector([wpsi[v, j, c] for j in ti.static(range(4))])
            for j in ti.static(range(4)):
                f += pw[j] * psi[j]
            a_wheel += psi * f
        aug_flat[v, oa + c] = f
    if ti.static(wheel_coupled):
        for j in ti.static(range(4)):
            wheel_scr[v, WS_AUG_A, j] = a_wheel[j]
