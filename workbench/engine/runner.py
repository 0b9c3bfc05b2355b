"""Batch runner: variants -> shared geometry, static equilibrium, stability check, kernel arrays,
batched Taichi run (in-process or spread over spawned worker processes), collected outputs.

Rail layout (rail coordinate x from the left support): the rear wheel starts ``end_margin_m``
from x = 0, the vehicle runs ``speed * duration`` forward, and at least ``end_margin_m`` of rail
stays ahead of the leading wheel at the end. L is rounded up to whole sleeper bays.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from kernels import layout as LY

from ..errors import DivergenceError, RailbenchInputError
from ..inputs.excitation import ExcitationTables, build_tables, rail_irregularity_at, wheel_irregularity_at
from ..inputs.params import RunConfig
from ..model.rail_modal import TrackGeometry
from ..model.system import StabilityInfo, StaticState, VariantModel, check_time_step, stability, static_equilibrium
from ..model.vehicle import wheel_offsets_m
from .executor import run_blocks, submit_blocks, worker_queue
from .families import FAMILIES, family_of

AUTO_DT_SHARE = 0.8   # automatic step: this share of the smallest stability limit, rounded down
VERIFY_ABOVE_SHARE = 0.9  # a requested step above this share of the estimate is checked exactly
MAX_DENSE_DOF = 10000  # dense static solve / eigen-analysis guard (~0.8 GB per matrix)
SURROGATE_ABOVE_DOF = 700    # larger systems get their time-step limit from a short surrogate rail


def output_step_below(dt_max_s: float, rate_Hz: float) -> float:
    """Automatic time step: the largest 1 / (rate decim), decim = 1, 2, ..., not above dt_max_s, so
    that whole steps make one output interval (no rounding to 'nice' values, which cost up to 2x)."""
    return 1.0 / (rate_Hz * max(1, math.ceil(1.0 / (rate_Hz * dt_max_s) - 1e-9)))


@dataclass
class PreparedBatch:
    variants: list[RunConfig]
    models: list[VariantModel]
    geom: TrackGeometry
    web: str
    dt_s: float
    n_steps: int
    decim: int
    tables: ExcitationTables
    obs_x_m: np.ndarray            # [n_obs] rail coordinate of observation points (mid-span, above sleeper)
    obs_sleepers: np.ndarray       # [n_obs_sl] sleeper indices for pad-force output
    statics: list[StaticState]
    stab: list[StabilityInfo]
    arrays: dict = field(default_factory=dict)

    @property
    def n_out(self) -> int:
        return self.n_steps // self.decim + 1

    @property
    def V(self) -> int:
        return len(self.variants)


# Inputs every variant of one batch (one kernel launch) must share, (dotted name, getter); a study
# groups its variants by them (workbench.studies.study.group_key). The mode count of modal rails must be
# equal too; prepare checks it once the rail length is known.
BATCH_SHARED: tuple[tuple[str, Callable[[RunConfig], object]], ...] = (
    ("rail.model", lambda c: c.rail.model),
    ("rail.web.kind", lambda c: family_of(c.rail).kernel_layout(c.rail)["rail.web.kind"]),
    ("rail.elements_per_bay", lambda c: family_of(c.rail).kernel_layout(c.rail)["rail.elements_per_bay"]),
    ("rail.fe_element", lambda c: family_of(c.rail).kernel_layout(c.rail)["rail.fe_element"]),
    ("track.sleeper_spacing_m", lambda c: c.track.sleeper_spacing_m),
    ("run.duration_s", lambda c: c.run.duration_s),
    ("run.output_rate_Hz", lambda c: c.run.output_rate_Hz),
    ("run.output_filter", lambda c: c.run.output_filter),
    ("run.alpha", lambda c: c.run.alpha),
    ("run.beta", lambda c: c.run.beta),
    ("run.time_step_s", lambda c: c.run.time_step_s),
    ("run.observation_position_m", lambda c: c.run.observation_position_m),
    ("run.chunk_steps", lambda c: c.run.chunk_steps),
)


def batch_key(cfg: RunConfig) -> tuple:
    return tuple(get(cfg) for _, get in BATCH_SHARED)


def _same(variants: list[RunConfig], getter: Callable, name: str) -> object:
    vals = [getter(v) for v in variants]
    for v, val in zip(variants, vals):
        if val != vals[0]:
            raise RailbenchInputError(name, val, f"must be the same for every variant of a batch "
                                      f"(variant {v.label!r} differs from {vals[0]!r})")
    return vals[0]


_STAB_CACHE: dict = {}


def clear_caches() -> None:
    """Forget the stability analyses kept for repeated variants (benchmarks time the whole set-up)."""
    _STAB_CACHE.clear()


def _stability_of(c: RunConfig, m, st: StaticState, mats: tuple, geom: TrackGeometry, psi: float, phi: float,
                  verify_dt: float | None) -> StabilityInfo:
    """Stability info of one variant (cached on everything that enters the linearised system). A
    system too large for the exact check is not analysed again to be verified: its estimate is
    the answer (the second eigen-analysis of an FE surrogate cost as much as the first)."""
    if verify_dt is not None:
        estimate = _stability_of(c, m, st, mats, geom, psi, phi, None)
        if not estimate.exact_check:
            return estimate
    key = (repr((c.vehicle, c.track, c.rail, c.contact)), geom.length_m, geom.n_modes, psi, phi, verify_dt)
    if key not in _STAB_CACHE:
        M, K, C = mats
        _STAB_CACHE[key] = (stability(m, st, M, K, C, psi, phi, verify_dt) if m.n_dof <= SURROGATE_ABOVE_DOF
                            else family_of(c.rail).surrogate_stability(c, geom, psi, phi, verify_dt))
    return _STAB_CACHE[key]


# Size limits checked from the validated numbers before anything is allocated (docs/reliability.md).
# MAX_DENSE_DOF is a hard limit (the set-up's dense matrices); the other two can be lifted with
# ``allow_large`` (``--allow-large`` on the command line).
MAX_STEPS = 20_000_000            # time steps per variant
MAX_OUTPUT_BYTES = 4 * 2**30      # stored output samples of one batch (all variants, float64)
OUTPUT_FLOATS_PER_SAMPLE = 4 + 30 + 12 + 2 * 2 * 2 + 2    # o_force, o_veh, o_wr, o_obs (2 layers), o_pad


@dataclass(frozen=True)
class Preflight:
    """What a batch will cost, estimated from the validated inputs alone (no allocation)."""

    length_m: float
    n_sleepers: int
    n_modes: int
    n_dof: int
    min_length_m: float
    run_distance_m: float
    steps: int | None           # None: automatic time step, known after the stability analysis
    output_samples: int
    output_bytes: int
    shared: dict                # the BATCH_SHARED values, checked equal across the batch


def preflight(variants: list[RunConfig], allow_large: bool = False) -> Preflight:
    """Every check of :func:`prepare` that needs no model: shared batch fields, vehicle geometry,
    rail length, mode and DOF count, output samples and (for a given time step) the step count
    and output memory. Raises RailbenchInputError naming the field, the value, the limit and
    the estimate; cheap (used by ``study show`` and before a study starts)."""
    if not variants:
        raise RailbenchInputError("variants", [], "at least one variant is required")
    shared = {name: _same(variants, get, name) for name, get in BATCH_SHARED}
    ls = shared["track.sleeper_spacing_m"]
    duration = shared["run.duration_s"]
    rate = shared["run.output_rate_Hz"]
    dt_req = shared["run.time_step_s"]
    for c in variants:
        if c.vehicle.wheelset_semi_spacing_m >= c.vehicle.bogie_semi_spacing_m:
            raise RailbenchInputError("vehicle.wheelset_semi_spacing_m", c.vehicle.wheelset_semi_spacing_m,
                                      f"allowed: < bogie_semi_spacing_m = {c.vehicle.bogie_semi_spacing_m:g} m "
                                      "(the wheelsets of the two bogies would overlap)")
    if rate * duration < 1.0:
        raise RailbenchInputError("run.output_rate_Hz", rate, f"allowed: >= {1.0 / duration:.4g} Hz "
                                  f"(at least one output sample after t = 0 within duration_s = {duration:g} s)")
    margin = max(c.rail.end_margin_m for c in variants)
    veh_len = max(2 * (c.vehicle.bogie_semi_spacing_m + c.vehicle.wheelset_semi_spacing_m) for c in variants)
    run_dist = max(c.run.speed_m_per_s * duration for c in variants)
    min_len = 2 * margin + veh_len + run_dist
    r0 = variants[0].rail
    if r0.length_m > 0 and r0.length_m < min_len - 1e-9:
        raise RailbenchInputError("rail.length_m", r0.length_m,
                                  f"allowed: >= {min_len:.3f} m (vehicle, run distance and end margins)")
    n_s = int(math.ceil((r0.length_m or min_len) / ls - 1e-9))
    L = n_s * ls
    fam = family_of(r0)
    nm, n_dof = fam.size(variants, n_s, L, ls, shared["rail.web.kind"])
    what = "run.duration_s" if not r0.length_m else "rail.length_m"
    if n_dof > fam.max_dof:
        field_, value = fam.size_field(r0) or (what, r0.length_m or duration)
        why = ("the static solve and stability check use dense matrices): shorten the run, lower the cutoff or "
               "split the run" if fam.max_dof <= MAX_DENSE_DOF else "the sparse set-up's limit): shorten the run, "
               "coarsen the mesh or split the run")
        raise RailbenchInputError(field_, value, f"the system would have {n_dof} DOFs (L = {L:.0f} m, {n_s} "
                                  f"sleepers, {fam.describe(r0, nm)}); allowed: <= {fam.max_dof} ({why}")
    n_out = int(math.floor(duration * rate + 1e-9)) + 1
    out_bytes = 8 * OUTPUT_FLOATS_PER_SAMPLE * n_out * len(variants)
    steps = int(math.floor(duration / dt_req + 1e-9)) if dt_req > 0 else None
    if not allow_large:
        if steps is not None and steps > MAX_STEPS:
            raise RailbenchInputError("run.time_step_s", dt_req, f"gives {steps:.3g} time steps in duration_s = "
                                      f"{duration:g} s; allowed: <= {MAX_STEPS:.3g} steps per variant "
                                      "(pass --allow-large to run it anyway)")
        if out_bytes > MAX_OUTPUT_BYTES:
            raise RailbenchInputError("run.output_rate_Hz", rate, f"gives {n_out:.3g} output samples per variant, "
                                      f"{out_bytes / 2**30:.3g} GiB for {len(variants)} variant(s); allowed: <= "
                                      f"{MAX_OUTPUT_BYTES / 2**30:g} GiB per batch (lower the rate or the duration, "
                                      "or pass --allow-large)")
    return Preflight(length_m=L, n_sleepers=n_s, n_modes=nm, n_dof=n_dof, min_length_m=min_len,
                     run_distance_m=run_dist, steps=steps, output_samples=n_out, output_bytes=out_bytes,
                     shared=shared)


def check_steps(n_steps: int, dt_s: float, duration_s: float, allow_large: bool) -> None:
    """The step count once the automatic time step is known (before any kernel array exists)."""
    if n_steps > MAX_STEPS and not allow_large:
        raise RailbenchInputError("run.time_step_s", 0.0, f"the automatic step {dt_s:.3g} s (stability limit) "
                                  f"gives {n_steps:.3g} steps in duration_s = {duration_s:g} s; allowed: <= "
                                  f"{MAX_STEPS:.3g} steps per variant (pass --allow-large to run it anyway)")


def prepare(variants: list[RunConfig], allow_large: bool = False) -> PreparedBatch:
    """Everything the kernel needs, computed in Python (no Taichi). :func:`preflight` first.

    The set-up's linear algebra (static solves, eigen-analyses of many small matrices) runs with
    BLAS on one thread (threadpoolctl): a multi-threaded BLAS on busy cores waits for its own
    threads (measured on 2 shared cores: 160 fit members 205 s with the default threads, 6 s with
    one), and one thread rounds the same in every process, whatever the scheduler."""
    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=1, user_api="blas"):
        return _prepare(variants, allow_large)


def _prepare(variants: list[RunConfig], allow_large: bool) -> PreparedBatch:
    pre = preflight(variants, allow_large)
    shared = pre.shared
    web = shared["rail.web.kind"]
    ls = shared["track.sleeper_spacing_m"]
    duration = shared["run.duration_s"]
    rate = shared["run.output_rate_Hz"]
    psi, phi = shared["run.alpha"], shared["run.beta"]
    dt_req = shared["run.time_step_s"]
    margin = max(c.rail.end_margin_m for c in variants)
    veh_len = max(2 * (c.vehicle.bogie_semi_spacing_m + c.vehicle.wheelset_semi_spacing_m) for c in variants)
    run_dist = pre.run_distance_m
    min_len = pre.min_length_m
    fam = family_of(variants[0].rail)
    geom = fam.geometry(variants, pre.length_m, ls, min_len)
    L = geom.length_m

    wheel_x0 = []
    for c in variants:
        xc = margin + c.vehicle.bogie_semi_spacing_m + c.vehicle.wheelset_semi_spacing_m
        wheel_x0.append(xc + wheel_offsets_m(c.vehicle))
    wheel_x0 = np.array(wheel_x0)
    if np.max(wheel_x0[:, 0]) + run_dist > L + 1e-9:
        raise RailbenchInputError("rail.length_m", L, "too short for the run distance")
    models = [fam.build(c, geom, wheel_x0[i]) for i, c in enumerate(variants)]
    tables = build_tables(variants, wheel_x0[:, 0], path_begin_m=-veh_len - 1.0, path_end_m=run_dist + 1.0)

    statics, stabs, mats = [], [], []
    for v, (c, m) in enumerate(zip(variants, models)):
        M, K, C = fam.assemble(m)
        eta = rail_irregularity_at(tables, v, m.wheel_x0_m) + wheel_irregularity_at(tables, v, 0.0)
        st = static_equilibrium(m, eta, K)
        statics.append(st)
        stabs.append(_stability_of(c, m, st, (M, K, C), geom, psi, phi, None))
        mats.append((M, K, C))

    def verified(i: int, dt_: float) -> StabilityInfo:
        return _stability_of(variants[i], models[i], statics[i], mats[i], geom, psi, phi, dt_)

    if dt_req > 0:
        dt = dt_req
        for i, (c, s) in enumerate(zip(variants, stabs)):
            check_time_step(dt, s, c.run.stability_safety, c.label)
            if dt > VERIFY_ABOVE_SHARE * s.dt_limit_s:      # close to the estimate: check exactly
                stabs[i] = verified(i, dt)
                check_time_step(dt, stabs[i], 1.0, c.label)
    else:
        share = min(AUTO_DT_SHARE, min(c.run.stability_safety for c in variants))
        i_crit = int(np.argmin([s.dt_limit_s for s in stabs]))
        dt = output_step_below(share * stabs[i_crit].dt_limit_s, rate)
        stabs[i_crit] = verified(i_crit, dt)                  # the controlling variant, exactly
        if stabs[i_crit].dt_limit_s < dt:
            dt = output_step_below(0.95 * stabs[i_crit].dt_limit_s, rate)
    if dt_req > 0:
        decim = max(1, int(round(1.0 / (rate * dt))))
        if abs(decim * dt * rate - 1.0) > 0.01:
            warnings.warn(f"run.output_rate_Hz = {rate:g} Hz is not a whole fraction of 1/time_step_s = {1 / dt:g} Hz: "
                          f"the output rate is {1.0 / (decim * dt):g} Hz", stacklevel=2)
    else:                       # automatic step: decim steps make exactly one output interval
        decim = max(1, int(round(1.0 / (rate * dt))))
    n_raw = int(math.floor(duration / dt + 1e-9))
    if decim > n_raw:
        raise RailbenchInputError("run.output_rate_Hz", rate, f"allowed: >= {1.0 / (n_raw * dt):.4g} Hz "
                                  f"(at least one output sample after t = 0 within duration_s = {duration:g} s)")
    n_steps = (n_raw // decim) * decim          # never beyond duration_s: the rail was sized for it
    check_steps(n_steps, dt, duration, allow_large)

    for c in variants:
        e = c.excitation
        if e.kind in ("harmonic", "dip", "bump", "joint") and e.start_m > c.run.speed_m_per_s * duration:
            warnings.warn(f"variant {c.label!r}: excitation.start_m = {e.start_m:g} m lies beyond the run distance "
                          f"{c.run.speed_m_per_s * duration:.2f} m of the leading wheel", stacklevel=2)
    s_obs = variants[0].run.observation_position_m
    if s_obs < 0:
        s_obs = 0.5 * run_dist
    if s_obs > run_dist + margin - 1.0:
        raise RailbenchInputError("run.observation_position_m", s_obs,
                                  f"allowed: <= {run_dist + margin - 1.0:.2f} m (on the rail ahead of the leading wheel)")
    x_obs = wheel_x0[0, 0] + s_obs
    i_obs = int(np.clip(np.floor(x_obs / ls), 0, geom.n_sleepers - 2))
    obs_x = np.array([(i_obs + 1) * ls, (i_obs + 0.5) * ls])   # mid-span, above sleeper i_obs
    obs_sl = np.array([i_obs, i_obs + 1], dtype=np.int32)

    batch = PreparedBatch(variants=variants, models=models, geom=geom, web=web, dt_s=dt, n_steps=n_steps,
                          decim=decim, tables=tables, obs_x_m=obs_x, obs_sleepers=obs_sl, statics=statics,
                          stab=stabs)
    batch.arrays = make_arrays(batch)
    return batch


def make_arrays(b: PreparedBatch) -> dict:
    """Kernel arrays for the batch's rail family; rebuild after changing dt or steps."""
    return family_of(b.variants[0].rail).kernel_arrays(b)


