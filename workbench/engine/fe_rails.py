"""Finite-element rails (IIE, order-4 spectral and Euler elements, workbench.model.fe_system):
their size, set-up, time-step surrogate, kernel arrays (layouts in kernels.assembled_vtcd), kernel
settings and cost. The engine reaches them only through workbench.engine.families."""

from __future__ import annotations

from typing import Callable

import numpy as np

from kernels import layout as LY

from ..inputs.params import RunConfig
from ..model.rail_modal import TrackGeometry, geometry
from ..model.system import StabilityInfo, stability, static_equilibrium
from ..model.vehicle import wheel_offsets_m
from .timeloop import COMPILE_S, check_launch, time_loop

SURROGATE_BAYS = 40
# Measured on the 2-core development machine: FE rails ~4e7 DOF updates per second (IIE);
# order-4 spectral elements couple more DOFs per row (2.1e7 DOF updates/s, FE double rail of the
# full random study); set-up ~6 s for an FE single rail at 16 IIE elements per bay, growing as
# (layers x elements per bay)^2.5 (an FE double rail at 16: ~30 s; spectral4 at 8: ~3.4 s).
RATE_FE = 4.0e7
SPECTRAL_FE_COST = 2.0


def build_fe_model(cfg: RunConfig, geom: TrackGeometry, wheel_x0_m):
    """workbench.model.fe_system.build_fe_model, imported on first use: the FE model needs
    scipy.sparse, whose import (~0.3 s) a modal run does not pay (workbench.model.system._issparse)."""
    from ..model.fe_system import build_fe_model as build
    return build(cfg, geom, wheel_x0_m)


def fe_dof(n_sleepers: int, rail) -> int:
    """DOFs of an FE track with the vehicle: 10 vehicle DOFs, (w, psi) at every node of every
    rail layer (n_sleepers x elements_per_bay intervals; fe-timoshenko is one layer, a double
    section combined), two support DOFs per sleeper."""
    nl = rail.n_layers if rail.model != "fe-timoshenko" else 1
    return 10 + 2 * (n_sleepers * rail.elements_per_bay + 1) * nl + 2 * n_sleepers


def is_spectral(rail) -> bool:
    return rail.fe_element == "spectral4" and rail.model != "fe-euler"


def surrogate_stability(cfg: RunConfig, geom: TrackGeometry, psi: float, phi: float,
                        verify_dt: float | None = None) -> StabilityInfo:
    """Time-step limit from a 40-bay rail with the same mesh: the limit is set by the shortest
    elements and the local support and contact dynamics, not by the rail length."""
    from ..model.fe_system import fe_assemble_linear
    Ls = SURROGATE_BAYS * geom.sleeper_spacing_m
    g = geometry(Ls, geom.sleeper_spacing_m, 0)
    m = build_fe_model(cfg, g, 0.5 * Ls + wheel_offsets_m(cfg.vehicle))
    M, K, C = fe_assemble_linear(m)
    return stability(m, static_equilibrium(m, np.zeros(4), K), M, K, C, psi, phi, verify_dt)


