"""One variant's coupled vehicle-track model: coefficients for the kernel, the assembled linear
matrices (for static equilibrium and the stability check), and the static solve.

Generalised coordinates x (all vertical quantities positive downward)::

    x[0:10]                     vehicle (see workbench.model.vehicle)
    x[10 + l*2NM + k]           bending modal coordinate q_k of layer l (0 = single/head, 1 = foot)
    x[10 + l*2NM + NM + k]      rotation modal coordinate r_k of layer l
    x[n_m + s*Ns + c]           static-correction coordinate of set s, column c (n_m = 10 + 2 NM n_layers;
                                workbench.model.rail_residual; absent without contact.residual_flexibility)
    x[n_r + i]                  sleeper i (n_r = n_m + n_sets Ns)
    x[n_r + Ns + i]             ballast block i

Mass matrix: diagonal (vehicle masses/inertias, 1 for modal coordinates, sleeper/ballast
masses). Linear elements (suspensions, rail modes, web, pads, ballast, shear, subgrade) are
spring-dampers with kinematic vectors b: extension e = b . x, K += k b b^T, C += c b b^T.
Contact of wheel j: delta_j = b_j . x - eta_j with b_j = e_{wheel j} - (head displacement at x_wj:
modes Z(x_wj) on q of layer 0 and static-correction shapes), force P_j from
G P^(2/3) + c_rem(x_wj) P = delta_j (Hertz in series with the residual compliance the shapes do not
carry, workbench.model.rail_residual); equations M x'' + C x' + K x = F_g - sum_j P_j b_j.

Gravity acts on the vehicle only: the track is linear, so its self-weight only shifts its
equilibrium; track displacements are measured from the unloaded track.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace

import numpy as np

from .contact import contact_force, contact_stiffness
from ..errors import RailbenchInputError
from .integrator import stability_limit_wdt
from ..inputs.params import RunConfig
from .rail_modal import LayerModal, TrackGeometry, layer_modal, mode_sines
from .rail_residual import Augmentation, build_augmentation
from .vehicle import N_DOF, VehicleMatrices, vehicle_matrices


class CholeskySolver:
    """x = A^-1 r for a symmetric positive definite A by its Cholesky factor A = L L^T, in NumPy
    alone (scipy.linalg.cho_factor / cho_solve without importing SciPy, see _issparse): NumPy has
    no triangular solve, so L is cut into diagonal blocks of ``block`` rows whose (well-conditioned,
    cond(L_ii) <= cond(A)^(1/2)) inverses are formed once, and each solve is a blocked forward and
    back substitution, O(n^2) per right-hand side. np.linalg.LinAlgError unless A is positive
    definite. A 900 x 900 factorisation: 12-19 ms here, against 30-40 ms for np.linalg.inv (measured
    in turn)."""

    def __init__(self, A: np.ndarray, block: int = 128):
        self.L = np.linalg.cholesky(np.asarray(A, dtype=float))
        n = self.L.shape[0]
        self.cuts = list(range(0, n, block)) + [n]
        self.inv_diag = [np.linalg.inv(self.L[a:b, a:b]) for a, b in zip(self.cuts[:-1], self.cuts[1:])]

    def solve(self, r: np.ndarray) -> np.ndarray:
        L = self.L
        y = np.array(r, dtype=float, copy=True)
        spans = list(zip(self.cuts[:-1], self.cuts[1:]))
        for (a, b), Di in zip(spans, self.inv_diag):           # L y = r
            y[a:b] = Di @ (y[a:b] - L[a:b, :a] @ y[:a])
        for (a, b), Di in zip(reversed(spans), reversed(self.inv_diag)):   # L^T x = y
            y[a:b] = Di.T @ (y[a:b] - L[b:, a:b].T @ y[b:])
        return y


def _issparse(A) -> bool:
    """scipy.sparse.issparse(A) without importing SciPy: a sparse matrix exists only once
    scipy.sparse is imported. The modal rails' set-up (the README example) runs on NumPy alone and
    with the stability check cached never imports SciPy (~0.3 s of a process's start here)."""
    sp = sys.modules.get("scipy.sparse")
    return sp is not None and bool(sp.issparse(A))


@dataclass(frozen=True)
class VariantModel:
    cfg: RunConfig
    geom: TrackGeometry
    veh: VehicleMatrices
    layers: tuple[LayerModal, ...]
    masses_per_length_kg_per_m: tuple[float, ...]
    wheel_x0_m: np.ndarray       # [4] rail coordinate of the wheels at t = 0, m
    G_m_per_N2_3: float
    aug: Augmentation | None             # static-correction shapes + wheel residual (None = off)

    @property
    def n_layers(self) -> int:
        return len(self.layers)

    @property
    def n_modes(self) -> int:
        return self.geom.n_modes

    @property
    def n_sets(self) -> int:
        return 0 if self.aug is None else len(self.aug.sets)

    @property
    def n_rail(self) -> int:
        """Vehicle, rail modes and static-correction coordinates."""
        return 10 + 2 * self.n_modes * self.n_layers + self.n_sets * self.geom.n_sleepers

    def aug_index(self, s: int) -> slice:
        a = 10 + 2 * self.n_modes * self.n_layers + s * self.geom.n_sleepers
        return slice(a, a + self.geom.n_sleepers)

    @property
    def n_dof(self) -> int:
        return self.n_rail + 2 * self.geom.n_sleepers

    def q_index(self, layer: int) -> slice:
        s = 10 + layer * 2 * self.n_modes
        return slice(s, s + self.n_modes)

    def r_index(self, layer: int) -> slice:
        s = 10 + layer * 2 * self.n_modes + self.n_modes
        return slice(s, s + self.n_modes)

    @property
    def sleeper_index(self) -> slice:
        return slice(self.n_rail, self.n_rail + self.geom.n_sleepers)

    @property
    def ballast_index(self) -> slice:
        return slice(self.n_rail + self.geom.n_sleepers, self.n_dof)

    def web_coefficients(self) -> dict[str, float]:
        """Continuous web in modal form: head row -k/m_h q_h + k/sqrt(m_h m_f) q_f, foot row
        +k/sqrt(m_h m_f) q_h - k/m_f q_f (same for damping); discrete: per-sleeper k l_s."""
        rail = self.cfg.rail
        out = dict(k_hh=0.0, k_hf=0.0, k_ff=0.0, c_hh=0.0, c_hf=0.0, c_ff=0.0, k_disc=0.0, c_disc=0.0)
        if self.n_layers == 1:
            return out
        mh, mf = self.masses_per_length_kg_per_m
        k, c = rail.web.stiffness_N_per_m2, rail.web.damping_N_s_per_m2
        if rail.web.kind == "continuous":
            out.update(k_hh=k / mh, k_hf=k / math.sqrt(mh * mf), k_ff=k / mf,
                       c_hh=c / mh, c_hf=c / math.sqrt(mh * mf), c_ff=c / mf)
        else:
            ls = self.geom.sleeper_spacing_m
            out.update(k_disc=k * ls, c_disc=c * ls)
        return out

    def free_mask(self) -> np.ndarray:
        """DOFs that move: fixed sleepers/ballast (fewer support layers) and condensed
        rotations are excluded."""
        free = np.ones(self.n_dof, dtype=bool)
        for layer, lm in enumerate(self.layers):
            free[self.r_index(layer)] = ~lm.condensed
        layers = self.cfg.track.support_layers
        if layers < 3:
            free[self.ballast_index] = False
        if layers < 2:
            free[self.sleeper_index] = False
        return free

    def mass_vector(self) -> np.ndarray:
        m = np.ones(self.n_dof)
        m[:N_DOF] = self.veh.mass
        for layer, lm in enumerate(self.layers):
            m[self.q_index(layer)] = 1.0 / lm.inv_mass
        m[self.sleeper_index] = self.cfg.track.sleeper_mass_kg
        m[self.ballast_index] = self.cfg.track.ballast_mass_kg
        return m

    def displacement_rows(self, layer: int, x_m: np.ndarray) -> np.ndarray:
        """[len(x), n_dof] displacement of a rail layer at x_m: modes Z_k(x) on q of the layer plus
        the static-correction shapes of every set (workbench.model.rail_residual)."""
        x = np.atleast_1d(np.asarray(x_m, dtype=float))
        R = np.zeros((len(x), self.n_dof))
        R[:, self.q_index(layer)] = self.layers[layer].norm * mode_sines(self.geom.length_m, self.n_modes, x)
        for s in range(self.n_sets):
            R[:, self.aug_index(s)] = self.aug.shapes_at(s, layer, x)
        return R

    def contact_vectors(self, x_wheels_m: np.ndarray | None = None) -> np.ndarray:
        """[4, n_dof] b_j = e_wheel_j - (head displacement at x_wj)."""
        xw = self.wheel_x0_m if x_wheels_m is None else x_wheels_m
        B = -self.displacement_rows(0, xw)
        for j in range(4):
            B[j, 6 + j] = 1.0
        return B

    def contact_compliance_m_per_N(self, x_wheels_m: np.ndarray | None = None) -> np.ndarray:
        """[4] residual compliance c_rem(x_wj) in series with Hertz, m/N (0 without the correction)."""
        xw = self.wheel_x0_m if x_wheels_m is None else np.asarray(x_wheels_m, dtype=float)
        if self.aug is None:
            return np.zeros(len(xw))
        return self.aug.residual_at(xw)


def build_variant_model(cfg: RunConfig, geom: TrackGeometry, wheel_x0_m: np.ndarray) -> VariantModel:
    rail = cfg.rail
    layers = tuple(
        layer_modal(sec, geom.length_m, geom.n_modes, rail.modal_damping_ratio,
                    rail.rotation_condensation_factor * 2 * math.pi * rail.cutoff_frequency_Hz)
        for sec in rail.layers)
    aug = (augmentation_of(rail, geom.length_m, geom.sleeper_spacing_m, geom.n_modes)
           if cfg.contact.residual_flexibility else None)
    return VariantModel(cfg=cfg, geom=geom, veh=vehicle_matrices(cfg.vehicle), layers=layers,
                        masses_per_length_kg_per_m=tuple(s.mass_per_length_kg_per_m for s in rail.layers),
                        wheel_x0_m=np.asarray(wheel_x0_m, dtype=float), G_m_per_N2_3=cfg.contact.G_m_per_N2_3,
                        aug=aug)


_AUG_CACHE: dict = {}


def augmentation_of(rail, length_m: float, sleeper_spacing_m: float, n_modes: int) -> Augmentation:
    """build_augmentation, cached on the rail sections, web and geometry (variants share it)."""
    key = (repr((rail.layers, rail.web, rail.modal_damping_ratio)), length_m, sleeper_spacing_m, n_modes)
    if key not in _AUG_CACHE:
        if len(_AUG_CACHE) > 64:
            _AUG_CACHE.clear()
        _AUG_CACHE[key] = build_augmentation(rail, length_m, sleeper_spacing_m, n_modes)
    return _AUG_CACHE[key]


def sleeper_point_terms(model: VariantModel) -> list[tuple[np.ndarray, float, float]]:
    """The linear elements that join the rail's modes through point values at the sleepers, as
    (B [Ns, n_dof], stiffness N/m, damping N s/m): each adds k B^T B to K and c B^T B to C. The
    pads (rail layer at the sleeper minus the sleeper) and, on a double beam with a discrete web,
    the web springs (head minus foot). Everything else in ``assemble_linear`` couples the modal
    coordinates mode by mode (block-diagonal) or the supports along the track (banded); these
    terms are dense over the modes but of rank Ns each (the receptance's Woodbury split)."""
    out = []
    ns = model.geom.n_sleepers
    xs = model.geom.sleeper_x_m
    w = model.web_coefficients()
    if model.n_layers == 2 and (w["k_disc"] > 0 or w["c_disc"] > 0):
        out.append((model.displacement_rows(0, xs) - model.displacement_rows(1, xs), w["k_disc"], w["c_disc"]))
    tr = model.cfg.track
    Bp = model.displacement_rows(model.n_layers - 1, xs)
    Bp[:, model.sleeper_index] = -np.eye(ns)          # sleeper DOFs (removed when fixed)
    out.append((Bp, tr.pad_stiffness_N_per_m, tr.pad_damping_N_s_per_m))
    return out


def _add_gram(A: np.ndarray, B: np.ndarray, coef: float) -> None:
    """A += coef B^T B over the columns B touches only (a sleeper row touches the modes of one
    layer, the correction shapes and its sleeper, a ballast row two DOFs: the full n x n product
    was ~40 % of a modal variant's set-up)."""
    cols = np.nonzero(np.any(B != 0, axis=0))[0]
    Bc = B[:, cols]
    A[np.ix_(cols, cols)] += (coef * Bc.T) @ Bc


def assemble_linear(model: VariantModel, sleeper_points: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass vector [n], stiffness [n, n] and damping [n, n] of all linear elements;
    ``sleeper_points`` False leaves out the terms of :func:`sleeper_point_terms`."""
    n = model.n_dof
    M = model.mass_vector()
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    K[:N_DOF, :N_DOF] = model.veh.stiffness
    C[:N_DOF, :N_DOF] = model.veh.damping
    for layer, lm in enumerate(model.layers):
        q, r = model.q_index(layer), model.r_index(layer)
        K[q, q] += np.diag(lm.k_qq)
        K[q, r] += np.diag(lm.k_qr)
        K[r, q] += np.diag(lm.k_qr)
        K[r, r] += np.diag(lm.k_rr)
        C[q, q] += np.diag(lm.c_q)
    for si in range(model.n_sets):
        a = model.aug_index(si)
        K[a, a] += np.diag(model.aug.sets[si].omega2)
        C[a, a] += np.diag(model.aug.sets[si].damping)
    w = model.web_coefficients()
    ns = model.geom.n_sleepers
    if model.n_layers == 2:
        qh, qf = model.q_index(0), model.q_index(1)
        for mat, a, b_, c_ in ((K, w["k_hh"], w["k_hf"], w["k_ff"]), (C, w["c_hh"], w["c_hf"], w["c_ff"])):
            I = np.eye(model.n_modes)
            mat[qh, qh] += a * I
            mat[qh, qf] -= b_ * I
            mat[qf, qh] -= b_ * I
            mat[qf, qf] += c_ * I
    if sleeper_points:
        for B, k, c in sleeper_point_terms(model):
            _add_gram(K, B, k)
            _add_gram(C, B, c)
    tr = model.cfg.track
    si, bi = model.sleeper_index, model.ballast_index
    Bb = np.zeros((ns, n))
    Bb[:, si] = np.eye(ns)
    Bb[:, bi] = -np.eye(ns)
    _add_gram(K, Bb, tr.ballast_stiffness_N_per_m)
    _add_gram(C, Bb, tr.ballast_damping_N_s_per_m)
    if ns > 1:
        Bs = np.zeros((ns - 1, n))
        idx = np.arange(ns - 1)
        Bs[idx, bi.start + idx] = 1.0
        Bs[idx, bi.start + idx + 1] = -1.0
        _add_gram(K, Bs, tr.ballast_shear_stiffness_N_per_m)
        _add_gram(C, Bs, tr.ballast_shear_damping_N_s_per_m)
    K[bi, bi] += tr.subgrade_stiffness_N_per_m * np.eye(ns)
    C[bi, bi] += tr.subgrade_damping_N_s_per_m * np.eye(ns)
    return M, K, C


@dataclass(frozen=True)
class StaticState:
    x: np.ndarray                  # [n_dof] static displacement (fixed DOFs 0)
    wheel_load_N: np.ndarray       # [4]
    compression_m: np.ndarray      # [4] Hertz compression G P^(2/3), m
    contact_stiffness_N_per_m: np.ndarray  # [4] dP/d delta at the static state
    iterations: int


def static_equilibrium(model: VariantModel, eta_at_wheels_m: np.ndarray, K: np.ndarray | None = None,
                       tol_N: float = 1e-6, max_iter: int = 200) -> StaticState:
    """Solve K x + sum_j P_j(b_j.x - eta_j) b_j = F_g by Newton's method: one factorisation of the
    tangent with the contact stiffness of the nominal static wheel load, and each iteration's true
    contact tangent by a rank-4 (Woodbury) correction of it."""
    if K is None:
        _, K, _ = assemble_linear(model)
    free = model.free_mask()
    sparse = _issparse(K)
    Kf = K.tocsc()[free][:, free] if sparse else K[np.ix_(free, free)]
    F = np.zeros(model.n_dof)
    F[:N_DOF] = model.veh.gravity
    Ff = F[free]
    B = model.contact_vectors()[:, free]
    G, c_res = model.G_m_per_N2_3, model.contact_compliance_m_per_N()
    from .vehicle import static_wheel_load_N
    P0 = static_wheel_load_N(model.cfg.vehicle)
    k0 = float(contact_stiffness(np.array([P0]), G, float(np.mean(c_res)))[0])
    if sparse:                       # FE tracks: a sparse LU of the banded tangent (no dense matrix)
        import scipy.sparse as sp
        import scipy.sparse.linalg as spla
        Bs = sp.csc_matrix(B)
        solve = spla.splu((Kf + k0 * (Bs.T @ Bs)).tocsc()).solve
    else:                            # modal tracks (~10^3 DOFs): NumPy alone, see _issparse
        solve = CholeskySolver(Kf + k0 * B.T @ B).solve
    # Newton on the true tangent K + B^T diag(k_t) B by Woodbury on the frozen factorisation:
    # T^-1 r = S r - S B^T (I + D B S B^T)^-1 D B S r, D = diag(k_t - k0), S = (K + k0 B^T B)^-1
    # (a 4 x 4 solve per iteration; quadratic convergence where the frozen tangent crawled, e.g. a
    # wheel load far from the nominal one on a rough start)
    SBt = np.asarray(solve(np.ascontiguousarray(B.T)))           # [n_free, 4]
    BSBt = B @ SBt
    x = np.zeros(free.sum())
    eta = np.asarray(eta_at_wheels_m, dtype=float)
    k_diag = float(np.max(np.abs(Kf.diagonal())))
    worst = math.inf
    for it in range(1, max_iter + 1):
        delta = B @ x - eta
        P = contact_force(delta, G, c_res)
        res = Kf @ x + B.T @ P - Ff
        worst = float(np.max(np.abs(res)))
        kt = contact_stiffness(P, G, c_res)
        # converged: below tol_N, or at the round-off floor of the stiffest term (a very stiff
        # contact, small G, cannot get below ~eps k |x| N)
        floor = 16.0 * np.finfo(float).eps * max(k_diag, float(kt.max(initial=0.0))) * float(np.max(np.abs(x), initial=0.0))
        if worst < max(tol_N, floor):
            break
        # an open contact (P = 0: the wheelset is free, its tangent singular) steps as a spring of the
        # frozen stiffness through delta = 0, P ~ k0 delta < 0: one step brings it to the rail
        # (stepping from its open delta with that stiffness moved it P / k0 ~ 0.04 mm per iteration)
        P_step = np.where(P > 0, P, k0 * np.minimum(delta, 0.0))
        Sr = np.asarray(solve(res + B.T @ (P_step - P)))
        D = np.where(P > 0, kt - k0, 0.0)
        x = x - (Sr - SBt @ np.linalg.solve(np.eye(len(D)) + D[:, None] * BSBt, D * (B @ Sr)))
    else:
        raise RuntimeError(f"static equilibrium did not converge for variant {model.cfg.label!r} in "
                           f"{max_iter} Newton iterations (largest force residual {worst:.3g} N): check "
                           "contact.contact_constant_m_per_N2_3 and the irregularity under the wheels at the "
                           "start (excitation.amplitude_scale, start_m)")
    full = np.zeros(model.n_dof)
    full[free] = x
    delta = B @ x - eta
    P = contact_force(delta, G, c_res)
    kc = contact_stiffness(P, G, c_res)
    return StaticState(x=full, wheel_load_N=P, compression_m=delta - c_res * P,
                       contact_stiffness_N_per_m=kc, iterations=it)


@dataclass(frozen=True)
class StabilityInfo:
    max_frequency_Hz: float
    dt_limit_s: float
    controlling_frequency_Hz: float
    controlling_damping_ratio: float
    exact_check: bool = True        # False: the system is too large for the exact check (3), never verified


def stability(model: VariantModel, static: StaticState, M: np.ndarray, K: np.ndarray, C: np.ndarray,
              psi: float, phi: float, verify_dt: float | None = None, verify_max_dof: int = 800) -> StabilityInfo:
    """Time-step limit of the linearised system (contact tangent at the static state): the free
    DOFs' mass, tangent stiffness and damping, analysed by :func:`linear_stability`."""
    if _issparse(K):                 # only small systems come here (larger ones use a surrogate)
        K, C = K.toarray(), C.toarray()
    free = model.free_mask()
    B = model.contact_vectors()[:, free]
    Kt = K[np.ix_(free, free)] + (B.T * static.contact_stiffness_N_per_m) @ B
    return linear_stability(np.asarray(M, dtype=float)[free], Kt, C[np.ix_(free, free)], psi, phi, verify_dt,
                            verify_max_dof)


STABILITY_VERSION = "stability/3"   # change with _analyse_stability, verified_limit or the integrator's table


def linear_stability(m_free: np.ndarray, Kt: np.ndarray, C: np.ndarray, psi: float, phi: float,
                     verify_dt: float | None = None, verify_max_dof: int = 800) -> StabilityInfo:
    """:func:`_analyse_stability` through the disk cache (workbench.cache): its eigen-analyses are
    the set-up's costliest step (~0.6 s of the README example's ~0.9 s; ~13 s of an FE double
    rail's surrogate), and the same model asks the same question every time it runs. The key holds
    the diagonal mass, the tangent stiffness and the damping bit for bit, and every argument."""
    from .. import cache
    m_free = np.ascontiguousarray(m_free, dtype=float)
    Kt = np.ascontiguousarray(Kt, dtype=float)
    C = np.ascontiguousarray(C, dtype=float)
    key = cache.key_of("stability", STABILITY_VERSION, (m_free, Kt, C), psi=float(psi), phi=float(phi),
                       verify_dt=None if verify_dt is None else float(verify_dt),
                       verify_max_dof=int(verify_max_dof))
    hit = cache.load("stability", key)
    if hit is not None:
        try:
            info = StabilityInfo(**{f: hit[f] for f in _STABILITY_FIELDS})
        except (KeyError, TypeError):
            info = None
        if info is not None and _plausible(info):
            return info
    info = _analyse_stability(m_free, Kt, C, psi, phi, verify_dt, verify_max_dof)
    cache.store("stability", key, {**{f: getattr(info, f) for f in _STABILITY_FIELDS}, "n_dof": int(m_free.size)})
    return info


_STABILITY_FIELDS = ("max_frequency_Hz", "dt_limit_s", "controlling_frequency_Hz", "controlling_damping_ratio",
                     "exact_check")


def _plausible(info: StabilityInfo) -> bool:
    """A cache entry's fields have the types and signs an analysis gives (anything else: a miss)."""
    nums = (info.max_frequency_Hz, info.dt_limit_s, info.controlling_frequency_Hz, info.controlling_damping_ratio)
    return (all(isinstance(x, float) and x >= 0.0 for x in nums) and isinstance(info.exact_check, bool)
            and 0.0 < info.dt_limit_s < math.inf)


def _analyse_stability(m_free: np.ndarray, Kt: np.ndarray, C: np.ndarray, psi: float, phi: float,
                       verify_dt: float | None, verify_max_dof: int) -> StabilityInfo:
    """Time-step limit of M x'' + C x' + Kt x = 0 (M = diag(m_free)) under Zhai's scheme.

    (1) Every undamped mode must satisfy w_i dt <= h_max(zeta_i) (workbench.model.integrator) with
    zeta_i = phi_i^T C phi_i / (2 w_i) for mass-normalised modes phi_i. (2) Damping is far from
    proportional (a pad dashpot acts on a few kilograms of rail foot per short wavelength), so
    local damping rates can exceed what the global modes see: for pure damping the velocity update
    v_{n+1} = v_n + dt ((1 + phi) a_n - phi a_{n-1}) is stable only while
    dt * lambda_max(M^-1 C) <= 2 / (1 + 2 phi) (1 for phi = 1/2, AB2). The limit is the smaller.
    (Measured: a double-beam rail with 768 modes passed (1) at 8.0e-6 s but diverged at 5e-6 s;
    (2) gives 3.3e-6 s.) (3) Both are estimates (a 96-mode double rail: estimate 2.46e-5 s,
    exactly stable only to 0.96 of it). With ``verify_dt`` the step is checked against the exact
    spectral radius of the linearised scheme (3n x 3n amplification matrix) and the limit bisected
    below it if needed; skipped above ``verify_max_dof`` free DOFs (FE double-rail surrogates),
    where the automatic step's 20 % margin and the kernel's divergence check remain."""
    import scipy.linalg as sla
    s = 1.0 / np.sqrt(m_free)
    Ks = Kt * np.outer(s, s)
    Cs = C * np.outer(s, s)
    lam, phi_modes = sla.eigh(Ks, driver="evd")     # divide and conquer: 0.83x the default evr here
    lam = np.maximum(lam, 0.0)
    w = np.sqrt(lam)
    Cs_sparse = _csr_if_sparse(Cs)                   # damping couples neighbours only (FE rails)
    cc = np.sum(phi_modes * (Cs_sparse @ phi_modes), axis=0)
    pos = w > 1e-9
    zeta = np.zeros_like(w)
    zeta[pos] = cc[pos] / (2 * w[pos])
    h = stability_limit_wdt(zeta[pos], psi, phi)
    dts = h / w[pos]
    i = int(np.argmin(dts))
    lam_c = _largest_eigenvalue(Cs, Cs_sparse)
    info = StabilityInfo(max_frequency_Hz=float(w.max() / (2 * math.pi)), dt_limit_s=float(dts[i]),
                         controlling_frequency_Hz=float(w[pos][i] / (2 * math.pi)),
                         controlling_damping_ratio=float(zeta[pos][i]))
    dt_damp = 2.0 / ((1.0 + 2.0 * phi) * lam_c) if lam_c > 0 else math.inf
    if dt_damp < info.dt_limit_s:
        info = StabilityInfo(max_frequency_Hz=info.max_frequency_Hz, dt_limit_s=dt_damp,
                             controlling_frequency_Hz=0.0, controlling_damping_ratio=math.inf)
    # (3) the two criteria are estimates for non-proportional damping: on request, verify a step
    # with the exact spectral radius of the scheme's amplification matrix, bisecting below it
    n_free = m_free.size
    if verify_dt is None or n_free > verify_max_dof:
        return replace(info, exact_check=bool(n_free <= verify_max_dof))
    inv_m = 1.0 / m_free
    Ax = -inv_m[:, None] * Kt
    Av = -inv_m[:, None] * C
    exact = verified_limit(Ax, Av, psi, phi, min(verify_dt, info.dt_limit_s))
    if exact < min(verify_dt, info.dt_limit_s):
        info = StabilityInfo(max_frequency_Hz=info.max_frequency_Hz, dt_limit_s=exact,
                             controlling_frequency_Hz=info.controlling_frequency_Hz,
                             controlling_damping_ratio=info.controlling_damping_ratio)
    return info


def _csr_if_sparse(A: np.ndarray, max_density: float = 0.05):
    """A as CSR when at most max_density of it is non-zero (products then cost nnz, not n^2), else A."""
    import scipy.sparse as sp
    nnz = np.count_nonzero(A)
    return sp.csr_matrix(A) if nnz <= max_density * A.size else A


def _largest_eigenvalue(A: np.ndarray, A_sparse=None, lanczos_above: int = 200) -> float:
    """Largest eigenvalue of the symmetric positive semi-definite matrix A: Lanczos (ARPACK, one
    eigenvalue; a fixed pseudo-random start vector, so the same bits every run and no eigenvector
    it is orthogonal to, as a symmetric start would be to a mirror-symmetric track's antisymmetric
    modes) on its sparse form above ``lanczos_above`` rows (0.03 s against 0.66 s for LAPACK's
    subset solve on an FE surrogate's 2 650 DOFs, equal to 1e-15 there); dense LAPACK below, or
    when ARPACK fails."""
    import scipy.linalg as sla
    import scipy.sparse.linalg as spla
    n = A.shape[0]
    if n > lanczos_above:
        try:
            val = spla.eigsh(A if A_sparse is None else A_sparse, k=1, which="LA", tol=1e-12,
                             v0=np.random.default_rng(0).standard_normal(n), maxiter=20 * n)[0]
            return float(val[0])
        except spla.ArpackError:           # no convergence, or a start vector ARPACK refuses
            pass
    return float(sla.eigh(A, eigvals_only=True, subset_by_index=[n - 1, n - 1])[0])


def amplification_radius(Ax: np.ndarray, Av: np.ndarray, psi: float, phi: float, h: float) -> float:
    """Spectral radius of one Zhai step of x'' = Ax x + Av x' on the state (x, v, a_prev)."""
    import scipy.linalg as sla
    n = Ax.shape[0]
    I = np.eye(n)
    A = np.block([[I + (0.5 + psi) * h * h * Ax, h * I + (0.5 + psi) * h * h * Av, -psi * h * h * I],
                  [(1 + phi) * h * Ax, I + (1 + phi) * h * Av, -phi * h * I],
                  [Ax, Av, np.zeros((n, n))]])
    return float(np.max(np.abs(sla.eigvals(A, check_finite=False))))


def verified_limit(Ax: np.ndarray, Av: np.ndarray, psi: float, phi: float, dt_guess: float,
                   tol: float = 1e-6, steps: int = 6) -> float:
    """Largest dt <= dt_guess (to 1.5 % of it) at which the amplification matrix has spectral
    radius <= 1 + tol (undamped modes sit exactly on the unit circle)."""
    if amplification_radius(Ax, Av, psi, phi, dt_guess) <= 1 + tol:
        return dt_guess
    lo, hi = 0.5 * dt_guess, dt_guess
    while amplification_radius(Ax, Av, psi, phi, lo) > 1 + tol:
        lo, hi = 0.5 * lo, lo
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if amplification_radius(Ax, Av, psi, phi, mid) <= 1 + tol:
            lo = mid
        else:
            hi = mid
    return lo


def nice_step_below(dt: float) -> float:
    """Largest 1, 2, 2.5 or 5 x 10^k not above dt."""
    e = math.floor(math.log10(dt))
    for mant in (5.0, 2.5, 2.0, 1.0):
        cand = mant * 10.0 ** e
        if cand <= dt * (1 + 1e-12):
            return cand
    return 10.0 ** (e - 1) * 5.0


def _cause(info: StabilityInfo) -> str:
    if math.isinf(info.controlling_damping_ratio):
        return "set by the largest local damping rate"
    return (f"set by a mode at {info.controlling_frequency_Hz:.0f} Hz, damping ratio "
            f"{info.controlling_damping_ratio:.3f}")


def check_time_step(dt: float, info: StabilityInfo, safety: float, label: str) -> None:
    allowed = safety * info.dt_limit_s
    if dt > allowed:
        raise RailbenchInputError(
            "run.time_step_s", dt,
            f"allowed: <= {allowed:.4g} s for variant {label!r} "
            f"({safety:g} x stability limit {info.dt_limit_s:.4g} s, {_cause(info)}); "
            f"try time_step_s = {nice_step_below(0.8 * info.dt_limit_s):.3g}")