def _slice(arrays: dict, sl: slice, keys: tuple) -> dict:
    return {k: (np.ascontiguousarray(a[sl]) if k in keys else a) for k, a in arrays.items()}


def _worker(payload: tuple) -> dict:
    arrays, settings, arch, family = payload
    from .runtime import init_taichi
    init_taichi(arch, threads=1)
    queue = worker_queue()
    prog = (lambda c: queue.put(c)) if queue is not None else None
    return FAMILIES[family].run(arrays, progress=prog, **settings)


@dataclass
class RunResult:
    batch: PreparedBatch
    arrays: dict
    arch: str
    workers: int
    wall_s: float


# A spawned worker pays imports, Taichi start-up and the cached compile again (~2 s here, issue
# 13), while the in-process run spreads the variants over Taichi's threads (one task per variant,
# kernels.layout.CPU_TASK_ITERATIONS: 1.65-1.75x one core at V = 16, against 1.8-2x for two workers).
# SPAWN_BREAK_EVEN_S is in the units of stepping_estimate_s, which is ~4x low for short modal
# runs: measured 2026-12-24 on the seed harmonic double rail (two variants), wall time one
# process / two workers 4.0 / 4.1 s at an estimate of 0.87 s (README example), 7.9 / 8.1 s at
# 3.3 s and 29.3 / 31.5 s at 8.7 s (repeats spread ~10 %): the in-process run is never slower
# there; workers win only for long batches, where their 1.8-2x beats the threads' ~1.7x. (Those
# crossovers were measured while the lane loop still paid 18-23 % for atomic adds; it no longer
# does, so in-process runs are now faster than they were there and the threshold errs on their side.)
SPAWN_BREAK_EVEN_S = 8.0


