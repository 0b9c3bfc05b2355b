"""Modal rails (single and double Timoshenko beams on discrete supports, workbench.model.system):
their size, set-up, time-step surrogate, kernel arrays (layouts in kernels.modal_vtcd), kernel
settings and cost. The engine reaches them only through workbench.engine.families."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from kernels import layout as LY

from ..errors import RailbenchInputError
from ..inputs.params import RunConfig
from ..model.rail_modal import TrackGeometry, choose_n_modes, geometry, make_geometry, mode_sines
from ..model.rail_residual import TABLE_POINTS
from ..model.system import StabilityInfo, assemble_linear, build_variant_model, stability, static_equilibrium
from ..model.vehicle import wheel_offsets_m
from . import sleeper_transform
from .timeloop import COMPILE_S, check_launch, time_loop

SURROGATE_BAYS = 40
# Measured on the 2-core development machine (one worker per batch, full paper studies): modal
# rails ~1.2e9 (sleeper x mode x layer) updates per second; set-up (dense static solve and
# stability eigen-analysis) ~2.5 s per variant.
RATE_MODAL = 1.2e9
SETUP_S = 2.5


def surrogate_stability(cfg: RunConfig, geom: TrackGeometry, psi: float, phi: float,
                        verify_dt: float | None = None) -> StabilityInfo:
    """Time-step limit from a short rail (40 bays) with the same sleeper spacing and the same
    highest modal wavenumber NM pi / L: the limit is set by the shortest waves and the local
    support/web/contact dynamics, not by the rail length (checked against the full model in
    tests/test_integrator.py). Keeps the eigen-analysis O(1) in the rail length.

    The surrogate's mode count is rounded up, never down: with NM = 2 N_s q + r retained modes,
    the static-correction columns c' <= r have their first omitted wavenumber near 2 N_s (q + 1)
    pi / L, far above the rest, and the stiffest of the system's modes lives there. A surrogate
    rounded down to r = 0 had none of them (the seed's rails have NM = 2 N_s + 1: at a stiff pad
    and web its limit read 5.82 us against the full model's 4.39 us, and those runs diverged)."""
    ls = geom.sleeper_spacing_m
    Ls = SURROGATE_BAYS * ls
    nm = max(1, int(math.ceil(geom.n_modes * SURROGATE_BAYS / geom.n_sleepers - 1e-9)))
    g = geometry(Ls, ls, nm)
    m = build_variant_model(cfg, g, 0.5 * Ls + wheel_offsets_m(cfg.vehicle))
    M, K, C = assemble_linear(m)
    st = static_equilibrium(m, np.zeros(4), K)
    return stability(m, st, M, K, C, psi, phi, verify_dt)


def kernel_arrays(b) -> dict:
    """Fill the kernel's input and output arrays (layouts in kernels.modal_vtcd)."""
    V, nm, ns = b.V, b.geom.n_modes, b.geom.n_sleepers
    nl = b.models[0].n_layers
    veh = np.zeros((V, 4, 10))
    vpar = np.zeros((V, LY.N_VP, 10))
    rail = np.zeros((V, 4, 2 * nl, nm))
    rpar = np.zeros((V, LY.N_RP, nl, nm))
    supp = np.zeros((V, 4, 2, ns))
    scal = np.zeros((V, LY.N_SC))
    n_sets = 2 if b.web == "discrete" else 1          # the kernel's static-correction sets (kernels.modal_vtcd)
    n_tab = TABLE_POINTS
    aug = np.zeros((V, 4, n_sets, ns))
    apar = np.zeros((V, LY.N_AP, n_sets, ns))
    atab = np.zeros((V, n_sets * nl * 2, n_tab + 1, ns))   # table points outermost: kernels.modal_vtcd
    cres = np.zeros((V, n_tab * ns + 1))
    crel = np.zeros((V, n_tab * ns + 1))
    obs_psi = np.zeros((V, n_sets * nl, len(b.obs_x_m), ns))
    for v, (m, st) in enumerate(zip(b.models, b.statics)):
        if m.aug is not None:                        # else: inert zero coordinates (no correction)
            for si, rs in enumerate(m.aug.sets):
                aug[v, LY.STATE_X, si] = st.x[m.aug_index(si)]
                apar[v, LY.AP_W2, si] = rs.omega2
                apar[v, LY.AP_C, si] = rs.damping
                apar[v, LY.AP_SL, si] = rs.sleeper_coef
                atab[v, si * nl * 2:(si + 1) * nl * 2] = np.swapaxes(rs.tables.reshape(nl * 2, ns, n_tab + 1), 1, 2)
                for layer in range(nl):
                    obs_psi[v, si * nl + layer] = m.aug.shapes_at(si, layer, b.obs_x_m)
            cres[v] = m.aug.cres_m_per_N
            if m.aug.crel_m_per_N is not None:
                crel[v] = m.aug.crel_m_per_N
        tr = m.cfg.track
        veh[v, LY.STATE_X] = st.x[:10]
        vpar[v, LY.VP_K:LY.VP_K + 10] = m.veh.stiffness
        vpar[v, LY.VP_C:LY.VP_C + 10] = m.veh.damping
        vpar[v, LY.VP_INV_M] = 1.0 / m.veh.mass
        vpar[v, LY.VP_GRAV] = m.veh.gravity
        for layer, lm in enumerate(m.layers):
            rail[v, LY.STATE_X, 2 * layer] = st.x[m.q_index(layer)]
            rail[v, LY.STATE_X, 2 * layer + 1] = st.x[m.r_index(layer)]
            rpar[v, LY.RP_KQQ, layer] = lm.k_qq
            rpar[v, LY.RP_KQR, layer] = lm.k_qr
            rpar[v, LY.RP_KRR, layer] = lm.k_rr
            rpar[v, LY.RP_CQ, layer] = lm.c_q
            rpar[v, LY.RP_MINV, layer] = lm.inv_mass
        supp[v, LY.STATE_X, 0] = st.x[m.sleeper_index]
        supp[v, LY.STATE_X, 1] = st.x[m.ballast_index]
        w = m.web_coefficients()
        scal[v, LY.SC_KP] = tr.pad_stiffness_N_per_m
        scal[v, LY.SC_CP] = tr.pad_damping_N_s_per_m
        scal[v, LY.SC_MS_INV] = 1.0 / tr.sleeper_mass_kg if tr.support_layers >= 2 else 0.0
        scal[v, LY.SC_KB] = tr.ballast_stiffness_N_per_m
        scal[v, LY.SC_CB] = tr.ballast_damping_N_s_per_m
        scal[v, LY.SC_MB_INV] = 1.0 / tr.ballast_mass_kg if tr.support_layers >= 3 else 0.0
        scal[v, LY.SC_KSH] = tr.ballast_shear_stiffness_N_per_m
        scal[v, LY.SC_CSH] = tr.ballast_shear_damping_N_s_per_m
        scal[v, LY.SC_KF] = tr.subgrade_stiffness_N_per_m
        scal[v, LY.SC_CF] = tr.subgrade_damping_N_s_per_m
        for name, idx in (("k_hh", LY.SC_W_KHH), ("k_hf", LY.SC_W_KHF), ("k_ff", LY.SC_W_KFF),
                          ("c_hh", LY.SC_W_CHH), ("c_hf", LY.SC_W_CHF), ("c_ff", LY.SC_W_CFF),
                          ("k_disc", LY.SC_W_KD), ("c_disc", LY.SC_W_CD)):
            scal[v, idx] = w[name]
        scal[v, LY.SC_NORM0] = m.layers[0].norm
        scal[v, LY.SC_NORM1] = m.layers[-1].norm
        scal[v, LY.SC_G] = m.G_m_per_N2_3
        scal[v, LY.SC_LS] = b.geom.sleeper_spacing_m
        scal[v, LY.SC_SPEED] = m.cfg.run.speed_m_per_s
        scal[v, LY.SC_ETA_X0] = b.tables.rail_x0_m[v]
        scal[v, LY.SC_WHEEL_DS] = b.tables.wheel_ds_m[v]
    n_out = b.n_out
    n_obs = len(b.obs_x_m)
    st = sleeper_transform.plan(ns)        # the sleeper table's products by its recursive split
    diag = np.zeros((V, LY.N_DG), dtype=np.int32)
    diag[:, LY.DG_STATUS] = -1
    return dict(
        veh=veh, vpar=vpar, rail=rail, rpar=rpar, supp=supp, scal=scal,
        wheel_x0=np.array([m.wheel_x0_m for m in b.models]),
        st_tab=st.table, st_lv=st.levels, st_perm=st.perm,
        fold_idx=b.geom.fold_index.astype(np.int32), fold_sign=b.geom.fold_sign.astype(np.float64),
        obs_sin=mode_sines(b.geom.length_m, nm, b.obs_x_m), obs_sl=b.obs_sleepers.astype(np.int32),
        eta_r=np.ascontiguousarray(b.tables.rail_m), eta_w=np.ascontiguousarray(b.tables.wheel_m),
        scratch=np.zeros((V, LY.N_SCR, ns)), wheel_scr=np.zeros((V, LY.N_WS, 4)), diag=diag,
        o_force=np.zeros((V, n_out, 4)), o_veh=np.zeros((V, n_out, 3, 10)), o_wr=np.zeros((V, n_out, 3, 4)),
        o_obs=np.zeros((V, n_out, 2, nl, n_obs)), o_pad=np.zeros((V, n_out, len(b.obs_sleepers))),
        aug=aug, apar=apar, atab=atab, cres=cres, crel=crel, wpsi=np.zeros((V, 4, ns)), obs_psi=obs_psi,
    )


STATE_KEYS = ("veh", "vpar", "rail", "rpar", "supp", "scal", "wheel_x0", "aug", "apar", "atab", "cres", "crel", "obs_psi")
PER_VARIANT_KEYS = STATE_KEYS + ("eta_r", "eta_w", "scratch", "wheel_scr", "diag",
                                 "o_force", "o_veh", "o_wr", "o_obs", "o_pad", "wpsi")


def run_arrays(arrays: dict, n_layers: int, web: str, n_steps: int, decim: int, dt: float, psi: float,
               phi: float, L: float, dx: float, chunk: int,
               progress: Callable[[int], None] | None = None,
               on_chunk: Callable[[dict, int], None] | None = None, output_mean: bool = False,
               static_correction: bool = True) -> dict:
    """Run the modal kernels on prepared arrays (in place); Taichi must be initialised.
    ``static_correction`` False compiles the static-correction pieces out (no variant uses them).
    Shapes, step counts and the wheels' travel are checked first (ValueError, nothing launched)."""
    check_launch(arrays, PER_VARIANT_KEYS, n_steps, decim, chunk, output_mean)
    reach = arrays["wheel_x0"][:, 0] + arrays["scal"][:, LY.SC_SPEED] * n_steps * dt
    if np.any(reach > L + 1e-9):
        v = int(np.argmax(reach))
        raise ValueError(f"n_steps = {n_steps} at dt = {dt:g} s takes variant {v}'s leading wheel to x = "
                         f"{reach[v]:.3f} m, beyond the rail (L = {L:.3f} m)")
    from kernels.modal_vtcd import KernelSettings, build_kernels
    from .runtime import kernel_lanes
    advance = build_kernels(KernelSettings(n_layers=n_layers, web=web, static_correction=static_correction,
                                           lanes=kernel_lanes(),
                                           sleeper_fft=bool(np.any(arrays["st_lv"][:, LY.LV_FFT] >= 0))))
    return time_loop(advance, arrays, {"L": L, "dx": dx, **flat_views(arrays)}, n_steps, decim, dt, psi,
                     phi, chunk, progress, on_chunk, output_mean)


def flat_views(arrays: dict) -> dict:
    """rail_flat, supp_flat, aug_flat, atab_flat: [V, -1] views sharing the memory of rail, supp,
    aug, atab (the predictor's layout, kernels.modal_vtcd.predict_block; the static-correction
    shapes' tables, kernels.modal_augmentation.shapes_at_wheels). Only a C-contiguous array reshapes to
    a view (anything else would give a copy, and the predictor would update the copy), so
    anything else is refused."""
    out = {}
    for k in ("rail", "rpar", "supp", "aug", "apar", "atab", "scratch"):
        a = arrays[k]
        if not a.flags.c_contiguous:
            raise ValueError(f"array {k!r} must be C-contiguous (shape {a.shape}): the kernel reads it flat")
        out[f"{k}_flat"] = a.reshape(a.shape[0], -1)
    return out


class ModalRails:
    """The modal family: rail.model modal-timoshenko and modal-double-timoshenko."""

    name = "modal"
    per_variant_keys = PER_VARIANT_KEYS

    @staticmethod
    def kernel_layout(rail) -> dict:
        """The rail inputs that change the compiled kernel or its array shapes (equal in a batch)."""
        return {"rail.web.kind": rail.web.kind if rail.n_layers == 2 else "none", "rail.elements_per_bay": 0,
                "rail.fe_element": "none"}

    @staticmethod
    def size(variants: list[RunConfig], n_sleepers: int, length_m: float, sleeper_spacing_m: float,
             web: str) -> tuple[int, int]:
        """(modes per layer, DOFs with the vehicle) of a rail of ``length_m``."""
        r = variants[0].rail
        nm = choose_n_modes(r, length_m, sleeper_spacing_m)
        n_sets = (2 if web == "discrete" else 1) if variants[0].contact.residual_flexibility else 0
        return nm, 10 + 2 * nm * r.n_layers + (2 + n_sets) * n_sleepers

    @staticmethod
    def size_field(rail) -> tuple[str, object] | None:
        """The input that sets the size, when the user gave one (else the rail length does)."""
        return ("rail.n_modes", rail.n_modes) if rail.n_modes else None

    @staticmethod
    def describe(rail, n_modes: int) -> str:
        return f"{n_modes} modes"

    @staticmethod
    def geometry(variants: list[RunConfig], length_m: float, sleeper_spacing_m: float,
                 min_length_m: float) -> TrackGeometry:
        """The shared geometry; every variant must give the same mode count."""
        geom0 = make_geometry(variants[0].rail, sleeper_spacing_m, min_length_m)
        nms = [choose_n_modes(c.rail, geom0.length_m, sleeper_spacing_m) for c in variants]
        for c, n_c in zip(variants, nms):
            if n_c != nms[0]:
                raise RailbenchInputError("rail.cutoff_frequency_Hz", c.rail.cutoff_frequency_Hz,
                                          f"must give the same number of modes for every variant of a batch "
                                          f"(variant {c.label!r}: {n_c} modes, {variants[0].label!r}: {nms[0]}); "
                                          "run different cutoffs or rail sections as separate batches (a study does)")
        return geometry(geom0.length_m, sleeper_spacing_m, nms[0])

    build = staticmethod(build_variant_model)
    max_dof = 10_000          # dense static solve and eigen-analysis (~0.8 GB per matrix)
    assemble = staticmethod(assemble_linear)
    surrogate_stability = staticmethod(surrogate_stability)
    kernel_arrays = staticmethod(kernel_arrays)

    @staticmethod
    def run_settings(b) -> dict:
        """Keyword arguments of :func:`run_arrays` (picklable) for a prepared batch."""
        cfg0 = b.variants[0].run
        return dict(n_layers=b.models[0].n_layers, web=b.web, n_steps=b.n_steps, decim=b.decim, dt=b.dt_s,
                    psi=cfg0.alpha, phi=cfg0.beta, L=b.geom.length_m, dx=b.tables.dx_m, chunk=cfg0.chunk_steps,
                    output_mean=cfg0.output_filter == "mean",
                    static_correction=any(m.aug is not None for m in b.models))

    run = staticmethod(run_arrays)

    @staticmethod
    def step_cost_s(rail, n_sleepers: int, n_modes: int) -> float:
        """Rough one-core time of one variant-step [s] (RATE_MODAL)."""
        return n_sleepers * n_modes * rail.n_layers / RATE_MODAL

    @classmethod
    def cost_estimate(cls, variants: list[RunConfig], n_sleepers: int, length_m: float) -> dict:
        """DOFs, a time-step guess and core-seconds for a batch (no eigen-analysis)."""
        c = variants[0]
        nl = c.rail.n_layers
        web = c.rail.web.kind if nl == 2 else "none"
        nm, dof = cls.size(variants, n_sleepers, length_m, c.track.sleeper_spacing_m, web)
        dt = c.run.time_step_s or (1.67e-5 if nl == 1 else 4.5e-6)   # automatic steps measured (docs/model.md)
        steps = int(c.run.duration_s / dt)
        core = len(variants) * (steps * cls.step_cost_s(c.rail, n_sleepers, nm) + SETUP_S) + COMPILE_S
        return {"dof": dof, "steps_guess": steps, "core_s": core}
