"""Modal Timoshenko rail layers (single beam, or head and foot of the double beam).

Mode k of layer l: Z_k(x) = norm_l sin(k pi x / L). Sleeper sums use the fold tables described
in workbench.model.rail_modal: mode k contributes sign_k * (column fold_idx_k) of the Ns x Ns table
sl_sin[i, k'] = sin((k'+1) pi (i + 1/2) / Ns), whose products run by the recursive split of
workbench.engine.sleeper_transform (~Ns^2/3 multiply-adds per product with direct even blocks, the
larger even blocks by a complex FFT).

Every function here reads and writes the work rows through scratch's flat view, [V, N_SCR Ns]
(row r, column i at r Ns + i; kernels.layout): two indices per access, whose address the compiler
need not recompute from the array's strides after every store."""

import taichi as ti

from .layout import (N_SCR, LV_EVEN, LV_FFT, LV_FFT_BASE, LV_FFT_ORDER, LV_ODD, LV_SEG, LV_SIZE, RP_CQ, RP_KQQ, RP_KQR, RP_KRR, RP_MINV, SC_NORM0, SC_NORM1, SC_W_CFF, SC_W_CHF, SC_W_CHH,
                     SC_W_KFF, SC_W_KHF, SC_W_KHH, SCR_DIFF, SCR_E_D, SCR_EO_D, SCR_FFT_IM,
                     SCR_FFT_IM2, SCR_FFT_RE, SCR_FFT_RE2, SCR_SUM, STATE_V,
                     STATE_X, WS_COS, WS_FOOT_Z, WS_P, WS_RAIL_A, WS_SIN, WS_X)




