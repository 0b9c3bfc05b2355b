"""Modal Timoshenko rail layers (single beam, or head and foot of the double beam).

Mode k of layer l: Z_k(x) = norm_l sin(k pi x / L). Sleeper sums use the fold tables described
in workbench.model.rail_modal: mode k contributes sign_k * (column fold_idx_k) of the Ns x Ns table
sl_sin[i, k'] = sin((k'+1) pi (i + 1/2) / Ns)."""

import taichi as ti

from .layout import (RP_CQ, RP_KQQ, RP_KQR, RP_KRR, RP_MINV, SC_NORM0, SC_NORM1, SC_W_CFF, SC_W_CHF, SC_W_CHH,
                     SC_W_KFF, SC_W_KHF, SC_W_KHH, SCR_DIFF, SCR_EO_D, SCR_EO_V, SCR_SUM, STATE_A, STATE_V,
                     STATE_X, WS_FOOT_Z, WS_P, WS_RAIL_A, WS_X)


@ti.func
def fold_modes(v: ti.i32, rail: ti.template(), layer: ti.i32, fold_idx: ti.template(), fold_sign: ti.template(),
               scratch: ti.template(), row_d: ti.i32, row_v: ti.i32):
    """g[k'] = sum over modes k folding onto k' of sign_k q_k (and the same for q_k')."""
    ns = scratch.shape[2]
    for c in range(ns):
        scratch[v, row_d, c] = 0.0
        scratch[v, row_v, c] = 0.0
    for k in range(fold_idx.shape[0]):
        c = fold_idx[k]
        if c >= 0:
            s = fold_sign[k]
            scratch[v, row_d, c] = scratch[v, row_d, c] + (s * rail[v, STATE_X, 2 * layer, k])
            scratch[v, row_v, c] = scratch[v, row_v, c] + (s * rail[v, STATE_V, 2 * layer, k])


@ti.func
def sleeper_values(v: ti.i32, sl_half: ti.template(), scratch: ti.template(), norm: ti.f64,
                   row_gd: ti.i32, row_gv: ti.i32, row_w: ti.i32, row_wv: ti.i32):
    """w(x_i) = norm sum_k' sl_sin[i, k'] g[k'] for displacement and velocity, by the table's
    mirror symmetry sl_sin[Ns-1-i, k'] = (-1)^k' sl_sin[i, k'] (column k' holds sin((k'+1) ...)):
    with E_i and O_i the sums over the even and the odd columns, w_i = E_i + O_i and
    w_(Ns-1-i) = E_i - O_i, half the products of the full table. sl_half [ceil(Ns/2), Ns] holds
    the first rows with the even columns first, then the odd ones; g is copied in that order."""
    ns = scratch.shape[2]
    ne = (ns + 1) // 2
    for m in range(ns):
        c = 2 * m
        if m >= ne:
            c = 2 * (m - ne) + 1
        scratch[v, SCR_EO_D, m] = scratch[v, row_gd, c]
        scratch[v, SCR_EO_V, m] = scratch[v, row_gv, c]
    for i in range(sl_half.shape[0]):
        ed = 0.0
        ev = 0.0
        for m in range(ne):
            s = sl_half[i, m]
            ed += s * scratch[v, SCR_EO_D, m]
            ev += s * scratch[v, SCR_EO_V, m]
        od = 0.0
        ov = 0.0
        for m in range(ne, ns):
            s = sl_half[i, m]
            od += s * scratch[v, SCR_EO_D, m]
            ov += s * scratch[v, SCR_EO_V, m]
        scratch[v, row_w, i] = norm * (ed + od)
        scratch[v, row_wv, i] = norm * (ev + ov)
        j = ns - 1 - i
        if j != i:
            scratch[v, row_w, j] = norm * (ed - od)
            scratch[v, row_wv, j] = norm * (ev - ov)


@ti.func
def project_loads(v: ti.i32, sl_half_t: ti.template(), scratch: ti.template(), row_load: ti.i32, row_proj: ti.i32):
    """h[k'] = sum_i sl_sin[i, k'] load[i] by the same mirror symmetry: the even columns see
    load_i + load_(Ns-1-i), the odd ones load_i - load_(Ns-1-i), over the first ceil(Ns/2) rows
    only (sl_half_t [Ns, ceil(Ns/2)]: the transposed first rows, contiguous in i)."""
    ns = scratch.shape[2]
    nr = sl_half_t.shape[1]
    for i in range(nr):
        j = ns - 1 - i
        a = scratch[v, row_load, i]
        b = 0.0
        if j != i:
            b = scratch[v, row_load, j]
        scratch[v, SCR_SUM, i] = a + b
        scratch[v, SCR_DIFF, i] = a - b
    for c in range(ns):
        src = SCR_SUM
        if c % 2 == 1:
            src = SCR_DIFF
        h = 0.0
        for i in range(nr):
            h += sl_half_t[c, i] * scratch[v, src, i]
        scratch[v, row_proj, c] = h


