"""Batched vehicle-track time loop on an assembled sparse linear system (FE rails).

M x'' = F_g - K x - C x' - sum_j P_j b_j(t): K and C in CSR (pattern shared by all variants,
values per variant), M diagonal (HRZ-lumped FE rail), the vehicle and the supports inside K and
C; b_j(t) = e_wheel_j - N(x_wj(t)) with the shape functions of the head element under wheel j: IIE
(two-node Timoshenko) or Hermite (Euler) on (w1, psi1, w2, psi2), or the Lagrange basis on the
5 GLL nodes of an order-4 spectral element (w of its nodes). Same Zhai integrator, contact law,
excitation tables and outputs as kernels.modal_vtcd.

Array layouts (f64 unless noted)::

    st        [V, 4, n]          x (m | rad), v, a, a_prev of every DOF (the two acceleration rows
                                 take turns inside a launch and are in this order between
                                 launches: advance)
    inv_m     [V, n]             1 / mass (0 for fixed DOFs)
    grav      [V, n]             gravity force, N
    kval      [V, nnz]           CSR values of K (N/m ..) on the pattern indptr [n + 1], indices [nnz]
                                 int32 (shared by all variants)
    cval      [V, nnz_c]         CSR values of C (N s/m ..) on its own pattern c_indptr [n + 1],
                                 c_indices [nnz_c] int32 (the supports' dampers: ~10 % of K's)
    cint      [V, n_eb (n_i + 1)]  load-point correction of element k of a bay (k = e mod n_eb) at
                                 xi = i / n_i, in series with Hertz, m/N
    fsc       [V, 9]             G, element kind (0 two-node, 1 spectral), speed, eta_x0, wheel_ds,
                                 element length le, Phi of the head elements, first DOF of the head
                                 layer, n_eb
    wheel_x0  [V, 4]             rail coordinate of each wheel at t = 0, m
    eta_r [V, n_x], eta_w [V, 4, n_w]   excitation tables (see workbench.inputs.excitation)
    obs_dof   [n_layers, n_obs] int32   w DOF of each layer at the observation points (nodes)
    pad_dof   [n_obs_sl, 2] int32       (rail w DOF, sleeper DOF) of the observation sleepers
    pad_kc    [V, 2]             pad stiffness N/m and damping N s/m
    wheel_scr [V, 3, 4], diag [V, 10] int32, outputs as in modal_vtcd
"""

import functools
import math

import taichi as ti

from .contact import contact_force
from .diagnostics import check_vehicle_state, step_samples
from .integrator import zhai_predict
from .layout import (DG_STATUS, FS_ETA_X0, FS_G, FS_HEAD0, FS_KIND, FS_LE, FS_NEB, FS_PHI, FS_SPEED,
                     FS_WHEEL_DS, STATE_A, STATE_AP, STATE_V, STATE_X, WR_ACC, WR_DISP, WR_REL, WS_DELTA,
                     WS_LOCAL, WS_P, WS_X)
from .modal_vtcd import F64_2, F64_3, F64_4, F64_5, I32_1, I32_2, table_1d, table_wheel



@ti.func
def iie_w_shape(xi: ti.f64, le: ti.f64, phi: ti.f64):
    """IIE deflection shape functions (workbench.model.fe_rail.iie_shape) at xi in [0, 1]."""
    mu = 1.0 / (1.0 + phi)
    x2 = xi * xi
    x3 = x2 * xi
    return ti.Vector([mu * (2 * x3 - 3 * x2 - phi * xi + 1 + phi),
                      mu * le * (x3 - (2 + phi / 2) * x2 + (1 + phi / 2) * xi),
                      mu * (-2 * x3 + 3 * x2 + phi * xi),
                      mu * le * (x3 - (1 - phi / 2) * x2 - (phi / 2) * xi)])


# GLL nodes of the order-4 spectral element on [0, 1] (workbench.model.fe_rail.gll_nodes(4))
_G1 = 0.5 * (1.0 - (3.0 / 7.0) ** 0.5)
GLL4 = (0.0, _G1, 0.5, 1.0 - _G1, 1.0)
# barycentric weights 1 / prod_{k != j} (x_j - x_k) of the Lagrange basis on GLL4
GLL4_W = tuple(1.0 / math.prod(GLL4[j] - GLL4[k] for k in range(5) if k != j) for j in range(5))
N_SHAPE = 5            # shape values per element: 4 (two-node, the 5th is 0) or 5 (spectral)


