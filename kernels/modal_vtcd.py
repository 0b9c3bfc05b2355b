"""Batched vehicle-track coupled time loop on modal Timoshenko rails (single or double beam).

One kernel launch advances every variant ``count`` steps; the variant loop is the outermost
(parallel) loop and the time loop runs inside it. Kernels are built once per
:class:`KernelSettings` (switches compiled in with ``ti.static``) and cached.

Array layouts (f64 unless noted; V variants, NM modes, Ns sleepers, see kernels.layout)::

    veh       [V, 4, 10]            vehicle x (m | rad), v, a, a_prev (rows STATE_*; rail, supp and aug
                                    let their two acceleration rows take turns inside a launch and
                                    hold them in this order between launches: advance)
    vpar      [V, 22, 10]           K (N/m..), C (N s/m..), 1/M (1/kg | 1/(kg m^2)), F_g (N)
    rail      [V, 4, 2*nL, NM]      modal q (m kg^1/2), r (rad (kg m)^1/2) and their rates
    rpar      [V, 5, nL, NM]        K_qq, K_qr, K_rr (1/s^2), c_q (1/s), 1/generalised mass (-)
    aug       [V, 4, nS, Ns]        static-correction coordinates (kernels.modal_augmentation), m kg^1/2
    apar      [V, 3, nS, Ns]        their omega^2 (1/s^2), damping (1/s), sleeper coefficient (1/sqrt(kg))
    atab      [V, nS*nL*2, nT+1, Ns]  their shapes over one bay (A, B rows per set and layer) at the
                                    nT + 1 table points, each point a contiguous row of Ns columns, 1/sqrt(kg)
    cres      [V, n_c]              residual compliance left at a wheel at x = i l_s / nT, m/N
    crel      [V, n_c]              its head-minus-foot part (double beam; zero for a single one), m/N
    wpsi      [V, 4, Ns]            set 0's shapes on the head at the wheels (work array), 1/sqrt(kg)
    obs_psi   [V, nS*nL, n_obs, Ns] set shapes per layer at the observation points, 1/sqrt(kg)
    supp      [V, 4, 2, Ns]         sleeper / ballast displacement (m) and rates
    *_flat    [V, -1]               rail, rpar, supp, aug, apar, atab, scratch seen flat, the only form
                                    in which the kernel takes them (atab also as itself, read only, for
                                    its shape): two indices per access, whose address the compiler does
                                    not recompute from the array's strides after every store (the
                                    four-index addresses were ~1/6 of the double rail's step,
                                    docs/performance.md), and one view per array that the kernel
                                    writes (a CUDA launch copies each array argument to the device on
                                    its own: two views of one array there would be two copies)
    scal      [V, N_SC]             per-variant scalars (layout.SC_*)
    wheel_x0  [V, 4]                rail coordinate of each wheel at t = 0, m
    st_tab    [*]                   sleeper-table blocks of the recursive split, packed (shared;
                                    workbench.engine.sleeper_transform, kernels.modal_rail)
    st_lv     [n_levels, N_LV] int32  its levels (layout.LV_*), st_perm [Ns + ...] int32 its work-row
                                    order, then the FFT levels' input orders
    fold_idx  [NM] int32, fold_sign [NM]   mode -> column k' of the sleeper table, sign
    obs_sin   [n_obs, NM]           sin(k pi x_o / L) at observation points, shared
    obs_sl    [n_obs_sl] int32      observation sleepers (pad force output)
    eta_r     [V, n_x]              rail irregularity table, m (positive = depression)
    eta_w     [V, 4, n_w]           wheel irregularity over one revolution of rolled distance, m
    scratch   [V, N_SCR, Ns]        work rows (layout.SCR_*)
    wheel_scr [V, 3, 4]             contact force N, compression m, wheel position m
    diag      [V, 10] int32         status, contact-loss counters (layout.DG_*)
    outputs   o_force [V, n_out, 4], o_veh [V, n_out, 3, 10], o_wr [V, n_out, 3, 4],
              o_obs [V, n_out, 2, nL, n_obs], o_pad [V, n_out, n_obs_sl]
"""

