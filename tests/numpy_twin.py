"""NumPy twins of the Taichi time loop, used only by tests and benchmarks.

``run_twin``: the same per-element equations as the kernel, vectorised over variants, but with
full (unfolded) sleeper-mode matrices from np.sin and direct np.sin at the wheels (no folding,
no sine recurrence); the static-correction shapes at the wheels by workbench.model.rail_residual's table
evaluation and their sleeper values from the unfolded sines. ``run_assembled``: an independent formulation from the assembled dense
matrices, M x'' = F_g - K x - C x' - B(t)^T P, for small problems.
"""

from __future__ import annotations

import numpy as np

from kernels import layout as LY
from workbench.model.contact import contact_force
from workbench.model.rail_residual import shapes_from_tables


def _interp(tab: np.ndarray, x: np.ndarray, x0: np.ndarray, dx: float) -> np.ndarray:
    """tab [V, n], x [V, J] -> [V, J], zero outside (as the kernel)."""
    n = tab.shape[1]
    u = (x - x0[:, None]) / dx
    i = np.floor(u).astype(int)
    inside = (u >= 0) & (u < n - 1)
    i = np.clip(i, 0, n - 2)
    fr = u - i
    rows = np.arange(tab.shape[0])[:, None]
    val = tab[rows, i] * (1 - fr) + tab[rows, i + 1] * fr
    return np.where(inside, val, 0.0)


def _interp_wheel(tab: np.ndarray, s: np.ndarray, ds: np.ndarray) -> np.ndarray:
    """tab [V, 4, n] over one revolution (periodic), s [V], ds [V] -> [V, 4]."""
    n = tab.shape[2]
    u = np.mod(s / ds, n - 1)
    i = np.minimum(np.floor(u).astype(int), n - 2)
    fr = u - i
    V = tab.shape[0]
    return tab[np.arange(V), :, i] * (1 - fr)[:, None] + tab[np.arange(V), :, i + 1] * fr[:, None]