def kernel_arrays(b) -> dict:
    """Arrays of the assembled-system kernel (layouts in kernels.assembled_vtcd)."""
    from kernels.layout import (FS_ETA_X0, FS_G, FS_HEAD0, FS_KIND, FS_LE, FS_NEB, FS_PHI, FS_SPEED, FS_WHEEL_DS,
                                N_FS)
    V = b.V
    m0 = b.models[0]
    n = m0.n_dof
    Ms, Ks, Cs = [], [], []
    for m in b.models:
        M, K, C = m.sparse_matrices()
        Ms.append(M)
        Ks.append(K.tocsr())
        Cs.append(C.tocsr())
    pattern = (abs(Ks[0]) + abs(Cs[0])).tocsr()            # absolute values: no entry cancels
    for K, C in zip(Ks[1:], Cs[1:]):
        pattern = (pattern + abs(K) + abs(C)).tocsr()
    pattern.data[:] = 1.0
    pattern.sort_indices()
    # C's own pattern (the supports' dampers: ~10 % of K's entries on the FE double rail), so that
    # the kernel's damping product skips the rail elements' structural zeros
    c_pattern = abs(Cs[0]).tocsr()
    for C in Cs[1:]:
        c_pattern = (c_pattern + abs(C)).tocsr()
    c_pattern.eliminate_zeros()              # no damper at all: an empty pattern (Taichi takes size 0)
    c_pattern.data[:] = 1.0
    c_pattern.sort_indices()

    def on_pattern(A, pat):
        if pat.nnz == 0:                     # (sparse fancy indexing with empty indices gives one value)
            return np.zeros(0)
        rows = np.repeat(np.arange(n), np.diff(pat.indptr))
        return np.asarray(A.tocsr()[rows, pat.indices]).ravel()
    st = np.zeros((V, 4, n))
    inv_m = np.zeros((V, n))
    grav = np.zeros((V, n))
    fsc = np.zeros((V, N_FS))
    pad_kc = np.zeros((V, 2))
    for v, (m, st0) in enumerate(zip(b.models, b.statics)):
        st[v, LY.STATE_X] = st0.x
        free = m.free_mask()
        inv_m[v] = np.where(free, 1.0 / Ms[v], 0.0)
        grav[v, :10] = m.veh.gravity
        fsc[v, FS_G] = m.G_m_per_N2_3
        fsc[v, FS_SPEED] = m.cfg.run.speed_m_per_s
        fsc[v, FS_ETA_X0] = b.tables.rail_x0_m[v]
        fsc[v, FS_WHEEL_DS] = b.tables.wheel_ds_m[v]
        fsc[v, FS_LE] = m.fe.element_length_m
        fsc[v, FS_PHI] = m.fe.phis[0] if m.fe.kind == "timoshenko" else 0.0
        fsc[v, FS_HEAD0] = m.w_dof(0, 0)
        fsc[v, FS_KIND] = 1.0 if m.fe.kind == "spectral" else 0.0
        fsc[v, FS_NEB] = np.atleast_2d(m.interior_m_per_N).shape[0]
        pad_kc[v] = (m.cfg.track.pad_stiffness_N_per_m, m.cfg.track.pad_damping_N_s_per_m)
    kval = np.array([on_pattern(K, pattern) for K in Ks])
    cval = np.array([on_pattern(C, c_pattern) for C in Cs]).reshape(V, c_pattern.nnz)   # [V, 0] undamped
    obs_nodes = np.array([int(np.argmin(np.abs(m0.fe.node_x_m - x))) for x in b.obs_x_m])   # both are nodes
    obs_dof = np.array([[m0.w_dof(layer, k) for k in obs_nodes] for layer in range(m0.n_layers)], dtype=np.int32)
    p = m0.n_layers - 1
    pad_dof = np.array([[m0.w_dof(p, m0.fe.sleeper_nodes[i]), m0.sleeper_dof(i)] for i in b.obs_sleepers],
                       dtype=np.int32)
    n_out = b.n_out
    nl = m0.n_layers
    diag = np.zeros((V, LY.N_DG), dtype=np.int32)
    diag[:, LY.DG_STATUS] = -1
    return dict(st=st, inv_m=inv_m, grav=grav, kval=kval, cval=cval, indptr=pattern.indptr.astype(np.int32),
                indices=pattern.indices.astype(np.int32), c_indptr=c_pattern.indptr.astype(np.int32),
                c_indices=np.ascontiguousarray(c_pattern.indices, dtype=np.int32), fsc=fsc, wheel_x0=np.array([m.wheel_x0_m for m in b.models]),
                eta_r=np.ascontiguousarray(b.tables.rail_m), eta_w=np.ascontiguousarray(b.tables.wheel_m),
                obs_dof=obs_dof, pad_dof=pad_dof, pad_kc=pad_kc, wheel_scr=np.zeros((V, LY.N_WS, 4)), diag=diag,
                o_force=np.zeros((V, n_out, 4)), o_veh=np.zeros((V, n_out, 3, 10)), o_wr=np.zeros((V, n_out, 3, 4)),
                o_obs=np.zeros((V, n_out, 2, nl, len(b.obs_x_m))), o_pad=np.zeros((V, n_out, len(b.obs_sleepers))),
                cint=np.array([np.atleast_2d(m.interior_m_per_N).ravel() for m in b.models]))


PER_VARIANT_KEYS = ("st", "inv_m", "grav", "kval", "cval", "fsc", "wheel_x0", "eta_r", "eta_w", "pad_kc",
                    "wheel_scr", "diag", "o_force", "o_veh", "o_wr", "o_obs", "o_pad", "cint")


