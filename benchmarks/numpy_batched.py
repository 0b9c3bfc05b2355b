"""A tuned NumPy implementation of the modal kernel's time step, for the benchmark only (issue 13:
"a tuned NumPy baseline beside the twin"). Same equations and array layout as kernels/modal_vtcd
(instantaneous output samples); unlike tests/numpy_twin.py, which is the oracle and favours
plainness, it is written for speed:

* no Python loop over variants anywhere in the step: every operation is one NumPy call on the
  whole batch [V, ...];
* the sleeper products are the folded ones of the kernel: modes folded onto N_s columns by a
  sparse sum, then one BLAS GEMM [2V, N_s] x [N_s, N_s] for displacement and velocity together,
  and one for the load projection;
* the wheel sines sin(k pi x_w / L) come from a cumulative product of exp(i pi x_w / L) along k
  (one complex multiply per mode instead of a sine), shared by the contact, the loads, the
  static-correction shapes and the outputs;
* the 10 x 10 vehicle products are one batched matmul.

Supports the single and the double beam with a continuous web (or none), with or without the
static correction; a discrete web is refused (not needed by the reference problem), and the
contact-loss counters and divergence status of ``diag`` are not kept.

    from numpy_batched import run_batched   # benchmarks/bench_modal.py uses it
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from kernels import layout as LY
from workbench.model.contact import contact_force

X, VEL, ACC, AP = LY.STATE_X, LY.STATE_V, LY.STATE_A, LY.STATE_AP


def run_batched(arrays: dict, n_layers: int, web: str, n_steps: int, decim: int, dt: float, psi: float,
                phi: float, L: float, dx: float) -> dict:
    """Advance copies of the kernel's arrays n_steps (instantaneous samples every decim steps);
    returns them. ``arrays`` as built by workbench.engine.modal_rails.kernel_arrays."""
    if web == "discrete":
        raise NotImplementedError("numpy_batched: discrete web not implemented (benchmark baseline only)")
    a = {k: np.array(v, copy=True) for k, v in arrays.items()}
    veh, vpar, rail, rpar, supp, scal = a["veh"], a["vpar"], a["rail"], a["rpar"], a["supp"], a["scal"]
    aug, apar, atab, cres = a["aug"], a["apar"], a["atab"], a["cres"]
    V, _, _, nm = rail.shape
    ns = supp.shape[3]
    p = n_layers - 1
    corr = bool(np.any(atab))
    # folded sleeper table: mode k -> column fold_idx[k] with sign; T[i, c] = sin((c+1) pi (i+1/2)/Ns)
    idx, sign = a["fold_idx"], a["fold_sign"]
    keep = idx >= 0
    fold = sp.csr_matrix((sign[keep], (np.nonzero(keep)[0], idx[keep])), shape=(nm, ns))   # [NM, Ns]
    T = np.sin(np.pi * np.outer(np.arange(ns) + 0.5, np.arange(1, ns + 1)) / ns)          # [Ns, Ns]
    norm = np.stack([scal[:, LY.SC_NORM0], scal[:, LY.SC_NORM1]], axis=1)                 # [V, 2]
    norm0, norm_p = norm[:, 0:1], norm[:, p:p + 1]
    kqq, kqr, krr, cq, minv = (rpar[:, i] for i in (LY.RP_KQQ, LY.RP_KQR, LY.RP_KRR, LY.RP_CQ, LY.RP_MINV))
    Kv, Cv = vpar[:, LY.VP_K:LY.VP_K + 10], vpar[:, LY.VP_C:LY.VP_C + 10]
    inv_m, grav = vpar[:, LY.VP_INV_M], vpar[:, LY.VP_GRAV]
    col = {k: scal[:, [i]] for k, i in (("kp", LY.SC_KP), ("cp", LY.SC_CP), ("kb", LY.SC_KB), ("cb", LY.SC_CB),
                                        ("ksh", LY.SC_KSH), ("csh", LY.SC_CSH), ("kf", LY.SC_KF), ("cf", LY.SC_CF),
                                        ("ms", LY.SC_MS_INV), ("mb", LY.SC_MB_INV), ("khh", LY.SC_W_KHH),
                                        ("khf", LY.SC_W_KHF), ("kff", LY.SC_W_KFF), ("chh", LY.SC_W_CHH),
                                        ("chf", LY.SC_W_CHF), ("cff", LY.SC_W_CFF))}
    G, speed = scal[:, [LY.SC_G]], scal[:, [LY.SC_SPEED]]
    ls = scal[0, LY.SC_LS]
    n_tab = atab.shape[2] - 1
    sp_set = aug.shape[2] - 1                      # the pad layer's static-correction set
    vi = np.arange(V)[:, None, None]
    v2 = np.arange(V)[:, None]
    eta_r, eta_w = a["eta_r"], a["eta_w"]
    n_x, n_w = eta_r.shape[1], eta_w.shape[2]
    obs_sin, obs_sl, obs_psi = a["obs_sin"], a["obs_sl"], a["obs_psi"]
    c1 = (0.5 + psi) * dt * dt
    c2 = psi * dt * dt
    d1 = (1.0 + phi) * dt
    d2 = phi * dt
    flat = [x.reshape(V, 4, -1) for x in (veh, rail, supp, aug)]
    st = {}

    def step(t: float) -> None:
        xw = a["wheel_x0"] + speed * t                                        # [V, 4]
        ph = np.exp(1j * np.pi * xw / L)[:, :, None]                         # [V, 4, 1]
        e = np.cumprod(np.broadcast_to(ph, (V, 4, nm)), axis=2)              # exp(i k pi x / L), k = 1..NM
        Sw = e.imag                                                           # [V, 4, NM]
        q = rail[:, :, 0::2]                                                  # [V, 4, nL, NM] view
        r = rail[:, :, 1::2]
        # rail at the sleepers (pad layer): folded modes (+ static correction), one GEMM for d and v
        g = (fold.T @ q[:, X:VEL + 1, p].reshape(2 * V, nm).T).T.reshape(V, 2, ns)
        if corr:
            g += (apar[:, LY.AP_SL, sp_set][:, None] * aug[:, X:VEL + 1, sp_set]) / norm_p[:, :, None]
        w = norm_p[:, :, None] * (g.reshape(2 * V, ns) @ T.T).reshape(V, 2, ns)
        zs, vs, zb, vb = supp[:, X, 0], supp[:, VEL, 0], supp[:, X, 1], supp[:, VEL, 1]
        fp = col["kp"] * (w[:, 0] - zs) + col["cp"] * (w[:, 1] - vs)
        fb = col["kb"] * (zs - zb) + col["cb"] * (vs - vb)
        dz = np.zeros_like(zb)
        dv = np.zeros_like(vb)
        dz[:, 1:] += zb[:, 1:] - zb[:, :-1]
        dz[:, :-1] += zb[:, :-1] - zb[:, 1:]
        dv[:, 1:] += vb[:, 1:] - vb[:, :-1]
        dv[:, :-1] += vb[:, :-1] - vb[:, 1:]
        supp[:, ACC, 0] = (fp - fb) * col["ms"]
        supp[:, ACC, 1] = (fb - col["ksh"] * dz - col["csh"] * dv - col["kf"] * zb - col["cf"] * vb) * col["mb"]
        h = (-fp) @ T                                                         # [V, Ns] load projection
        # static-correction shapes at the wheels (set 0 on the head), sines from the same product
        wr = norm0 * np.einsum("vjk,vk->vj", Sw, q[:, X, 0])
        if corr:
            u = np.mod(xw / ls, 1.0) * n_tab
            it = np.minimum(np.floor(u).astype(int), n_tab - 1)
            fr = (u - it)[:, :, None]

            def shapes(row):                                                  # [V, 4, Ns]
                # table points as contiguous rows of Ns (atab [V, rows, n_tab + 1, Ns]): each gather copies whole rows
                A = atab[v2, row, it] * (1 - fr) + atab[v2, row, it + 1] * fr
                B = atab[v2, row + 1, it] * (1 - fr) + atab[v2, row + 1, it + 1] * fr
                return Sw[:, :, :ns] * A + e.real[:, :, :ns] * B
            psi_w = shapes(0)                                                 # set 0 on the head
            psi_foot = [shapes((b * n_layers + 1) * 2) for b in range(aug.shape[2])] if n_layers == 2 else []
            wr += np.einsum("vjc,vc->vj", psi_w, aug[:, X, 0])
            uc = xw / (ls / n_tab)
            ic = np.floor(uc).astype(int)
            inside_c = (uc >= 0) & (uc < cres.shape[1] - 1)
            ic = np.clip(ic, 0, cres.shape[1] - 2)
            frc = uc - ic
            c_rem = np.where(inside_c, cres[vi[:, :, 0], ic] * (1 - frc) + cres[vi[:, :, 0], ic + 1] * frc, 0.0)
        else:
            c_rem = np.zeros((V, 4))
        ur = (xw - scal[:, [LY.SC_ETA_X0]]) / dx
        ir = np.floor(ur).astype(int)
        inside = (ur >= 0) & (ur < n_x - 1)
        ir = np.clip(ir, 0, n_x - 2)
        frr = ur - ir
        eta = np.where(inside, eta_r[vi[:, :, 0], ir] * (1 - frr) + eta_r[vi[:, :, 0], ir + 1] * frr, 0.0)
        uw = np.mod(speed[:, 0] * t / scal[:, LY.SC_WHEEL_DS], n_w - 1)
        iw = np.minimum(np.floor(uw).astype(int), n_w - 2)
        frw = (uw - iw)[:, None]
        eta += eta_w[np.arange(V), :, iw] * (1 - frw) + eta_w[np.arange(V), :, iw + 1] * frw
        P = contact_force(veh[:, X, 6:] - wr - eta, G, c_rem)                 # [V, 4]
        # modal accelerations
        f = -kqq * q[:, X] - kqr * r[:, X] - cq * q[:, VEL]                   # [V, nL, NM]
        f[:, 0] += norm0 * np.einsum("vj,vjk->vk", P, Sw)
        f[:, p] += norm_p * (h[:, idx] * sign)
        if web == "continuous":
            qh, qf, vh, vf = q[:, X, 0], q[:, X, 1], q[:, VEL, 0], q[:, VEL, 1]
            f[:, 0] += -col["khh"] * qh + col["khf"] * qf - col["chh"] * vh + col["chf"] * vf
            f[:, 1] += col["khf"] * qh - col["kff"] * qf + col["chf"] * vh - col["cff"] * vf
        q[:, ACC] = f * minv
        r[:, ACC] = -kqr * q[:, X] - krr * r[:, X]
        if corr:
            fa = -apar[:, LY.AP_W2] * aug[:, X] - apar[:, LY.AP_C] * aug[:, VEL]
            fa[:, sp_set] += apar[:, LY.AP_SL, sp_set] * h
            fa[:, 0] += np.einsum("vj,vjc->vc", P, psi_w)
            aug[:, ACC] = fa
        fv = grav - (Kv @ veh[:, X, :, None])[:, :, 0] - (Cv @ veh[:, VEL, :, None])[:, :, 0]
        fv[:, 6:] -= P
        veh[:, ACC] = fv * inv_m
        st.update(P=P, Sw=Sw, wr=wr, fp=fp, psi_w=psi_w if corr else None, psi_foot=psi_foot if corr else [])

    def record(k: int) -> None:
        a["o_force"][:, k] = st["P"]
        a["o_veh"][:, k] = veh[:, :3]
        q = rail[:, :, 0::2]
        a["o_wr"][:, k, LY.WR_DISP] = st["wr"]
        acc = norm0 * np.einsum("vjk,vk->vj", st["Sw"], q[:, ACC, 0])
        if corr:
            acc += np.einsum("vjc,vc->vj", st["psi_w"], aug[:, ACC, 0])
        a["o_wr"][:, k, LY.WR_ACC] = acc
        if n_layers == 2:
            foot = norm[:, 1:2] * np.einsum("vjk,vk->vj", st["Sw"], q[:, X, 1])
            for b, pf in enumerate(st["psi_foot"]):
                foot += np.einsum("vjc,vc->vj", pf, aug[:, X, b])
            a["o_wr"][:, k, LY.WR_REL] = st["wr"] - foot
        for layer in range(n_layers):
            d = norm[:, layer:layer + 1] * (q[:, X, layer] @ obs_sin.T)
            ac = norm[:, layer:layer + 1] * (q[:, ACC, layer] @ obs_sin.T)
            if corr:
                for b in range(aug.shape[2]):
                    d += np.einsum("voc,vc->vo", obs_psi[:, b * n_layers + layer], aug[:, X, b])
                    ac += np.einsum("voc,vc->vo", obs_psi[:, b * n_layers + layer], aug[:, ACC, b])
            a["o_obs"][:, k, 0, layer] = d
            a["o_obs"][:, k, 1, layer] = ac
        a["o_pad"][:, k] = st["fp"][:, obs_sl]

    step(0.0)
    for s in flat:
        s[:, AP] = s[:, ACC]
    record(0)
    for n in range(1, n_steps + 1):
        for s in flat:                              # Zhai predictor, in place on each state block
            s[:, X] += dt * s[:, VEL] + c1 * s[:, ACC] - c2 * s[:, AP]
            s[:, VEL] += d1 * s[:, ACC] - d2 * s[:, AP]
            s[:, AP] = s[:, ACC]
        step(n * dt)
        if n % decim == 0:
            record(n // decim)
    return a