def run_twin(arrays: dict, n_layers: int, web: str, n_steps: int, decim: int, dt: float, psi: float, phi: float,
             L: float, dx: float, sleeper_x_m: np.ndarray) -> dict:
    """Advance copies of the kernel's input arrays n_steps with plain NumPy; returns them."""
    a = {k: np.array(v, copy=True) for k, v in arrays.items()}
    veh, vpar, rail, rpar, supp, scal = a["veh"], a["vpar"], a["rail"], a["rpar"], a["supp"], a["scal"]
    V, _, _, nm = rail.shape
    ns = supp.shape[3]
    k = np.arange(1, nm + 1)
    S = np.sin(np.pi * np.outer(sleeper_x_m, k) / L)            # [Ns, NM]
    obs_sin = a["obs_sin"]
    p = n_layers - 1
    norm = np.stack([scal[:, LY.SC_NORM0], scal[:, LY.SC_NORM1]], axis=1)[:, :n_layers]   # [V, nL]
    K, C = vpar[:, LY.VP_K:LY.VP_K + 10], vpar[:, LY.VP_C:LY.VP_C + 10]
    inv_m, grav = vpar[:, LY.VP_INV_M], vpar[:, LY.VP_GRAV]
    G = scal[:, LY.SC_G]
    kqq, kqr, krr, cq = rpar[:, LY.RP_KQQ], rpar[:, LY.RP_KQR], rpar[:, LY.RP_KRR], rpar[:, LY.RP_CQ]
    minv = rpar[:, LY.RP_MINV]
    aug, apar, atab, cres = a["aug"], a["apar"], a["atab"], a["cres"]
    n_sets = aug.shape[2]
    sp = n_sets - 1
    T = S[:, :ns]                                                  # [Ns, Ns] sin(c' pi x_i / L)
    ls = scal[0, LY.SC_LS]
    x_c = np.arange(cres.shape[1]) * ls / (atab.shape[2] - 1)

    def shapes(row: int, xw: np.ndarray) -> np.ndarray:
        """[V, J, Ns] shapes of one table row pair at positions xw [V, J]."""
        return np.stack([shapes_from_tables(np.swapaxes(atab[v, row:row + 2], 1, 2), L, ls, xw[v]) for v in range(V)])
    X, Vv, A, AP = LY.STATE_X, LY.STATE_V, LY.STATE_A, LY.STATE_AP
    q = rail[:, :, 0::2]   # views [V, 4, nL, NM]
    r = rail[:, :, 1::2]
    pad_f = np.zeros((V, ns))
    P = np.zeros((V, 4))
    diag = a["diag"]

    def forces(t: float) -> np.ndarray:
        nonlocal pad_f, P
        xw = a["wheel_x0"] + scal[:, LY.SC_SPEED][:, None] * t          # [V, 4]
        Sw = np.sin(np.pi * xw[:, :, None] * k[None, None, :] / L)       # [V, 4, NM]
        Pw = shapes(0, xw)                                               # [V, 4, Ns] set 0 on the head
        w_p = norm[:, p, None] * (q[:, X, p] @ S.T) + (apar[:, LY.AP_SL, sp] * aug[:, X, sp]) @ T.T   # [V, Ns]
        wv_p = norm[:, p, None] * (q[:, Vv, p] @ S.T) + (apar[:, LY.AP_SL, sp] * aug[:, Vv, sp]) @ T.T
        zs, vs, zb, vb = supp[:, X, 0], supp[:, Vv, 0], supp[:, X, 1], supp[:, Vv, 1]
        fp = scal[:, [LY.SC_KP]] * (w_p - zs) + scal[:, [LY.SC_CP]] * (wv_p - vs)
        fb = scal[:, [LY.SC_KB]] * (zs - zb) + scal[:, [LY.SC_CB]] * (vs - vb)
        dz = np.zeros_like(zb)
        dv = np.zeros_like(vb)
        dz[:, 1:] += zb[:, 1:] - zb[:, :-1]
        dz[:, :-1] += zb[:, :-1] - zb[:, 1:]
        dv[:, 1:] += vb[:, 1:] - vb[:, :-1]
        dv[:, :-1] += vb[:, :-1] - vb[:, 1:]
        fsh = scal[:, [LY.SC_KSH]] * dz + scal[:, [LY.SC_CSH]] * dv
        fsub = scal[:, [LY.SC_KF]] * zb + scal[:, [LY.SC_CF]] * vb
        supp[:, A, 0] = (fp - fb) * scal[:, [LY.SC_MS_INV]]
        supp[:, A, 1] = (fb - fsh - fsub) * scal[:, [LY.SC_MB_INV]]
        pad_f = fp
        load_p = -fp
        load_h = np.zeros_like(fp)
        if web == "discrete":
            w_h = norm[:, 0, None] * (q[:, X, 0] @ S.T) + (apar[:, LY.AP_SL, 0] * aug[:, X, 0]) @ T.T
            wv_h = norm[:, 0, None] * (q[:, Vv, 0] @ S.T) + (apar[:, LY.AP_SL, 0] * aug[:, Vv, 0]) @ T.T
            fw = scal[:, [LY.SC_W_KD]] * (w_h - w_p) + scal[:, [LY.SC_W_CD]] * (wv_h - wv_p)
            load_p = load_p + fw
            load_h = -fw
        w_wheel = norm[:, 0, None] * np.einsum("vjk,vk->vj", Sw, q[:, X, 0]) + np.einsum("vjc,vc->vj", Pw, aug[:, X, 0])
        eta = _interp(a["eta_r"], xw, scal[:, LY.SC_ETA_X0], dx) \
            + _interp_wheel(a["eta_w"], scal[:, LY.SC_SPEED] * t, scal[:, LY.SC_WHEEL_DS])
        delta = veh[:, X, 6:] - w_wheel - eta
        c_rem = np.stack([np.interp(xw[v], x_c, cres[v]) for v in range(V)])
        P = contact_force(delta, G[:, None], c_rem)
        f = -kqq * q[:, X] - kqr * r[:, X] - cq * q[:, Vv]                 # [V, nL, NM]
        f[:, 0] += norm[:, 0, None] * np.einsum("vj,vjk->vk", P, Sw)
        f[:, p] += norm[:, p, None] * (load_p @ S)
        if web == "discrete":
            f[:, 0] += norm[:, 0, None] * (load_h @ S)
        if web == "continuous":
            qh, qf, vh, vf = q[:, X, 0], q[:, X, 1], q[:, Vv, 0], q[:, Vv, 1]
            sc = lambda i: scal[:, [i]]  # noqa: E731
            f[:, 0] += -sc(LY.SC_W_KHH) * qh + sc(LY.SC_W_KHF) * qf - sc(LY.SC_W_CHH) * vh + sc(LY.SC_W_CHF) * vf
            f[:, 1] += sc(LY.SC_W_KHF) * qh - sc(LY.SC_W_KFF) * qf + sc(LY.SC_W_CHF) * vh - sc(LY.SC_W_CFF) * vf
        q[:, A] = f * minv
        r[:, A] = -kqr * q[:, X] - krr * r[:, X]
        fa = -apar[:, LY.AP_W2] * aug[:, X] - apar[:, LY.AP_C] * aug[:, Vv]          # [V, nS, Ns]
        fa[:, sp] += apar[:, LY.AP_SL, sp] * (load_p @ T)
        if web == "discrete":
            fa[:, 0] += apar[:, LY.AP_SL, 0] * (load_h @ T)
        fa[:, 0] += np.einsum("vj,vjc->vc", P, Pw)
        aug[:, A] = fa
        fv = grav - np.einsum("vij,vj->vi", K, veh[:, X]) - np.einsum("vij,vj->vi", C, veh[:, Vv])
        fv[:, 6:] -= P
        veh[:, A] = fv * inv_m
        return Sw, Pw, xw

    def record(idx: int, Sw: np.ndarray, Pw: np.ndarray, xw: np.ndarray) -> None:
        a["o_force"][:, idx] = P
        a["o_veh"][:, idx] = veh[:, :3]
        wd = norm[:, 0, None] * np.einsum("vjk,vk->vj", Sw, q[:, X, 0]) + np.einsum("vjc,vc->vj", Pw, aug[:, X, 0])
        c_rem = np.stack([np.interp(xw[v], x_c, cres[v]) for v in range(V)])
        a["o_wr"][:, idx, LY.WR_DISP] = wd + c_rem * P         # with the local deflection the shapes miss
        a["o_wr"][:, idx, LY.WR_ACC] = norm[:, 0, None] * np.einsum("vjk,vk->vj", Sw, q[:, A, 0]) \
            + np.einsum("vjc,vc->vj", Pw, aug[:, A, 0])
        if n_layers == 2:
            foot = norm[:, 1, None] * np.einsum("vjk,vk->vj", Sw, q[:, X, 1])
            for b in range(n_sets):
                foot = foot + np.einsum("vjc,vc->vj", shapes((b * n_layers + 1) * 2, xw), aug[:, X, b])
            crel = a["crel"]
            c_rel = np.stack([np.interp(xw[v], x_c, crel[v]) for v in range(V)])
            a["o_wr"][:, idx, LY.WR_REL] = wd - foot + c_rel * P      # the local part's head-minus-foot share
        op = a["obs_psi"]
        for layer in range(n_layers):
            d = norm[:, layer, None] * (q[:, X, layer] @ obs_sin.T)
            ac = norm[:, layer, None] * (q[:, A, layer] @ obs_sin.T)
            for b in range(n_sets):
                d = d + np.einsum("voc,vc->vo", op[:, b * n_layers + layer], aug[:, X, b])
                ac = ac + np.einsum("voc,vc->vo", op[:, b * n_layers + layer], aug[:, A, b])
            a["o_obs"][:, idx, 0, layer] = d
            a["o_obs"][:, idx, 1, layer] = ac
        a["o_pad"][:, idx] = pad_f[:, a["obs_sl"]]

    def zhai(st: np.ndarray) -> None:
        st[:, X] += st[:, Vv] * dt + (0.5 + psi) * st[:, A] * dt * dt - psi * st[:, AP] * dt * dt
        st[:, Vv] += (1 + phi) * st[:, A] * dt - phi * st[:, AP] * dt
        st[:, AP] = st[:, A]

    def losses(n: int) -> None:
        for j in range(4):
            out = P[:, j] <= 0.0
            bit = 1 << j
            diag[:, LY.DG_LOSS_STEPS + j] += out
            new = out & ((diag[:, LY.DG_LOSS_FLAGS] & bit) == 0)
            diag[:, LY.DG_LOSS_EVENTS + j] += new
            diag[:, LY.DG_LOSS_FLAGS] = np.where(out, diag[:, LY.DG_LOSS_FLAGS] | bit, diag[:, LY.DG_LOSS_FLAGS] & ~bit)

    out = forces(0.0)
    for st in (veh, rail, supp, aug):
        st[:, AP] = st[:, A]
    losses(0)
    record(0, *out)
    for n in range(1, n_steps + 1):
        for st in (veh, rail, supp, aug):
            zhai(st)
        out = forces(n * dt)
        losses(n)
        if n % decim == 0:
            record(n // decim, *out)
    return a


def run_assembled(model, static, M: np.ndarray, K: np.ndarray, C: np.ndarray, tables, v: int,
                  n_steps: int, dt: float, psi: float = 0.5, phi: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Independent reference from the assembled matrices; returns (contact forces [n+1, 4], x_final)."""
    from workbench.inputs.excitation import rail_irregularity_at, wheel_irregularity_at
    free = model.free_mask()
    Mf = M[free]
    Kf = K[np.ix_(free, free)]
    Cf = C[np.ix_(free, free)]
    F = np.zeros(model.n_dof)
    F[:10] = model.veh.gravity
    Ff = F[free]
    x = static.x[free].copy()
    xd = np.zeros_like(x)
    speed = model.cfg.run.speed_m_per_s
    G = model.G_m_per_N2_3

    def acc(t: float, x: np.ndarray, xd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xw = model.wheel_x0_m + speed * t
        B = model.contact_vectors(xw)[:, free]
        eta = rail_irregularity_at(tables, v, xw) + wheel_irregularity_at(tables, v, speed * t)
        P = contact_force(B @ x - eta, G, model.contact_compliance_m_per_N(xw))
        return (Ff - Kf @ x - Cf @ xd - B.T @ P) / Mf, P

    a, P = acc(0.0, x, xd)
    ap = a.copy()
    out = [P]
    for n in range(1, n_steps + 1):
        x = x + xd * dt + (0.5 + psi) * a * dt * dt - psi * ap * dt * dt
        xd = xd + (1 + phi) * a * dt - phi * ap * dt
        ap = a
        a, P = acc(n * dt, x, xd)
        out.append(P)
    full = np.zeros(model.n_dof)
    full[free] = x
    return np.array(out), full