import functools
from dataclasses import dataclass

import taichi as ti

from .contact import contact_force
from .diagnostics import check_vehicle_state, step_samples
from .integrator import zhai_predict
from .layout import (DG_STATUS, SC_CP, SC_ETA_X0, SC_G, SC_KP, SC_LS, SC_NORM0, SC_NORM1, SC_SPEED, SC_W_CD, SC_W_KD,
                     SC_WHEEL_DS, SCR_FOLD_H, SCR_FOLD_P, SCR_LOAD_H, SCR_LOAD_P, SCR_PAD_F, SCR_PAD_W, SCR_PROJ_H,
                     SCR_PROJ_P, SCR_WEB_F, STATE_A, STATE_AP, STATE_V, STATE_X, WR_ACC, WR_DISP, WR_REL, WS_AUG_A,
                     WS_AUG_FOOT, WS_AUG_Z, WS_DELTA, WS_FOOT_Z, WS_LOCAL, WS_LOCAL_REL, WS_P, WS_RAIL_A, WS_RAIL_Z, WS_X)
from .modal_augmentation import augmentation_accelerations, aug_offset, fold_augmentation, shapes_at_wheels
from .modal_rail import (fold_modes, modal_accelerations, project_loads, rail_at_wheels, rail_offset,
                         sleeper_values, wheel_sines)
from .supports import support_forces
from .vehicle import vehicle_accelerations

# a discrete web's sheet: its scratch rows follow the pad layer's (build_kernels' sheet_at_sleepers
# and the projection loop index them as the pad layer's rows + 1)
if (SCR_FOLD_H, SCR_WEB_F, SCR_LOAD_H, SCR_PROJ_H) != (SCR_FOLD_P + 1, SCR_PAD_W + 1, SCR_LOAD_P + 1, SCR_PROJ_P + 1):
    raise RuntimeError("kernels.layout: the web sheet's scratch rows must follow the pad layer's (+1)")

F64_1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
F64_2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
F64_3 = ti.types.ndarray(dtype=ti.f64, ndim=3)
F64_4 = ti.types.ndarray(dtype=ti.f64, ndim=4)
F64_5 = ti.types.ndarray(dtype=ti.f64, ndim=5)
I32_1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
I32_2 = ti.types.ndarray(dtype=ti.i32, ndim=2)


@dataclass(frozen=True)
class KernelSettings:
    n_layers: int   # 1 single beam, 2 double beam
    web: str        # "none", "continuous", "discrete"
    static_correction: bool = True   # static-correction shapes + residual compliance (compiled out if False)
    lanes: int = 1  # loop iterations per variant, lane 0 working (kernels.layout.CPU_TASK_ITERATIONS on the CPU)
    sleeper_fft: bool = False   # compile the sleeper transform's FFT path in (a plan level with LV_FFT >= 0)


@ti.func
def table_1d(tab: ti.template(), v: ti.i32, x: ti.f64, x0: ti.f64, dx: ti.f64) -> ti.f64:
    """Linear interpolation in tab[v, :] sampled at x0 + i dx; zero outside the table."""
    u = (x - x0) / dx
    n = tab.shape[1]
    out = 0.0
    if u >= 0.0 and u < n - 1:
        i = ti.cast(ti.floor(u), ti.i32)
        fr = u - i
        out = tab[v, i] * (1.0 - fr) + tab[v, i + 1] * fr
    return out


@ti.func
def table_wheel(tab: ti.template(), v: ti.i32, j: ti.i32, s: ti.f64, ds: ti.f64) -> ti.f64:
    """Periodic linear interpolation in tab[v, j, :], one revolution sampled at i ds (first
    sample = last sample)."""
    n = tab.shape[2]
    period = ti.cast(n - 1, ti.f64)
    u = s / ds
    u = u - ti.floor(u / period) * period
    i = ti.min(ti.cast(ti.floor(u), ti.i32), n - 2)
    fr = u - i
    return tab[v, j, i] * (1.0 - fr) + tab[v, j, i + 1] * fr