def run_arrays(arrays: dict, n_layers: int, n_nodes: int, n_steps: int, decim: int, dt: float, psi: float,
               phi: float, dx: float, chunk: int, progress: Callable[[int], None] | None = None,
               on_chunk: Callable[[dict, int], None] | None = None, output_mean: bool = False) -> dict:
    """Run the assembled-system kernels on prepared arrays (in place); Taichi must be initialised.
    Shapes and step counts are checked first (ValueError, nothing launched)."""
    check_launch(arrays, PER_VARIANT_KEYS, n_steps, decim, chunk, output_mean)
    n_dof = arrays["inv_m"].shape[1]
    if arrays["indptr"].shape[0] != n_dof + 1 or arrays["kval"].shape[1] != arrays["indices"].shape[0] \
            or arrays["c_indptr"].shape[0] != n_dof + 1 or arrays["cval"].shape[1] != arrays["c_indices"].shape[0] \
            or arrays["cval"].shape[0] != arrays["kval"].shape[0] or arrays["st"].shape[2] != n_dof:
        raise ValueError(f"FE arrays disagree: {n_dof} DOFs (inv_m), indptr {arrays['indptr'].shape}, indices "
                         f"{arrays['indices'].shape}, kval {arrays['kval'].shape}, c_indptr {arrays['c_indptr'].shape}, "
                         f"c_indices {arrays['c_indices'].shape}, cval {arrays['cval'].shape}, st {arrays['st'].shape}")
    from kernels.assembled_vtcd import build_kernels
    from .runtime import kernel_lanes
    return time_loop(build_kernels(n_layers, kernel_lanes()), arrays, {"n_nodes": n_nodes, "dx": dx}, n_steps, decim, dt, psi, phi, chunk,
                     progress, on_chunk, output_mean)


class FERails:
    """The finite-element family: rail.model fe-timoshenko, fe-double-timoshenko and fe-euler."""

    name = "fe"
    per_variant_keys = PER_VARIANT_KEYS

    @staticmethod
    def kernel_layout(rail) -> dict:
        """The rail inputs that change the compiled kernel or its array shapes (equal in a batch)."""
        return {"rail.web.kind": "none", "rail.elements_per_bay": rail.elements_per_bay,
                "rail.fe_element": rail.fe_element}

    @staticmethod
    def size(variants: list[RunConfig], n_sleepers: int, length_m: float, sleeper_spacing_m: float,
             web: str) -> tuple[int, int]:
        """(0 modes, DOFs with the vehicle) of a rail of ``n_sleepers`` bays."""
        return 0, fe_dof(n_sleepers, variants[0].rail)

    @staticmethod
    def size_field(rail) -> tuple[str, object] | None:
        return None

    @staticmethod
    def describe(rail, n_modes: int) -> str:
        return f"{rail.elements_per_bay} elements per bay"

    @staticmethod
    def geometry(variants: list[RunConfig], length_m: float, sleeper_spacing_m: float,
                 min_length_m: float) -> TrackGeometry:
        return geometry(length_m, sleeper_spacing_m, 0)

    build = staticmethod(build_fe_model)
    max_dof = 200_000         # sparse set-up: banded LU static solve, stability from a 40-bay surrogate

    @staticmethod
    def assemble(model) -> tuple:
        """(mass vector, K, C) as sparse matrices: nothing dense at any rail length."""
        return model.sparse_matrices()
    surrogate_stability = staticmethod(surrogate_stability)
    kernel_arrays = staticmethod(kernel_arrays)

    @staticmethod
    def run_settings(b) -> dict:
        """Keyword arguments of :func:`run_arrays` (picklable) for a prepared batch."""
        cfg0 = b.variants[0].run
        return dict(n_layers=b.models[0].n_layers, n_nodes=b.models[0].n_nodes, n_steps=b.n_steps,
                    decim=b.decim, dt=b.dt_s, psi=cfg0.alpha, phi=cfg0.beta, dx=b.tables.dx_m,
                    chunk=cfg0.chunk_steps, output_mean=cfg0.output_filter == "mean")

    run = staticmethod(run_arrays)

    @staticmethod
    def step_cost_s(rail, n_sleepers: int, n_modes: int) -> float:
        """Rough one-core time of one variant-step [s] (RATE_FE, SPECTRAL_FE_COST)."""
        return fe_dof(n_sleepers, rail) * (SPECTRAL_FE_COST if is_spectral(rail) else 1.0) / RATE_FE

    @classmethod
    def cost_estimate(cls, variants: list[RunConfig], n_sleepers: int, length_m: float) -> dict:
        """DOFs, a time-step guess and core-seconds for a batch (no eigen-analysis)."""
        c = variants[0]
        r = c.rail
        nl = r.n_layers
        # automatic steps measured (docs/model.md): GLL-lumped order-4 elements need ~2.5x smaller
        dt = c.run.time_step_s or 8e-5 / r.elements_per_bay / nl / (2.5 if is_spectral(r) else 1.0)
        steps = int(c.run.duration_s / dt)
        setup = 6.0 * (nl * r.elements_per_bay / 16.0) ** 2.5
        core = len(variants) * (steps * cls.step_cost_s(r, n_sleepers, 0) + setup) + COMPILE_S
        return {"dof": fe_dof(n_sleepers, r), "steps_guess": steps, "core_s": core}