def stepping_estimate_s(batch: PreparedBatch) -> float:
    """Rough one-core stepping time of a prepared batch [s] (the family's measured rate)."""
    rail = batch.variants[0].rail
    return batch.V * batch.n_steps * family_of(rail).step_cost_s(rail, batch.geom.n_sleepers, batch.geom.n_modes)


def suggested_workers(batch: PreparedBatch, cores: int | None = None) -> int:
    """Worker processes for ``run_batch`` by default: one per core (at most one per variant),
    but a single process when the estimated stepping is too short to pay for spawning workers."""
    n = max(1, min(cores or os.cpu_count() or 1, batch.V))
    if n > 1 and stepping_estimate_s(batch) < SPAWN_BREAK_EVEN_S:
        return 1
    return n


def run_batch(batch: PreparedBatch, arch: str = "cpu", workers: int = 1,
              progress: Callable[[int], None] | None = None, raise_on_divergence: bool = True,
              on_chunk: Callable[[dict, int], None] | None = None) -> RunResult:
    """Run a prepared batch. ``workers`` = 1 runs it in this process, its variants spread over
    the Taichi runtime's threads (one task per variant: Taichi 1.7.4 cuts a loop into tasks of 512
    iterations, kernels.layout.CPU_TASK_ITERATIONS); ``workers`` > 1 spreads contiguous variant
    blocks over spawned processes (one Taichi runtime and one thread each). Results agree bit for
    bit where both ways compile the same loop (runtime.kernel_lanes), else to ~1e-15 of the force
    (fast-math rounding; tests/test_kernel_twin.py)."""
    import time
    fam = family_of(batch.variants[0].rail)
    kw = fam.run_settings(batch)
    workers = max(1, min(int(workers), batch.V)) if arch == "cpu" else 1
    t0 = time.perf_counter()
    if workers == 1:
        from .runtime import init_taichi
        init_taichi(arch)
        arrays = fam.run(batch.arrays, progress=progress, on_chunk=on_chunk, **kw)
    else:
        arrays = _joined(batch, run_blocks(_worker, _blocks(batch, workers, arch), progress))
    wall = time.perf_counter() - t0
    if raise_on_divergence:
        check_divergence(batch, arrays)
    return RunResult(batch=batch, arrays=arrays, arch=arch, workers=workers, wall_s=wall)