@ti.func
def predict_block(v: ti.i32, flat: ti.template(), row_a: ti.i32, row_ap: ti.i32, dt: ti.f64, psi: ti.f64,
                  phi: ti.f64):
    """Zhai predictor on a state array seen flat, [V, 4 n] (rows STATE_* of n values each, the
    [V, 4, C, K] array of modes, supports or corrections as one contiguous row per variant): two
    indices per access instead of four (1.5-1.75x faster on this loop, benchmarks/taichi_codegen.py).
    A_n is read from row row_a and A_{n-1} from row row_ap, the two acceleration rows taking turns
    (advance): no copy of A_n into A_{n-1}'s row (1.05-1.08x per double-rail step, docs/performance.md)."""
    n = flat.shape[1] // 4
    for k in range(n):
        x, vv = zhai_predict(flat[v, STATE_X * n + k], flat[v, STATE_V * n + k], flat[v, row_a * n + k],
                             flat[v, row_ap * n + k], dt, psi, phi)
        flat[v, STATE_X * n + k] = x
        flat[v, STATE_V * n + k] = vv


@ti.func
def start_block(v: ti.i32, flat: ti.template(), row_a: ti.i32):
    """A_{-1} = A_0 on a flat state array [V, 4 n] (rows STATE_* of n values): row row_a (holding
    A_0) copied into the other acceleration row."""
    n = flat.shape[1] // 4
    other = STATE_A + STATE_AP - row_a
    for k in range(n):
        flat[v, other * n + k] = flat[v, row_a * n + k]


@ti.func
def swap_acceleration_rows(v: ti.i32, flat: ti.template()):
    """Rows STATE_A and STATE_AP of a flat state array [V, 4 n] exchanged: at the end of a launch
    whose last step left the newest acceleration in row STATE_AP (advance), so that between
    launches every array holds A_n in STATE_A and A_{n-1} in STATE_AP."""
    n = flat.shape[1] // 4
    for k in range(n):
        a = flat[v, STATE_A * n + k]
        flat[v, STATE_A * n + k] = flat[v, STATE_AP * n + k]
        flat[v, STATE_AP * n + k] = a


