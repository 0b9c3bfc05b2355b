"""Discrete supports (Zhai's three-layer model): pad - sleeper - ballast block - subgrade, with
shear springs/dampers between neighbouring ballast blocks. Fixed layers have 1/mass = 0."""

import taichi as ti

from .layout import (N_SCR, SC_CB, SC_CF, SC_CP, SC_CSH, SC_KB, SC_KF, SC_KP, SC_KSH, SC_MB_INV, SC_MS_INV,
                     SCR_LOAD_H, SCR_LOAD_P, SCR_PAD_F, SCR_PAD_W, SCR_WEB_F, STATE_V,
                     STATE_X)


@ti.func
def support_forces(v: ti.i32, supp_flat: ti.template(), scal: ti.template(), scratch: ti.template(),
                   discrete_web: ti.template(), row_a: ti.i32):
    """Pad force F_p = k_p (w_r - z_s) + c_p (w_r' - z_s') (compression positive), ballast
    F_b = k_b (z_s - z_b) + c_b (...), shear k_w (2 z_b,i - z_b,i-1 - z_b,i+1) + c_w (...) (one
    neighbour at the ends), subgrade k_f z_b + c_f z_b'. Writes sleeper/ballast accelerations and
    the downward point loads on the rail at the sleepers: -F_p on the pad layer; with a discrete
    web F_w = k_d (w_h - w_f) + c_d (...) also +F_w on the foot and -F_w on the head.

    supp [V, 4, 2, Ns] and the work rows scratch [V, N_SCR, Ns] are read and written through their
    flat views only (supp_flat [V, 8 Ns], scratch [V, N_SCR Ns]: two indices per access, and one
    view per array, which a device copy per argument needs, kernels.modal_vtcd); the work rows hold
    the combinations of the rail's displacement and velocity at the sleepers that the forces
    need, each from one sleeper product (kernels.modal_vtcd.sheet_at_sleepers): k_p w + c_p w' of the
    pad layer in SCR_PAD_W, the web force of a discrete web in SCR_WEB_F.
    The accelerations go to state row row_a (STATE_A or STATE_AP: the rows take turns,
    kernels.modal_vtcd.advance)."""
    ns = scratch.shape[1] // N_SCR
    # flat offsets of (state row, layer): sleeper 0, ballast 1
    xs, vs0, as0 = (STATE_X * 2) * ns, (STATE_V * 2) * ns, (row_a * 2) * ns
    xb, vb0, ab0 = xs + ns, vs0 + ns, as0 + ns
    # per-variant coefficients read once (loads are not hoisted past the stores of the loop)
    kp, cp, kb, cb = scal[v, SC_KP], scal[v, SC_CP], scal[v, SC_KB], scal[v, SC_CB]
    ksh, csh, kf, cf = scal[v, SC_KSH], scal[v, SC_CSH], scal[v, SC_KF], scal[v, SC_CF]
    ms_inv, mb_inv = scal[v, SC_MS_INV], scal[v, SC_MB_INV]
    for i in range(ns):
        zs = supp_flat[v, xs + i]
        vs = supp_flat[v, vs0 + i]
        zb = supp_flat[v, xb + i]
        vb = supp_flat[v, vb0 + i]
        fp = (scratch[v, SCR_PAD_W * ns + i] - kp * zs) - cp * vs    # k_p w + c_p w' (kernels.modal_vtcd)
        fb = kb * (zs - zb) + cb * (vs - vb)
        dz = 0.0
        dv = 0.0
        if i > 0:
            dz += zb - supp_flat[v, xb + i - 1]
            dv += vb - supp_flat[v, vb0 + i - 1]
        if i < ns - 1:
            dz += zb - supp_flat[v, xb + i + 1]
            dv += vb - supp_flat[v, vb0 + i + 1]
        fsh = ksh * dz + csh * dv
        fsub = kf * zb + cf * vb
        supp_flat[v, as0 + i] = (fp - fb) * ms_inv
        supp_flat[v, ab0 + i] = (fb - fsh - fsub) * mb_inv
        scratch[v, SCR_PAD_F * ns + i] = fp
        load_p = -fp
        if ti.static(discrete_web):
            fw = scratch[v, SCR_WEB_F * ns + i]           # k_d (w_h - w_f) + c_d (w_h' - w_f'), one product
            load_p += fw
            scratch[v, SCR_LOAD_H * ns + i] = -fw
        scratch[v, SCR_LOAD_P * ns + i] = load_p