def start_batch(batch: PreparedBatch, workers: int = 1) -> Callable[[], RunResult]:
    """:func:`run_batch` on the CPU without divergence errors, started without waiting where
    ``workers`` > 1 and executor.shared_workers are open (the caller prepares its next batch
    meanwhile; a fit's generations): returns the function that waits for the result. Otherwise
    the batch runs now. The same results as :func:`run_batch`."""
    import time
    workers = max(1, min(int(workers), batch.V))
    if workers == 1:
        r = run_batch(batch, workers=1, raise_on_divergence=False)
        return lambda: r
    t0 = time.perf_counter()
    wait_parts = submit_blocks(_worker, _blocks(batch, workers, "cpu"))

    def result() -> RunResult:
        arrays = _joined(batch, wait_parts())
        return RunResult(batch=batch, arrays=arrays, arch="cpu", workers=workers, wall_s=time.perf_counter() - t0)
    return result


def _blocks(batch: PreparedBatch, workers: int, arch: str) -> list[tuple]:
    """Worker payloads: contiguous variant blocks of the batch's arrays with the run settings."""
    fam = family_of(batch.variants[0].rail)
    kw = fam.run_settings(batch)
    bounds = np.linspace(0, batch.V, workers + 1).round().astype(int)
    return [(_slice(batch.arrays, slice(a, b_), fam.per_variant_keys), kw, arch, fam.name)
            for a, b_ in zip(bounds[:-1], bounds[1:])]


def _joined(batch: PreparedBatch, parts: list[dict]) -> dict:
    """The batch's arrays with the blocks' per-variant arrays put back together (also kept on
    the batch)."""
    arrays = dict(batch.arrays)
    for k in family_of(batch.variants[0].rail).per_variant_keys:
        arrays[k] = np.concatenate([p[k] for p in parts], axis=0)
    batch.arrays = arrays
    return arrays


def check_divergence(batch: PreparedBatch, arrays: dict) -> None:
    status = arrays["diag"][:, LY.DG_STATUS]
    bad = np.nonzero(status >= 0)[0]
    if bad.size:
        v = int(bad[0])
        step = int(status[v])
        raise DivergenceError(v, batch.variants[v].label, step, step * batch.dt_s)