@functools.cache
def build_kernels(settings: KernelSettings):
    """Return the advance kernel for one rail layout: its launch from n0 = -1 is the start
    (workbench.engine.timeloop.time_loop)."""
    n_layers = settings.n_layers
    continuous_web = settings.web == "continuous"
    discrete_web = settings.web == "discrete"
    p = n_layers - 1
    n_sets = 2 if discrete_web else 1     # static-correction sets; the last one is the pad layer's
    sp = n_sets - 1
    corr = settings.static_correction
    lanes = settings.lanes
    fft = settings.sleeper_fft
    n_sets_on = n_sets if corr else 0     # sets the outputs sum over (none when compiled out)
    n_foot_sets = n_sets_on if n_layers == 2 else 0   # sets whose foot shapes the outputs need

    @ti.func
    def sheet_at_sleepers(v: ti.i32, sheet: ti.i32, norm0: ti.f64, norm_p: ti.f64, rail_flat: ti.template(),
                          fold_idx: ti.template(), fold_sign: ti.template(), aug_flat: ti.template(),
                          apar_flat: ti.template(), st_tab: ti.template(), st_lv: ti.template(), st_perm: ti.template(),
                          scratch_flat: ti.template(), scal: ti.template()):
        """The one combination of the rail's displacement and velocity at the sleepers that the
        supports need, by one sleeper product (kernels.modal_rail.sleeper_values; modes folded with
        their layer's normalisation, static corrections with their sleeper coefficients): sheet 0,
        k_p w + c_p w' of the layer on the pads (its modes and its static-correction set sp) into
        SCR_PAD_W; sheet 1 (a discrete web), the web force k_d (w_h - w_f) + c_d (w_h' - w_f') of the
        head (layer 0, set 0) against the foot (the pad layer) into SCR_WEB_F (= SCR_PAD_W + 1;
        kernels.supports). A runtime loop over the sheet's one or two terms: one copy of the folds."""
        kx = scal[v, SC_KP]
        kv = scal[v, SC_CP]
        n_terms = 1
        if sheet == 1:
            kx = scal[v, SC_W_KD]
            kv = scal[v, SC_W_CD]
            n_terms = 2
        row = SCR_FOLD_P + sheet
        for term in range(n_terms):
            layer, s_set, norm, sgn = p, sp, norm_p, 1.0      # the pad layer (sheet 0; sheet 1's foot, subtracted)
            if sheet == 1:
                sgn = -1.0
                if term == 0:
                    layer, s_set, norm, sgn = 0, 0, norm0, 1.0
            fold_modes(v, rail_flat, layer, fold_idx, fold_sign, scratch_flat, row, sgn * kx * norm, sgn * kv * norm,
                       1 if term == 0 else 0)
            if ti.static(corr):
                fold_augmentation(v, aug_flat, apar_flat, s_set, 1.0, scratch_flat, row, sgn * kx, sgn * kv, n_sets)
        sleeper_values(v, st_tab, st_lv, st_perm, scratch_flat, 1.0, row, SCR_PAD_W + sheet, fft)

    @ti.func
    def accelerations(v: ti.i32, t: ti.f64, veh: ti.template(), vpar: ti.template(), scal: ti.template(),
                      wheel_x0: ti.template(), st_tab: ti.template(), st_lv: ti.template(), st_perm: ti.template(),
                      fold_idx: ti.template(), fold_sign: ti.template(), eta_r: ti.template(), eta_w: ti.template(),
                      wheel_scr: ti.template(), aug_flat: ti.template(), apar_flat: ti.template(), atab: ti.template(),
                      atab_flat: ti.template(), cres: ti.template(), crel: ti.template(), wpsi: ti.template(),
                      rail_flat: ti.template(), rpar_flat: ti.template(), supp_flat: ti.template(),
                      scratch_flat: ti.template(), L: ti.f64, dx: ti.f64, row_a: ti.i32):
        """Forces and accelerations at time t [s] from the predicted state; the rail's, supports'
        and corrections' accelerations go to row row_a of their arrays (advance)."""
        speed = scal[v, SC_SPEED]
        for j in ti.static(range(4)):
            wheel_scr[v, WS_X, j] = wheel_x0[v, j] + speed * t
        wheel_sines(v, wheel_scr, L)
        if ti.static(corr):
            shapes_at_wheels(v, atab, atab_flat, aug_flat, scal, wheel_scr, wpsi, n_layers, n_foot_sets, n_sets)
        norm0 = scal[v, SC_NORM0]
        norm_p = norm0
        if ti.static(n_layers == 2):
            norm_p = scal[v, SC_NORM1]
        # rail at the sleepers (modes + static corrections) -> support forces -> loads projected back;
        # a discrete web's head is a second sheet, looped at run time (one copy of the products' code)
        if ti.static(discrete_web):
            for sheet in range(2):
                sheet_at_sleepers(v, sheet, norm0, norm_p, rail_flat, fold_idx, fold_sign, aug_flat, apar_flat, st_tab,
                                  st_lv, st_perm, scratch_flat, scal)
        else:
            sheet_at_sleepers(v, 0, norm0, norm_p, rail_flat, fold_idx, fold_sign, aug_flat, apar_flat, st_tab, st_lv,
                              st_perm, scratch_flat, scal)
        support_forces(v, supp_flat, scal, scratch_flat, discrete_web, row_a)
        if ti.static(discrete_web):
            for sheet in range(2):
                project_loads(v, st_tab, st_lv, st_perm, scratch_flat, SCR_LOAD_P + sheet, SCR_PROJ_P + sheet, fft)
        else:
            project_loads(v, st_tab, st_lv, st_perm, scratch_flat, SCR_LOAD_P, SCR_PROJ_P, fft)
        # wheel-rail contact (a runtime loop over the wheels: one copy of its code per kernel)
        rail_at_wheels(v, rail_flat, fold_idx.shape[0], 0, STATE_X, norm0, wheel_scr, WS_RAIL_Z)
        s = speed * t
        n_tab = atab.shape[2] - 1
        for j in range(4):
            wr = wheel_scr[v, WS_RAIL_Z, j]
            if ti.static(corr):
                wr += wheel_scr[v, WS_AUG_Z, j]          # shapes_at_wheels
            xw = wheel_scr[v, WS_X, j]
            eta = table_1d(eta_r, v, xw, scal[v, SC_ETA_X0], dx) + table_wheel(eta_w, v, j, s, scal[v, SC_WHEEL_DS])
            delta = veh[v, STATE_X, 6 + j] - wr - eta
            c_rem = 0.0
            c_rel = 0.0
            if ti.static(corr):
                c_rem = table_1d(cres, v, xw, 0.0, scal[v, SC_LS] / n_tab)
                if ti.static(n_layers == 2):
                    c_rel = table_1d(crel, v, xw, 0.0, scal[v, SC_LS] / n_tab)
            wheel_scr[v, WS_RAIL_Z, j] = wr             # kept for the outputs (no second mode sum)
            wheel_scr[v, WS_DELTA, j] = delta
            P = contact_force(delta, scal[v, SC_G], c_rem)
            wheel_scr[v, WS_P, j] = P
            wheel_scr[v, WS_LOCAL, j] = c_rem * P       # the rail's deflection the modes and shapes miss
            wheel_scr[v, WS_LOCAL_REL, j] = c_rel * P   # ... and its head-minus-foot part
        modal_accelerations(v, rail_flat, rpar_flat, scal, scratch_flat, fold_idx, fold_sign, wheel_scr, n_layers,
                            continuous_web, discrete_web, SCR_PROJ_P, SCR_PROJ_H, row_a)
        if ti.static(corr):
            augmentation_accelerations(v, aug_flat, apar_flat, sp, scratch_flat, SCR_PROJ_P, wpsi, wheel_scr, sp == 0,
                                       row_a, n_sets)
            if ti.static(discrete_web):
                augmentation_accelerations(v, aug_flat, apar_flat, 0, scratch_flat, SCR_PROJ_H, wpsi, wheel_scr, True,
                                           row_a, n_sets)
        vehicle_accelerations(v, veh, vpar, wheel_scr)

    @ti.func
    def predict(v: ti.i32, veh: ti.template(), rail_flat: ti.template(), supp_flat: ti.template(),
                aug_flat: ti.template(), row_a: ti.i32, row_ap: ti.i32, dt: ti.f64, psi: ti.f64, phi: ti.f64):
        """Zhai's predictor for every state array: the vehicle's 10 coordinates copy A_n into row
        STATE_AP; rail, supports and corrections read A_n from row_a and A_{n-1} from row_ap
        (predict_block)."""
        for i in range(10):
            x, vv = zhai_predict(veh[v, STATE_X, i], veh[v, STATE_V, i], veh[v, STATE_A, i],
                                 veh[v, STATE_AP, i], dt, psi, phi)
            veh[v, STATE_X, i] = x
            veh[v, STATE_V, i] = vv
            veh[v, STATE_AP, i] = veh[v, STATE_A, i]
        predict_block(v, rail_flat, row_a, row_ap, dt, psi, phi)
        predict_block(v, supp_flat, row_a, row_ap, dt, psi, phi)
        if ti.static(corr):
            predict_block(v, aug_flat, row_a, row_ap, dt, psi, phi)

    @ti.func
    def zhai_start(v: ti.i32, veh: ti.template(), rail_flat: ti.template(), supp_flat: ti.template(),
                   aug_flat: ti.template(), row_a: ti.i32):
        """Zhai's start step: A_{-1} = A_0 for every state array (the vehicle's row STATE_AP <-
        STATE_A; the block arrays' other acceleration row <- row_a, which holds A_0)."""
        for i in range(10):
            veh[v, STATE_AP, i] = veh[v, STATE_A, i]
        start_block(v, rail_flat, row_a)
        start_block(v, supp_flat, row_a)
        if ti.static(corr):
            start_block(v, aug_flat, row_a)

    @ti.func
    def record(v: ti.i32, idx: ti.i32, w: ti.f64, veh: ti.template(), rail_flat: ti.template(), scal: ti.template(),
               obs_sin: ti.template(), obs_sl: ti.template(), scratch_flat: ti.template(), wheel_scr: ti.template(),
               o_force: ti.template(), o_veh: ti.template(), o_wr: ti.template(), o_obs: ti.template(),
               o_pad: ti.template(), aug_flat: ti.template(), wpsi: ti.template(), obs_psi: ti.template(),
               row_a: ti.i32):
        """Adds w times this step's outputs to output sample idx; the rail's and the corrections'
        accelerations from row row_a (advance)."""
        nm = obs_sin.shape[1]
        ns = wpsi.shape[2]
        for i in range(10):
            o_veh[v, idx, 0, i] = o_veh[v, idx, 0, i] + (w * (veh[v, STATE_X, i]))
            o_veh[v, idx, 1, i] = o_veh[v, idx, 1, i] + (w * (veh[v, STATE_V, i]))
            o_veh[v, idx, 2, i] = o_veh[v, idx, 2, i] + (w * (veh[v, STATE_A, i]))
        for j in range(4):                              # a runtime loop: one copy per kernel
            wd = wheel_scr[v, WS_RAIL_Z, j]
            wa = wheel_scr[v, WS_RAIL_A, j]             # modal_accelerations
            if ti.static(corr):
                wa += wheel_scr[v, WS_AUG_A, j]          # augmentation_accelerations
            rel = 0.0
            if ti.static(n_layers == 2):
                rel = wd - (wheel_scr[v, WS_FOOT_Z, j] - wheel_scr[v, WS_LOCAL_REL, j])
                if ti.static(n_foot_sets > 0):
                    rel -= wheel_scr[v, WS_AUG_FOOT, j]   # every set's foot shapes (shapes_at_wheels)
            o_force[v, idx, j] = o_force[v, idx, j] + (w * (wheel_scr[v, WS_P, j]))
            o_wr[v, idx, WR_DISP, j] = o_wr[v, idx, WR_DISP, j] + (w * (wd + wheel_scr[v, WS_LOCAL, j]))   # the whole deflection
            o_wr[v, idx, WR_ACC, j] = o_wr[v, idx, WR_ACC, j] + (w * wa)
            o_wr[v, idx, WR_REL, j] = o_wr[v, idx, WR_REL, j] + (w * rel)
        for l in ti.static(range(n_layers)):
            norm = scal[v, SC_NORM0]
            if ti.static(l == 1):
                norm = scal[v, SC_NORM1]
            for o in range(obs_sin.shape[0]):
                d = 0.0
                a = 0.0
                ox = rail_offset(rail_flat, nm, STATE_X, 2 * l)   # q of layer l, rows X and A
                oa = rail_offset(rail_flat, nm, row_a, 2 * l)
                for k in range(nm):
                    d += obs_sin[o, k] * rail_flat[v, ox + k]
                    a += obs_sin[o, k] * rail_flat[v, oa + k]
                d *= norm
                a *= norm
                for b in ti.static(range(n_sets_on)):
                    ux = aug_offset(n_sets, ns, STATE_X, b)     # set b, rows X and A
                    ua = aug_offset(n_sets, ns, row_a, b)
                    for c in range(ns):
                        d += obs_psi[v, b * n_layers + l, o, c] * aug_flat[v, ux + c]
                        a += obs_psi[v, b * n_layers + l, o, c] * aug_flat[v, ua + c]
                o_obs[v, idx, 0, l, o] = o_obs[v, idx, 0, l, o] + (w * d)
                o_obs[v, idx, 1, l, o] = o_obs[v, idx, 1, l, o] + (w * a)
        for m in range(obs_sl.shape[0]):
            o_pad[v, idx, m] = o_pad[v, idx, m] + (w * (scratch_flat[v, SCR_PAD_F * ns + obs_sl[m]]))

    @ti.kernel
    def advance(n0: ti.i32, count: ti.i32, decim: ti.i32, out_mean: ti.i32, dt: ti.f64, psi: ti.f64, phi: ti.f64,
                veh: F64_3, vpar: F64_3, scal: F64_2, wheel_x0: F64_2,
                st_tab: F64_1, st_lv: I32_2, st_perm: I32_1, fold_idx: I32_1, fold_sign: F64_1, obs_sin: F64_2, obs_sl: I32_1,
                eta_r: F64_2, eta_w: F64_3, wheel_scr: F64_3, diag: I32_2,
                o_force: F64_3, o_veh: F64_4, o_wr: F64_4, o_obs: F64_5, o_pad: F64_3,
                atab: F64_4, cres: F64_2, crel: F64_2, wpsi: F64_3, obs_psi: F64_4,
                rail_flat: F64_2, supp_flat: F64_2, aug_flat: F64_2, atab_flat: F64_2, rpar_flat: F64_2,
                apar_flat: F64_2, scratch_flat: F64_2, L: ti.f64, dx: ti.f64):
        """Steps n0+1 .. n0+count for every variant still running; outputs accumulate (zeroed
        arrays): instantaneous every decim steps, or the centred box average (out_mean = 1).
        Step 0 (n0 = -1) is the start: accelerations at t = 0, Zhai's A_{-1} = A_0, sample 0.
        One kernel for both (each kernel's machine code is generated again in every process).
        *_flat: [V, -1] views of the same memory as the arrays they are named after (module docstring)."""
        for v, lane in ti.ndrange(veh.shape[0], lanes):    # one task per variant (kernels.layout)
            if lane == 0:
                # rail, supports and corrections: the two acceleration rows take turns; A_n goes
                # into the row of A_{n-2} (row_new), A_{n-1} is in row_last, and turned = 1 while
                # the newest acceleration sits in row STATE_AP (rows put back at the end)
                turned = 0
                for n in range(n0 + 1, n0 + count + 1):
                    if diag[v, DG_STATUS] < 0:
                        row_new = STATE_AP - turned
                        row_last = STATE_A + turned
                        if n > 0:
                            predict(v, veh, rail_flat, supp_flat, aug_flat, row_last, row_new, dt, psi, phi)
                        accelerations(v, n * dt, veh, vpar, scal, wheel_x0, st_tab, st_lv, st_perm, fold_idx, fold_sign,
                                      eta_r, eta_w, wheel_scr, aug_flat, apar_flat, atab, atab_flat, cres, crel, wpsi,
                                      rail_flat, rpar_flat, supp_flat, scratch_flat, L, dx, row_new)
                        if n == 0:
                            zhai_start(v, veh, rail_flat, supp_flat, aug_flat, row_new)
                        check_vehicle_state(v, n, veh, wheel_scr, diag)
                        ka, wa, kb, wb = step_samples(n, decim, out_mean)
                        for part in range(2):
                            idx, w = ka, wa
                            if part == 1:
                                idx, w = kb, wb
                            if w > 0.0:
                                record(v, idx, w, veh, rail_flat, scal, obs_sin, obs_sl, scratch_flat, wheel_scr,
                                       o_force, o_veh, o_wr, o_obs, o_pad, aug_flat, wpsi, obs_psi, row_new)
                        turned = 1 - turned
                if turned == 1:                     # A_n back into row STATE_A between launches
                    swap_acceleration_rows(v, rail_flat)
                    swap_acceleration_rows(v, supp_flat)
                    if ti.static(corr):
                        swap_acceleration_rows(v, aug_flat)

    return advance