@ti.func
def gll4_w_shape(xi: ti.f64):
    """Lagrange basis on the 5 GLL nodes at xi in [0, 1] (workbench.model.fe_rail.lagrange_basis):
    l_j(xi) = w_j prod_{k != j} (xi - x_k), w_j = GLL4_W[j]."""
    d = ti.Vector([xi - GLL4[k] for k in ti.static(range(5))], dt=ti.f64)
    return ti.Vector([GLL4_W[0] * d[1] * d[2] * d[3] * d[4], GLL4_W[1] * d[0] * d[2] * d[3] * d[4],
                      GLL4_W[2] * d[0] * d[1] * d[3] * d[4], GLL4_W[3] * d[0] * d[1] * d[2] * d[4],
                      GLL4_W[4] * d[0] * d[1] * d[2] * d[3]], dt=ti.f64)


@ti.func
def head_element(v: ti.i32, x: ti.f64, fsc: ti.template(), n_nodes: ti.i32):
    """(first DOF, DOF stride, shape values [5], xi, element index) of the head element under rail
    coordinate x: two-node elements interpolate (w1, psi1, w2, psi2) (stride 1, 5th value 0),
    spectral ones the w of their 5 nodes (stride 2)."""
    le = fsc[v, FS_LE]
    N = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0], dt=ti.f64)
    d0 = 0
    stride = 1
    e = 0
    xi = 0.0
    if fsc[v, FS_KIND] > 0.5:
        e = ti.min(ti.max(ti.cast(ti.floor(x / le), ti.i32), 0), (n_nodes - 1) // 4 - 1)
        xi = x / le - e
        N = gll4_w_shape(xi)
        d0 = ti.cast(fsc[v, FS_HEAD0], ti.i32) + 8 * e
        stride = 2
    else:
        e = ti.min(ti.max(ti.cast(ti.floor(x / le), ti.i32), 0), n_nodes - 2)
        xi = x / le - e
        n4 = iie_w_shape(xi, le, fsc[v, FS_PHI])
        for a in ti.static(range(4)):
            N[a] = n4[a]
        d0 = ti.cast(fsc[v, FS_HEAD0], ti.i32) + 2 * e
    return d0, stride, N, xi, e


@ti.func
def interior_compliance(v: ti.i32, cint: ti.template(), fsc: ti.template(), xi: ti.f64, e: ti.i32) -> ti.f64:
    """Load-point correction of element e at xi (linear in its bay position's table), in series with Hertz."""
    neb = ti.cast(fsc[v, FS_NEB], ti.i32)
    n = cint.shape[1] // neb - 1
    k = e % neb
    u = ti.min(ti.max(xi, 0.0), 1.0) * n
    i = ti.min(ti.cast(ti.floor(u), ti.i32), n - 1)
    fr = u - i
    return cint[v, k * (n + 1) + i] * (1.0 - fr) + cint[v, k * (n + 1) + i + 1] * fr


@functools.cache
def build_kernels(n_layers: int, lanes: int = 1):
    """Return the advance kernel for FE rails with n_layers beam layers: its launch from n0 = -1
    is the start (accelerations at t = 0, Zhai's A_{-1} = A_0, sample 0), as in kernels.modal_vtcd.
    ``lanes``: loop iterations per variant, lane 0 working (kernels.layout.CPU_TASK_ITERATIONS on
    the CPU: one task per variant)."""

    @ti.func
    def accelerations(v: ti.i32, t: ti.f64, st: ti.template(), inv_m: ti.template(), grav: ti.template(),
                      kval: ti.template(), cval: ti.template(), indptr: ti.template(), indices: ti.template(),
                      c_indptr: ti.template(), c_indices: ti.template(), fsc: ti.template(), wheel_x0: ti.template(), eta_r: ti.template(), eta_w: ti.template(),
                      wheel_scr: ti.template(), cint: ti.template(), n_nodes: ti.i32, dx: ti.f64, row_a: ti.i32):
        """Forces and accelerations at time t [s]; the accelerations go to state row row_a (STATE_A
        or STATE_AP: the rows take turns inside a launch, advance)."""
        n = st.shape[2]
        for i in range(n):
            f = grav[v, i]
            for p in range(indptr[i], indptr[i + 1]):
                f -= kval[v, p] * st[v, STATE_X, indices[p]]
            for p in range(c_indptr[i], c_indptr[i + 1]):
                f -= cval[v, p] * st[v, STATE_V, c_indices[p]]
            st[v, row_a, i] = f
        speed = fsc[v, FS_SPEED]
        s = speed * t
        for j in range(4):                # a runtime loop over the wheels: one copy of its code per kernel
            xw = wheel_x0[v, j] + speed * t
            wheel_scr[v, WS_X, j] = xw
            d0, stride, N, xi, e = head_element(v, xw, fsc, n_nodes)
            na = 5 if stride == 2 else 4
            w = 0.0
            for a in ti.static(range(N_SHAPE)):
                if a < na:
                    w += N[a] * st[v, STATE_X, d0 + a * stride]
            eta = table_1d(eta_r, v, xw, fsc[v, FS_ETA_X0], dx) + table_wheel(eta_w, v, j, s, fsc[v, FS_WHEEL_DS])
            delta = st[v, STATE_X, 6 + j] - w - eta
            c_int = interior_compliance(v, cint, fsc, xi, e)
            P = contact_force(delta, fsc[v, FS_G], c_int)
            wheel_scr[v, WS_DELTA, j] = delta
            wheel_scr[v, WS_P, j] = P
            wheel_scr[v, WS_LOCAL, j] = c_int * P      # the rail's deflection the element's shapes miss
            st[v, row_a, 6 + j] = st[v, row_a, 6 + j] - (P)
            for a in ti.static(range(N_SHAPE)):
                if a < na:
                    st[v, row_a, d0 + a * stride] = st[v, row_a, d0 + a * stride] + (P * N[a])
        for i in range(n):
            st[v, row_a, i] = st[v, row_a, i] * inv_m[v, i]

    @ti.func
    def record(v: ti.i32, idx: ti.i32, w: ti.f64, st: ti.template(), fsc: ti.template(), obs_dof: ti.template(),
               pad_dof: ti.template(), pad_kc: ti.template(), wheel_scr: ti.template(), o_force: ti.template(),
               o_veh: ti.template(), o_wr: ti.template(), o_obs: ti.template(), o_pad: ti.template(), n_nodes: ti.i32,
               row_a: ti.i32):
        """Adds w times this step's outputs to output sample idx; accelerations from row row_a."""
        for i in range(10):
            o_veh[v, idx, 0, i] = o_veh[v, idx, 0, i] + (w * (st[v, STATE_X, i]))
            o_veh[v, idx, 1, i] = o_veh[v, idx, 1, i] + (w * (st[v, STATE_V, i]))
            o_veh[v, idx, 2, i] = o_veh[v, idx, 2, i] + (w * (st[v, row_a, i]))
        for j in range(4):                # a runtime loop over the wheels: one copy of its code per kernel
            d0, stride, N, _, _ = head_element(v, wheel_scr[v, WS_X, j], fsc, n_nodes)
            na = 5 if stride == 2 else 4
            wd = 0.0
            wa = 0.0
            wf = 0.0
            for a in ti.static(range(N_SHAPE)):
                if a < na:
                    wd += N[a] * st[v, STATE_X, d0 + a * stride]
                    wa += N[a] * st[v, row_a, d0 + a * stride]
                    if ti.static(n_layers == 2):
                        wf += N[a] * st[v, STATE_X, d0 + 2 * n_nodes + a * stride]
            o_force[v, idx, j] = o_force[v, idx, j] + (w * (wheel_scr[v, WS_P, j]))
            o_wr[v, idx, WR_DISP, j] = o_wr[v, idx, WR_DISP, j] + (w * (wd + wheel_scr[v, WS_LOCAL, j]))   # the whole deflection
            o_wr[v, idx, WR_ACC, j] = o_wr[v, idx, WR_ACC, j] + (w * (wa))
            o_wr[v, idx, WR_REL, j] = o_wr[v, idx, WR_REL, j] + (w * (wd + wheel_scr[v, WS_LOCAL, j] - wf))   # the local part is the head's
        for layer in ti.static(range(n_layers)):
            for o in range(obs_dof.shape[1]):
                o_obs[v, idx, 0, layer, o] = o_obs[v, idx, 0, layer, o] + (w * (st[v, STATE_X, obs_dof[layer, o]]))
                o_obs[v, idx, 1, layer, o] = o_obs[v, idx, 1, layer, o] + (w * (st[v, row_a, obs_dof[layer, o]]))
        for m in range(pad_dof.shape[0]):
            r, sl = pad_dof[m, 0], pad_dof[m, 1]
            o_pad[v, idx, m] = o_pad[v, idx, m] + (w * (pad_kc[v, 0] * (st[v, STATE_X, r] - st[v, STATE_X, sl]) + pad_kc[v, 1] * (st[v, STATE_V, r] - st[v, STATE_V, sl])))

    @ti.kernel
    def advance(n0: ti.i32, count: ti.i32, decim: ti.i32, out_mean: ti.i32, dt: ti.f64, psi: ti.f64, phi: ti.f64,
                st: F64_3, inv_m: F64_2, grav: F64_2, kval: F64_2, cval: F64_2, indptr: I32_1, indices: I32_1,
                c_indptr: I32_1, c_indices: I32_1, fsc: F64_2, wheel_x0: F64_2, eta_r: F64_2, eta_w: F64_3, obs_dof: I32_2, pad_dof: I32_2,
                pad_kc: F64_2, wheel_scr: F64_3, diag: I32_2, o_force: F64_3, o_veh: F64_4, o_wr: F64_4,
                o_obs: F64_5, o_pad: F64_3, cint: F64_2, n_nodes: ti.i32, dx: ti.f64):
        for v, lane in ti.ndrange(st.shape[0], lanes):     # one task per variant (kernels.layout)
            if lane == 0:
                # the two acceleration rows take turns (as in kernels.modal_vtcd.advance): A_n goes
                # into the row of A_{n-2} (row_new), A_{n-1} is in row_last, turned = 1 while the
                # newest acceleration sits in row STATE_AP (rows put back at the end)
                turned = 0
                for n in range(n0 + 1, n0 + count + 1):
                    if diag[v, DG_STATUS] < 0:
                        row_new = STATE_AP - turned
                        row_last = STATE_A + turned
                        if n > 0:
                            for i in range(st.shape[2]):
                                x, vv = zhai_predict(st[v, STATE_X, i], st[v, STATE_V, i], st[v, row_last, i],
                                                     st[v, row_new, i], dt, psi, phi)
                                st[v, STATE_X, i] = x
                                st[v, STATE_V, i] = vv
                        accelerations(v, n * dt, st, inv_m, grav, kval, cval, indptr, indices, c_indptr, c_indices,
                                      fsc, wheel_x0, eta_r, eta_w, wheel_scr, cint, n_nodes, dx, row_new)
                        if n == 0:                    # the start: Zhai's A_{-1} = A_0
                            for i in range(st.shape[2]):
                                st[v, row_last, i] = st[v, row_new, i]
                        check_vehicle_state(v, n, st, wheel_scr, diag)
                        ka, wa, kb, wb = step_samples(n, decim, out_mean)
                        for part in range(2):
                            idx, w = ka, wa
                            if part == 1:
                                idx, w = kb, wb
                            if w > 0.0:
                                record(v, idx, w, st, fsc, obs_dof, pad_dof, pad_kc, wheel_scr, o_force, o_veh, o_wr,
                                       o_obs, o_pad, n_nodes, row_new)
                        turned = 1 - turned
                if turned == 1:                     # A_n back into row STATE_A between launches
                    for i in range(st.shape[2]):
                        a = st[v, STATE_A, i]
                        st[v, STATE_A, i] = st[v, STATE_AP, i]
                        st[v, STATE_AP, i] = a

    return advance
