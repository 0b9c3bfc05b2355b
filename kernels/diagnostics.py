"""Per-step diagnostics shared by the time-loop kernels: divergence and contact loss."""

import taichi as ti

from .layout import (DG_LOSS_EVENTS, DG_LOSS_FLAGS, DG_LOSS_STEPS, DG_STATUS, DIVERGENCE_DISP_M,
                     DIVERGENCE_FORCE_N, STATE_X, WS_P)


@ti.func
def check_vehicle_state(v: ti.i32, n: ti.i32, state: ti.template(), wheel_scr: ti.template(), diag: ti.template()):
    """Divergence (non-finite or runaway contact force / wheel displacement) sets diag[v, DG_STATUS]
    to the step n; steps without contact and separate losses of contact are counted per wheel.
    state[v, STATE_X, 6 + j]: the wheelset displacements [m] (the vehicle state of the modal kernel
    and the full state of the assembled kernel share that layout); wheel_scr[v, WS_P, j] the
    contact forces [N]. A runtime loop over the wheels (one copy of its code per kernel)."""
    ok = 1
    for j in range(4):
        P = wheel_scr[v, WS_P, j]
        if not (P < DIVERGENCE_FORCE_N and ti.abs(state[v, STATE_X, 6 + j]) < DIVERGENCE_DISP_M):
            ok = 0
        bit = 1 << j
        if P <= 0.0:
            diag[v, DG_LOSS_STEPS + j] = diag[v, DG_LOSS_STEPS + j] + (1)
            if (diag[v, DG_LOSS_FLAGS] & bit) == 0:
                diag[v, DG_LOSS_EVENTS + j] = diag[v, DG_LOSS_EVENTS + j] + (1)
                diag[v, DG_LOSS_FLAGS] = diag[v, DG_LOSS_FLAGS] | (bit)
        else:
            diag[v, DG_LOSS_FLAGS] = diag[v, DG_LOSS_FLAGS] & ~bit
    if ok == 0:
        diag[v, DG_STATUS] = n


@ti.func
def output_weights(n: ti.i32, decim: ti.i32):
    """Centred box average of the outputs over one output interval (decim steps): step n adds
    weight 1/decim to its nearest output sample; for even decim a step half-way between two
    samples adds 1/(2 decim) to each. Returns (k_a, w_a, k_b, w_b), w_b = 0 when unused. The end
    samples get only (decim + 1)/(2 decim) in total (normalised by the runner)."""
    k = n // decim
    r = n % decim
    inv = 1.0 / decim
    ka, wa, kb, wb = k, inv, k + 1, 0.0
    if 2 * r > decim:
        ka = k + 1
    elif 2 * r == decim:
        wa = 0.5 * inv
        wb = 0.5 * inv
    return ka, wa, kb, wb


@ti.func
def step_samples(n: ti.i32, decim: ti.i32, out_mean: ti.i32):
    """The output samples step n adds to, as (k_a, w_a, k_b, w_b) (a weight 0 adds nothing): the
    box average's (output_weights) when out_mean != 0, else sample n // decim with weight 1 on
    every decim-th step. The kernels loop over the two pairs with one call site of their record
    function (its code is generated once: the per-process compile time grows with each copy)."""
    ka, wa, kb, wb = n // decim, 0.0, 0, 0.0
    if out_mean != 0:
        ka, wa, kb, wb = output_weights(n, decim)
    elif n % decim == 0:
        wa = 1.0
    return ka, wa, kb, wb