@ti.func
def rail_at_wheels(v: ti.i32, rail: ti.template(), layer: ti.i32, row: ti.i32, norm: ti.f64, L: ti.f64,
                   wheel_scr: ti.template()):
    """sum_k Z_k(x_wj) y_k for the 4 wheels (y = rail[v, row, 2 layer, :]); sines by the
    rotation recurrence (sin, cos)((k+1) t) = (sin kt cos t + cos kt sin t, cos kt cos t - sin kt sin t)."""
    out = ti.Vector([0.0, 0.0, 0.0, 0.0])
    for j in ti.static(range(4)):
        th = 3.141592653589793 * wheel_scr[v, WS_X, j] / L
        s1 = ti.sin(th)
        c1 = ti.cos(th)
        sk = s1
        ck = c1
        acc = 0.0
        for k in range(rail.shape[3]):
            acc += sk * rail[v, row, 2 * layer, k]
            sk, ck = sk * c1 + ck * s1, ck * c1 - sk * s1
        out[j] = norm * acc
    return out


@ti.func
def modal_accelerations(v: ti.i32, rail: ti.template(), rpar: ti.template(), scal: ti.template(),
                        scratch: ti.template(), fold_idx: ti.template(), fold_sign: ti.template(),
                        wheel_scr: ti.template(), L: ti.f64, n_layers: ti.template(), continuous_web: ti.template(),
                        discrete_web: ti.template(), row_proj_p: ti.i32, row_proj_h: ti.i32):
    """q_k'' = (Q_k - K_qq q_k - K_qr r_k - c_q q_k' (+ web)) / m_k, r_k'' = -K_qr q_k - K_rr r_k, with
    m_k = 1 (or 1 + (K_qr/K_rr)^2 for Guyan-condensed modes, RP_MINV = 1/m_k) and
    Q_k = sum_j P_j Z_k(x_wj) (layer 0) + norm_l sign_k h[fold_idx_k] (sleeper loads).
    The same wheel sines give the outputs' mode sums: sum_k Z_k(x_wj) q_k'' on the head
    (wheel_scr WS_RAIL_A) and, on a double beam, sum_k Z_k(x_wj) q_k of the foot (WS_FOOT_Z)."""
    nm = rail.shape[3]
    # wheel sine recurrences for the contact load on layer 0
    s1 = ti.Vector([0.0, 0.0, 0.0, 0.0])
    c1 = ti.Vector([0.0, 0.0, 0.0, 0.0])
    for j in ti.static(range(4)):
        th = 3.141592653589793 * wheel_scr[v, WS_X, j] / L
        s1[j] = ti.sin(th)
        c1[j] = ti.cos(th)
    sk = s1
    ck = c1
    pw = ti.Vector([wheel_scr[v, WS_P, 0], wheel_scr[v, WS_P, 1], wheel_scr[v, WS_P, 2], wheel_scr[v, WS_P, 3]])
    norm0 = scal[v, SC_NORM0]
    norm_p = scal[v, SC_NORM0]
    if ti.static(n_layers == 2):
        norm_p = scal[v, SC_NORM1]
    acc_head = ti.Vector([0.0, 0.0, 0.0, 0.0])
    z_foot = ti.Vector([0.0, 0.0, 0.0, 0.0])
    # loop-invariant coefficients read once (the compiler cannot hoist loads past the stores below)
    w_khh = scal[v, SC_W_KHH]
    w_khf = scal[v, SC_W_KHF]
    w_kff = scal[v, SC_W_KFF]
    w_chh = scal[v, SC_W_CHH]
    w_chf = scal[v, SC_W_CHF]
    w_cff = scal[v, SC_W_CFF]
    for k in range(nm):
        s_k = sk
        q_contact = norm0 * pw.dot(s_k)
        sk, ck = sk * c1 + ck * s1, ck * c1 - sk * s1
        c = fold_idx[k]
        q_sleeper_p = 0.0
        q_sleeper_h = 0.0
        if c >= 0:
            q_sleeper_p = norm_p * fold_sign[k] * scratch[v, row_proj_p, c]
            if ti.static(discrete_web):
                q_sleeper_h = norm0 * fold_sign[k] * scratch[v, row_proj_h, c]
        # every layer's displacement and velocity read once (the web couples them; loads are not
        # merged across the stores below)
        qs = ti.Vector([rail[v, STATE_X, 2 * l, k] for l in ti.static(range(n_layers))])
        vs = ti.Vector([rail[v, STATE_V, 2 * l, k] for l in ti.static(range(n_layers))])
        for l in ti.static(range(n_layers)):
            q = qs[l]
            r = rail[v, STATE_X, 2 * l + 1, k]
            k_qr = rpar[v, RP_KQR, l, k]
            f = -rpar[v, RP_KQQ, l, k] * q - k_qr * r - rpar[v, RP_CQ, l, k] * vs[l]
            if ti.static(l == 0):
                f += q_contact + q_sleeper_h
            if ti.static(l == n_layers - 1):
                f += q_sleeper_p
            if ti.static(continuous_web):
                if ti.static(l == 0):
                    f += -w_khh * qs[0] + w_khf * qs[1] - w_chh * vs[0] + w_chf * vs[1]
                else:
                    f += w_khf * qs[0] - w_kff * qs[1] + w_chf * vs[0] - w_cff * vs[1]
            a = f * rpar[v, RP_MINV, l, k]
            rail[v, STATE_A, 2 * l, k] = a
            rail[v, STATE_A, 2 * l + 1, k] = -k_qr * q - rpar[v, RP_KRR, l, k] * r
            if ti.static(l == 0):
                acc_head += s_k * a
            if ti.static(l == 1):
                z_foot += s_k * q
    for j in ti.static(range(4)):
        wheel_scr[v, WS_RAIL_A, j] = norm0 * acc_head[j]
        wheel_scr[v, WS_FOOT_Z, j] = norm_p * z_foot[j]