@ti.func
def rail_offset(rail_flat: ti.template(), nm: ti.i32, row: ti.i32, col: ti.i32) -> ti.i32:
    """Offset of rail[v, row, col, 0] in rail's flat view [V, 4 * 2 nL * NM] (row STATE_*; column 2 l
    the q of layer l, 2 l + 1 its r): the kernel takes rail only so (kernels.modal_vtcd)."""
    return (row * (rail_flat.shape[1] // (4 * nm)) + col) * nm


@ti.func
def fold_modes(v: ti.i32, rail_flat: ti.template(), layer: ti.i32, fold_idx: ti.template(), fold_sign: ti.template(),
               scratch: ti.template(), row: ti.i32, kx: ti.f64, kv: ti.f64, clear: ti.i32):
    """g[k'] (+)= sum over the modes k of one layer folding onto column k' of sign_k (kx q_k + kv q_k'):
    the one linear combination of displacement and velocity at the sleepers that the supports
    need, folded for sleeper_values; clear = 1 starts the work row from zero, 0 adds to it (a
    combination of two layers). The modes through rail's flat view (kernels.modal_vtcd)."""
    ns = scratch.shape[1] // N_SCR
    nm = fold_idx.shape[0]
    ox = rail_offset(rail_flat, nm, STATE_X, 2 * layer)
    ov = rail_offset(rail_flat, nm, STATE_V, 2 * layer)
    if clear == 1:
        for c in range(ns):
            scratch[v, row * ns + c] = 0.0
    for k in range(fold_idx.shape[0]):
        c = fold_idx[k]
        if c >= 0:
            scratch[v, row * ns + c] = scratch[v, row * ns + c] + (fold_sign[k] * (kx * rail_flat[v, ox + k]
                                                                                   + kv * rail_flat[v, ov + k]))


@ti.func
def level_dot(tab: ti.template(), row0: ti.i32, scratch: ti.template(), v: ti.i32, src: ti.i32, seg: ti.i32,
              n: ti.i32) -> ti.f64:
    """sum_m tab[row0 + m] x[seg + m], m < n, x the work row src (one row of a packed block)."""
    ns = scratch.shape[1] // N_SCR
    acc = 0.0
    for m in range(n):
        acc += tab[row0 + m] * scratch[v, src * ns + seg + m]
    return acc


@ti.func
def level_dot_rows(tab: ti.template(), row0: ti.i32, scratch: ti.template(), v: ti.i32, src: ti.i32, seg: ti.i32,
                   n: ti.i32):
    """level_dot of two consecutive rows of an n-wide block (row0, row0 + n) in one pass: two
    independent sums sharing each work-row load (1.25-1.35x one row at a time, docs/performance.md)."""
    ns = scratch.shape[1] // N_SCR
    a0 = 0.0
    a1 = 0.0
    for m in range(n):
        x = scratch[v, src * ns + seg + m]
        a0 += tab[row0 + m] * x
        a1 += tab[row0 + n + m] * x
    return a0, a1


@ti.func
def even_block_fft(v: ti.i32, st_tab: ti.template(), st_lv: ti.template(), st_perm: ti.template(), lvl: ti.i32,
                   scratch: ti.template(), src: ti.i32, src_off: ti.i32, dst: ti.i32, dst_off: ti.i32):
    """y = E x for the even block of level lvl (a DST-IV of size n = N_l/2) by a complex FFT of
    size M = n/2 (workbench.engine.sleeper_transform: z_p = (x_(n-1-2p) + i x_(2p)) e^(-i pi p/n),
    Z = DFT_M(z), Y_q = e^(-i pi (4q+1)/(4n)) Z_q, y_(2q) = Re Y_q, y_(n-1-2q) = Im Y_q); x at
    work row src from src_off, y to work row dst from dst_off. Every twiddle pair (c, s) of the
    plan multiplies by c - i s. Radix-2 decimation in time: the pre-twiddled inputs in the plan's
    input order, the direct DFTs of size M_b, then the stages of half-size M_b, 2 M_b, ..., M/2."""
    ns = scratch.shape[1] // N_SCR
    size = st_lv[lvl, LV_SIZE]
    n = size // 2
    m = n // 2
    off = st_lv[lvl, LV_FFT]
    order = st_lv[lvl, LV_FFT_ORDER]
    mb = st_lv[lvl, LV_FFT_BASE]
    for k in range(m):
        p = st_perm[order + k]
        a = scratch[v, src * ns + src_off + 2 * p]
        b = scratch[v, src * ns + src_off + n - 1 - 2 * p]
        c = st_tab[off + p]
        s = st_tab[off + m + p]
        scratch[v, SCR_FFT_RE * ns + k] = b * c + a * s
        scratch[v, SCR_FFT_IM * ns + k] = a * c - b * s
    bc = off + 4 * m
    bs = bc + mb * mb
    for blk in range(m // mb):
        o = blk * mb
        for kk in range(mb):
            xr = 0.0
            xi = 0.0
            for j in range(mb):
                c = st_tab[bc + kk * mb + j]
                s = st_tab[bs + kk * mb + j]
                zr = scratch[v, SCR_FFT_RE * ns + o + j]
                zi = scratch[v, SCR_FFT_IM * ns + o + j]
                xr += zr * c + zi * s
                xi += zi * c - zr * s
            scratch[v, SCR_FFT_RE2 * ns + o + kk] = xr
            scratch[v, SCR_FFT_IM2 * ns + o + kk] = xi
    tw = bs + mb * mb
    h = mb
    while h < m:
        t0 = tw + 2 * (h - mb)                  # this stage's cos [h], then sin [h]
        for g in range(m // (2 * h)):
            for k in range(h):
                c = st_tab[t0 + k]
                s = st_tab[t0 + h + k]
                i0 = 2 * g * h + k
                i1 = i0 + h
                ur = scratch[v, SCR_FFT_RE2 * ns + i0]
                ui = scratch[v, SCR_FFT_IM2 * ns + i0]
                vr = scratch[v, SCR_FFT_RE2 * ns + i1]
                vi = scratch[v, SCR_FFT_IM2 * ns + i1]
                tr = vr * c + vi * s
                ti_ = vi * c - vr * s
                scratch[v, SCR_FFT_RE2 * ns + i0] = ur + tr
                scratch[v, SCR_FFT_IM2 * ns + i0] = ui + ti_
                scratch[v, SCR_FFT_RE2 * ns + i1] = ur - tr
                scratch[v, SCR_FFT_IM2 * ns + i1] = ui - ti_
        h = 2 * h
    for q in range(m):
        c = st_tab[off + 2 * m + q]
        s = st_tab[off + 3 * m + q]
        zr = scratch[v, SCR_FFT_RE2 * ns + q]
        zi = scratch[v, SCR_FFT_IM2 * ns + q]
        scratch[v, dst * ns + dst_off + 2 * q] = zr * c + zi * s
        scratch[v, dst * ns + dst_off + n - 1 - 2 * q] = zi * c - zr * s


@ti.func
def sleeper_values(v: ti.i32, st_tab: ti.template(), st_lv: ti.template(), st_perm: ti.template(),
                   scratch: ti.template(), norm: ti.f64, row_g: ti.i32, row_w: ti.i32, fft: ti.template()):
    """w(x_i) = norm sum_k' sl_sin[i, k'] g[k'] for one work row by the recursive split of
    workbench.engine.sleeper_transform (plan: st_tab packed blocks, st_lv [n_levels, N_LV] levels,
    st_perm [Ns + ...] work-row order): g is gathered into the work row in level order; the base
    level's mirror split (E_i +- O_i, direct odd block) fills w[0:N_b]; every level above doubles it
    in place, w_i = E_i + O_i and w_(N-1-i) = E_i - O_i with O the level below's result (the odd
    columns' half-size transform) and E the level's symmetric even block (two rows per pass, or by
    the FFT); the top applies norm. The supports need only one linear combination of the rail's
    displacement and velocity per sheet (the pad force k_p w + c_p w'; a discrete web's force
    k_d (w_h - w_f) + c_d (w_h' - w_f')): the caller folds it into g and runs one product, not the
    displacement-and-velocity pair. fft (static): compile the FFT path of the even blocks in (only
    batches whose plan has an FFT level need it; each inlined copy costs Taichi's per-process AST
    build time)."""
    ns = scratch.shape[1] // N_SCR
    for p in range(ns):
        scratch[v, SCR_EO_D * ns + p] = scratch[v, row_g * ns + st_perm[p]]
    nl = st_lv.shape[0]
    base = nl - 1
    size = st_lv[base, LV_SIZE]
    seg = st_lv[base, LV_SEG]
    n = (size + 1) // 2
    no = size - n
    scale = 1.0
    if base == 0:
        scale = norm
    for i in range(n):
        e = level_dot(st_tab, st_lv[base, LV_EVEN] + i * n, scratch, v, SCR_EO_D, seg, n)
        o = level_dot(st_tab, st_lv[base, LV_ODD] + i * no, scratch, v, SCR_EO_D, seg + n, no)
        scratch[v, row_w * ns + i] = scale * (e + o)
        j = size - 1 - i
        if j != i:
            scratch[v, row_w * ns + j] = scale * (e - o)
    for r in range(1, nl):
        lvl = base - r
        size = st_lv[lvl, LV_SIZE]
        seg = st_lv[lvl, LV_SEG]
        n = size // 2
        scale = 1.0
        if lvl == 0:
            scale = norm
        by_fft = 0
        if ti.static(fft):
            if st_lv[lvl, LV_FFT] >= 0:
                by_fft = 1
                even_block_fft(v, st_tab, st_lv, st_perm, lvl, scratch, SCR_EO_D, seg, SCR_E_D, 0)
        if by_fft == 0:
            off_e = st_lv[lvl, LV_EVEN]
            for ip in range(n // 2):            # two rows of the even block per pass
                i = 2 * ip
                e0, e1 = level_dot_rows(st_tab, off_e + i * n, scratch, v, SCR_EO_D, seg, n)
                scratch[v, SCR_E_D * ns + i] = e0
                scratch[v, SCR_E_D * ns + i + 1] = e1
            if n % 2 == 1:
                scratch[v, SCR_E_D * ns + n - 1] = level_dot(st_tab, off_e + (n - 1) * n, scratch, v, SCR_EO_D, seg,
                                                             n)
        for i in range(n):                      # w_i = E_i + O_i, w_(size-1-i) = E_i - O_i in place
            e = scratch[v, SCR_E_D * ns + i]
            o = scratch[v, row_w * ns + i]
            scratch[v, row_w * ns + i] = scale * (e + o)
            scratch[v, row_w * ns + size - 1 - i] = scale * (e - o)


@ti.func
def project_loads(v: ti.i32, st_tab: ti.template(), st_lv: ti.template(), st_perm: ti.template(),
                  scratch: ti.template(), row_load: ti.i32, row_proj: ti.i32, fft: ti.template()):
    """h[k'] = sum_i sl_sin[i, k'] load[i], the transpose of sleeper_values: at every level the
    even columns see E (load_i + load_(N-1-i)) (E symmetric: its rows), the odd ones the level
    below applied to load_i - load_(N-1-i) (kept in place in the difference row), the base level's
    odd columns its direct block's transpose; the result is scattered back from level order.
    fft (static): as in sleeper_values."""
    ns = scratch.shape[1] // N_SCR
    for i in range(ns):
        scratch[v, SCR_DIFF * ns + i] = scratch[v, row_load * ns + i]
    for lvl in range(st_lv.shape[0]):
        size = st_lv[lvl, LV_SIZE]
        seg = st_lv[lvl, LV_SEG]
        n = (size + 1) // 2
        for i in range(n):
            j = size - 1 - i
            a = scratch[v, SCR_DIFF * ns + i]
            b = 0.0
            if j != i:
                b = scratch[v, SCR_DIFF * ns + j]
            scratch[v, SCR_SUM * ns + i] = a + b
            scratch[v, SCR_DIFF * ns + i] = a - b
        by_fft = 0
        if ti.static(fft):                      # E symmetric: the same transform as the synthesis
            if st_lv[lvl, LV_FFT] >= 0:
                by_fft = 1
                even_block_fft(v, st_tab, st_lv, st_perm, lvl, scratch, SCR_SUM, 0, SCR_EO_D, seg)
        if by_fft == 0:
            off_e = st_lv[lvl, LV_EVEN]
            for mp in range(n // 2):            # two rows of the even block per pass
                m = 2 * mp
                a0, a1 = level_dot_rows(st_tab, off_e + m * n, scratch, v, SCR_SUM, 0, n)
                scratch[v, SCR_EO_D * ns + seg + m] = a0
                scratch[v, SCR_EO_D * ns + seg + m + 1] = a1
            if n % 2 == 1:
                scratch[v, SCR_EO_D * ns + seg + n - 1] = level_dot(st_tab, off_e + (n - 1) * n, scratch, v, SCR_SUM,
                                                              0, n)
        off_o = st_lv[lvl, LV_ODD]
        if off_o >= 0:
            no = size - n
            for m in range(no):
                scratch[v, SCR_EO_D * ns + seg + n + m] = level_dot(st_tab, off_o + n * no + m * n, scratch, v,
                                                              SCR_DIFF, 0, n)
    for p in range(ns):
        scratch[v, row_proj * ns + st_perm[p]] = scratch[v, SCR_EO_D * ns + p]


@ti.func
def wheel_sines(v: ti.i32, wheel_scr: ti.template(), L: ti.f64):
    """wheel_scr[v, WS_SIN / WS_COS, j] = sin / cos(pi x_wj / L) at this step's wheel positions
    (WS_X): the start of every sine recurrence over the wheels (rail_at_wheels, modal_accelerations,
    kernels.modal_augmentation.shapes_at_wheels), evaluated once per step."""
    for j in ti.static(range(4)):
        th = 3.141592653589793 * wheel_scr[v, WS_X, j] / L
        wheel_scr[v, WS_SIN, j] = ti.sin(th)
        wheel_scr[v, WS_COS, j] = ti.cos(th)


@ti.func
def rail_at_wheels(v: ti.i32, rail_flat: ti.template(), nm: ti.i32, layer: ti.i32, row: ti.i32, norm: ti.f64,
                   wheel_scr: ti.template(), ws_row: ti.i32):
    """wheel_scr[v, ws_row, j] = sum_k Z_k(x_wj) y_k for the 4 wheels (y = rail[v, row, 2 layer, :]);
    sines by the rotation recurrence (sin, cos)((k+1) t) = (sin kt cos t + cos kt sin t,
    cos kt cos t - sin kt sin t), the four wheels' recurrences side by side in one pass over the
    modes (4-vectors, as in modal_accelerations): each wheel's recurrence is a chain of dependent
    multiply-adds, so one wheel at a time waits on its latency. The first sines: wheel_sines."""
    s1 = ti.Vector([wheel_scr[v, WS_SIN, j] for j in ti.static(range(4))])
    c1 = ti.Vector([wheel_scr[v, WS_COS, j] for j in ti.static(range(4))])
    sk = s1
    ck = c1
    acc = ti.Vector([0.0, 0.0, 0.0, 0.0])
    o = rail_offset(rail_flat, nm, row, 2 * layer)
    for k in range(nm):
        acc += sk * rail_flat[v, o + k]
        sk, ck = sk * c1 + ck * s1, ck * c1 - sk * s1
    for j in ti.static(range(4)):
        wheel_scr[v, ws_row, j] = norm * acc[j]


@ti.func
def modal_accelerations(v: ti.i32, rail_flat: ti.template(), rpar_flat: ti.template(), scal: ti.template(),
                        scratch: ti.template(), fold_idx: ti.template(), fold_sign: ti.template(),
                        wheel_scr: ti.template(), n_layers: ti.template(), continuous_web: ti.template(),
                        discrete_web: ti.template(), row_proj_p: ti.i32, row_proj_h: ti.i32, row_a: ti.i32):
    """q_k'' = (Q_k - K_qq q_k - K_qr r_k - c_q q_k' (+ web)) / m_k, r_k'' = -K_qr q_k - K_rr r_k, with
    m_k = 1 (or 1 + (K_qr/K_rr)^2 for Guyan-condensed modes, RP_MINV = 1/m_k) and
    Q_k = sum_j P_j Z_k(x_wj) (layer 0) + norm_l sign_k h[fold_idx_k] (sleeper loads).
    The same wheel sines give the outputs' mode sums: sum_k Z_k(x_wj) q_k'' on the head
    (wheel_scr WS_RAIL_A) and, on a double beam, sum_k Z_k(x_wj) q_k of the foot (WS_FOOT_Z).
    The accelerations go to state row row_a (STATE_A or STATE_AP: the rows take turns,
    kernels.modal_vtcd.advance)."""
    ns = scratch.shape[1] // N_SCR
    nm = fold_idx.shape[0]
    nc = rail_flat.shape[1] // (4 * nm)     # 2 nL columns per state row (rail_offset, inlined in the hot loop)
    nlr = rpar_flat.shape[1] // (5 * nm)    # layers of rpar (RP_* rows of nL x NM values)
    # wheel sine recurrences for the contact load on layer 0
    s1 = ti.Vector([wheel_scr[v, WS_SIN, j] for j in ti.static(range(4))])     # wheel_sines
    c1 = ti.Vector([wheel_scr[v, WS_COS, j] for j in ti.static(range(4))])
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
            q_sleeper_p = norm_p * fold_sign[k] * scratch[v, row_proj_p * ns + c]
            if ti.static(discrete_web):
                q_sleeper_h = norm0 * fold_sign[k] * scratch[v, row_proj_h * ns + c]
        # every layer's displacement and velocity read once (the web couples them; loads are not
        # merged across the stores below)
        qs = ti.Vector([rail_flat[v, (STATE_X * nc + 2 * l) * nm + k] for l in ti.static(range(n_layers))])
        vs = ti.Vector([rail_flat[v, (STATE_V * nc + 2 * l) * nm + k] for l in ti.static(range(n_layers))])
        for l in ti.static(range(n_layers)):
            q = qs[l]
            r = rail_flat[v, (STATE_X * nc + 2 * l + 1) * nm + k]
            k_qr = rpar_flat[v, (RP_KQR * nlr + l) * nm + k]
            f = -rpar_flat[v, (RP_KQQ * nlr + l) * nm + k] * q - k_qr * r \
                - rpar_flat[v, (RP_CQ * nlr + l) * nm + k] * vs[l]
            if ti.static(l == 0):
                f += q_contact + q_sleeper_h
            if ti.static(l == n_layers - 1):
                f += q_sleeper_p
            if ti.static(continuous_web):
                if ti.static(l == 0):
                    f += -w_khh * qs[0] + w_khf * qs[1] - w_chh * vs[0] + w_chf * vs[1]
                else:
                    f += w_khf * qs[0] - w_kff * qs[1] + w_chf * vs[0] - w_cff * vs[1]
            a = f * rpar_flat[v, (RP_MINV * nlr + l) * nm + k]
            rail_flat[v, (row_a * nc + 2 * l) * nm + k] = a
            rail_flat[v, (row_a * nc + 2 * l + 1) * nm + k] = \
                -k_qr * q - rpar_flat[v, (RP_KRR * nlr + l) * nm + k] * r
            if ti.static(l == 0):
                acc_head += s_k * a
            if ti.static(l == 1):
                z_foot += s_k * q
    for j in ti.static(range(4)):
        wheel_scr[v, WS_RAIL_A, j] = norm0 * acc_head[j]
        wheel_scr[v, WS_FOOT_Z, j] = norm_p * z_foot[j]
