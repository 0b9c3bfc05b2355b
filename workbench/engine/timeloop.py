"""The time loop shared by every rail family: the advance kernel's step 0 (the start), then
launches of ``chunk`` steps each (never one launch per step), with the arrays bound to the
kernel by parameter name."""

from __future__ import annotations

import inspect
from typing import Callable

import numpy as np

from kernels import layout as LY

OUTPUT_KEYS = ("o_force", "o_veh", "o_wr", "o_obs", "o_pad")
STEP_ARGS = ("n0", "count", "decim", "out_mean", "dt", "psi", "phi")   # advance's leading scalars


def bind(kernel, values: dict) -> list:
    """The kernel's arguments in its own parameter order, taken by name from ``values`` (arrays
    and scalars); a parameter missing there is a KeyError naming it, before any launch."""
    names = list(inspect.signature(kernel).parameters)
    missing = [n for n in names if n not in values]
    if missing:
        raise KeyError(f"kernel {getattr(kernel, '__name__', kernel)!r} needs {missing}")
    return [values[n] for n in names]


def samples_needed(n_steps: int, decim: int, output_mean: bool) -> int:
    """Output samples the kernels write in ``n_steps`` steps: index n // decim for instantaneous
    samples; the centred box average also reaches the next sample from the second half of an
    interval (kernels.diagnostics.output_weights)."""
    k, r = divmod(n_steps, decim)
    return k + 1 + (1 if output_mean and r > 0 and 2 * r >= decim else 0)


def check_launch(arrays: dict, per_variant_keys: tuple[str, ...], n_steps: int, decim: int, chunk: int,
                 output_mean: bool) -> None:
    """Refuse a launch the arrays cannot hold, before any kernel runs (a kernel writing past an
    output array corrupts memory instead of failing): integer step counts, one variant count V
    for every per-variant array, and output arrays with at least the samples ``n_steps`` writes.
    ValueError names the array, its shape and what was asked."""
    for name, x, lo in (("n_steps", n_steps, 0), ("decim", decim, 1), ("chunk", chunk, 1)):
        if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < lo:
            raise ValueError(f"{name} = {x!r}: allowed an integer >= {lo}")
    missing = [k for k in per_variant_keys if k not in arrays]
    if missing:
        raise ValueError(f"kernel arrays missing: {missing}")
    V = arrays["diag"].shape[0]
    for k in per_variant_keys:
        a = arrays[k]
        if a.ndim < 1 or a.shape[0] != V:
            raise ValueError(f"array {k!r} has shape {a.shape}: its first axis must be the {V} variants of 'diag'")
    need = samples_needed(int(n_steps), int(decim), output_mean)
    for k in OUTPUT_KEYS:
        if arrays[k].shape[1] < need:
            raise ValueError(f"n_steps = {n_steps} at decim = {decim} writes {need} output samples; array {k!r} "
                             f"holds {arrays[k].shape[1]} (shape {arrays[k].shape}): rebuild the arrays "
                             "(runner.make_arrays) for this step count")


def time_loop(advance, arrays: dict, scalars: dict, n_steps: int, decim: int, dt: float, psi: float,
              phi: float, chunk: int, progress: Callable[[int], None] | None = None,
              on_chunk: Callable[[dict, int], None] | None = None, output_mean: bool = False) -> dict:
    """Run ``n_steps`` Zhai steps in place on ``arrays`` with the family's ``advance`` kernel, whose
    launch from n0 = -1 over one step is the start (accelerations at t = 0, A_{-1} = A_0, sample
    0). ``scalars``: the family's kernel scalars
    by name (rail length, table step, node count). ``output_mean``: outputs are centred box averages
    over each output interval (first and last samples over the half interval inside the run), else
    instantaneous samples. Stops early once every variant has diverged (diag status >= 0)."""
    for k in OUTPUT_KEYS:
        arrays[k][...] = 0.0                      # the kernels accumulate into the outputs
    names = list(inspect.signature(advance).parameters)
    if tuple(names[:len(STEP_ARGS)]) != STEP_ARGS:
        raise KeyError(f"advance kernel must start with {STEP_ARGS}, has {names[:len(STEP_ARGS)]}")
    rest = bind(advance, {**arrays, **scalars, **dict.fromkeys(STEP_ARGS)})[len(STEP_ARGS):]
    advance(-1, 1, decim, int(output_mean), dt, psi, phi, *rest)   # step 0: the start
    n = 0
    while n < n_steps:
        count = min(chunk, n_steps - n)
        advance(n, count, decim, int(output_mean), dt, psi, phi, *rest)
        n += count
        if progress is not None:
            progress(count)
        if on_chunk is not None:
            on_chunk(arrays, n)
        if np.all(arrays["diag"][:, LY.DG_STATUS] >= 0):
            break
    if output_mean and decim > 1:
        end_weight = (decim + 1) / (2.0 * decim)
        for k in OUTPUT_KEYS:
            arrays[k][:, 0] /= end_weight
            arrays[k][:, -1] /= end_weight
    return arrays


COMPILE_S = 1.5   # kernel compilation per batch, measured on the 2-core development machine [s]
