"""Track receptance (no vehicle) in the frequency domain, for every rail model, with an
independent semi-analytical reference, resonance detection and the EN 15461 decay rate.

Harmonic response x e^{i w t} of (K + i w C - w^2 M) x = F to a unit downward force on the rail
head (layer 0); receptance [m/N] = rail displacement / force. Models:

* ``modal-timoshenko`` / ``modal-double-timoshenko``: the engine's own assembled track matrices
  (workbench.model.system) on a finite simply supported rail;
* ``fe-timoshenko`` / ``fe-double-timoshenko`` / ``fe-euler``: workbench.model.fe_rail;
* ``reference``: an infinitely long Timoshenko rail on N discrete supports (Green's-function
  superposition, :func:`reference_receptance`) - no rail discretisation at all.

Finite tracks are ``n_bays`` long (default 120 bays = 72 m) and driven at their middle bay; the
end effect is reported as the largest |transfer receptance at the last sleeper / drive-point
receptance| over the frequency grid (``end_ratio``; damping in pads and ballast makes it small).
"""

from __future__ import annotations


import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.linalg.lapack import zgbsv
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import RailbenchInputError
from ..model.fe_rail import FE_MODELS, assemble_fe_track
from ..inputs.params import BeamSection, RailParams, TrackParams, VehicleParams
from ..model.rail_modal import geometry, pinned_pinned_estimate_Hz

# EN 15461 measurement positions (sleeper bays from the excitation bay, reference data 5.3)
EN15461_BAYS = np.array([0.5, 0.75, 1, 1.25, 1.5, 1.75, 2, 2.25, 2.5, 2.75, 3, 3.5, 4, 4.5, 5.5, 6.5, 7.5,
                         8.5, 10.5, 12.5, 16.5, 20.5, 24.5, 30.5, 36.5, 42.5, 48.5, 54.5, 66.5])


def timoshenko_green(sec: BeamSection, w: float, x: np.ndarray) -> np.ndarray:
    """Receptance w(x)/F of an infinite free Timoshenko beam under a point force at x = 0 [m/N].

    Fourier transform of  kGA(W'' - Psi') + m w^2 W = -F delta,  EI Psi'' + kGA(W' - Psi) + rhoI w^2 Psi = 0:
    W^(k) = F B(k^2) / D(k), B(s) = EI s + kGA - rhoI w^2, D = a k^4 - b k^2 - c with a = kGA EI,
    b = w^2 (kGA rhoI + m EI), c = m w^2 (kGA - rhoI w^2). With the roots s_1,2 of a s^2 - b s - c,
    W(x) = [B(s1) I(s1) - B(s2) I(s2)] / (a (s1 - s2)), I(s) = -i e^{-i kappa |x|} / (2 kappa),
    kappa = sqrt(s) taken outgoing/decaying (Im kappa < 0, or kappa > 0 if real)."""
    m, rI = sec.mass_per_length_kg_per_m, sec.rotary_inertia_kg_m
    EI, kGA = sec.bending_stiffness_N_m2, sec.shear_stiffness_N
    a = kGA * EI
    b = w * w * (kGA * rI + m * EI)
    c = m * w * w * (kGA - rI * w * w)
    disc = np.sqrt(complex(b * b + 4 * a * c))
    s1, s2 = (b + disc) / (2 * a), (b - disc) / (2 * a)
    x = np.abs(np.asarray(x, dtype=float))
    out = np.zeros(x.shape, dtype=complex)
    for s, sign in ((s1, 1.0), (s2, -1.0)):
        kap = np.sqrt(complex(s))
        if kap.imag > 0 or (kap.imag == 0 and kap.real < 0):
            kap = -kap
        B = EI * s + kGA - rI * w * w
        out += sign * B * (-1j) * np.exp(-1j * kap * x) / (2 * kap)
    return out / (a * (s1 - s2))


def _support_rows(track: TrackParams, w: float, sign: float = 1.0):
    """Complex support stiffnesses k + sign i w c (sign +1: e^{i w t}, -1: e^{-i w t})."""
    iw = sign * 1j * w
    kp = track.pad_stiffness_N_per_m + iw * track.pad_damping_N_s_per_m
    kb = track.ballast_stiffness_N_per_m + iw * track.ballast_damping_N_s_per_m
    kf = track.subgrade_stiffness_N_per_m + iw * track.subgrade_damping_N_s_per_m
    ksh = track.ballast_shear_stiffness_N_per_m + iw * track.ballast_shear_damping_N_s_per_m
    return kp, kb, kf, ksh


def support_stiffness(track: TrackParams, w: float, n_supports: int, sign: float = 1.0) -> np.ndarray:
    """[N, N] dynamic stiffness of N discrete supports seen by the rail: pad forces P = K_s w (w the
    rail at the supports, compression positive), each support the pad - sleeper - ballast block -
    subgrade chain with ballast shear (Zhai's model, as in the time-domain engine). With the
    sleeper (-w^2 Ms zs - kp (w - zs) + kb (zs - zb) = 0) and ballast (-w^2 Mb zb - kb (zs - zb)
    + kf zb + ksh (2 zb - neighbours) = 0) in equilibrium: zb = kb B^-1 zs with B = (-w^2 Mb + kb +
    kf) I + ksh T (T the chain's second difference, free ends), zs = kp S^-1 w with
    S = (-w^2 Ms + kp + kb) I - kb^2 B^-1, so K_s = kp I - kp^2 S^-1: all three diagonal in the
    DCT-II basis that diagonalises T (:func:`_chain_basis`). Two support layers (no ballast
    mass): S = (-w^2 Ms + kp + kb) I; one (sleepers held): K_s = kp I."""
    kp, kb, kf, ksh = _support_rows(track, w, sign)
    N = n_supports
    I = np.eye(N)
    if track.support_layers == 1:
        return kp * I
    a_s = -w * w * track.sleeper_mass_kg + kp + kb
    if track.support_layers == 2:
        return (kp - kp * kp / a_s) * I
    # T = Q diag(lam) Q^T with Q the orthonormal DCT-II basis (the free-end second difference), so
    # B, S and K_s are diagonal in that basis: K_s = Q diag(kappa) Q^T, no inverse
    Q, lam = _chain_basis(N)
    b = -w * w * track.ballast_mass_kg + kb + kf + ksh * lam
    kappa = kp - kp * kp / (a_s - kb * kb / b)
    Qk = Q * kappa
    return Qk.real @ Q.T + 1j * (Qk.imag @ Q.T)


@functools.lru_cache(maxsize=8)
def _chain_basis(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(Q [n, n], lam [n]): the orthonormal DCT-II basis Q[i, k] ~ cos(pi k (i + 1/2) / n) and the
    eigenvalues lam_k = 2 - 2 cos(pi k / n) of the free-end second difference T (T[0, 0] =
    T[n-1, n-1] = 1, 2 elsewhere on the diagonal, -1 beside it): T = Q diag(lam) Q^T (the
    Neumann-boundary case of G. Strang, "The discrete cosine transform", SIAM Review 41 (1999)
    135-147; checked in tests/test_receptance.py)."""
    k = np.arange(n)
    Q = np.cos(np.pi * np.outer(np.arange(n) + 0.5, k) / n)
    Q /= np.sqrt(np.sum(Q * Q, axis=0))
    return Q, 2.0 - 2.0 * np.cos(np.pi * k / n)


def support_point_forces(Gss: np.ndarray, g_force: np.ndarray, track: TrackParams, w: float,
                         sign: float = 1.0) -> np.ndarray:
    """Pad forces P_j [N] (compression positive) of N discrete supports under a rail whose free
    receptances are Gss [N, N] (rail at support i per unit pad force at j, same direction) and
    g_force [N] (rail at support i per unit drive force): w = g - Gss P and P = K_s w
    (:func:`support_stiffness`), i.e. (I + Gss K_s) w = g, an N x N solve. Equal to the 3N x 3N
    system of rail, sleeper and ballast displacements (:func:`support_point_forces_full`, the
    test's oracle) to round-off."""
    Ks = support_stiffness(track, w, len(g_force), sign)
    wr = np.linalg.solve(np.eye(len(g_force)) + Gss @ Ks, g_force)
    return Ks @ wr


def support_point_forces_full(Gss: np.ndarray, g_force: np.ndarray, track: TrackParams, w: float,
                              sign: float = 1.0) -> np.ndarray:
    """:func:`support_point_forces` by the whole 3N x 3N system of rail, sleeper and ballast
    displacements at the supports (w_i + sum_j Gss_ij P_j = g_i, P_j = kp (w_j - zs_j), sleeper
    and ballast in equilibrium; the reference before the reduction, kept as its test's oracle)."""
    N = len(g_force)
    kp, kb, kf, ksh = _support_rows(track, w, sign)
    layers = track.support_layers
    A = np.zeros((3 * N, 3 * N), dtype=complex)
    rhs = np.zeros(3 * N, dtype=complex)
    I = np.eye(N)
    A[:N, :N] = I + Gss * kp
    A[:N, N:2 * N] = -Gss * kp
    rhs[:N] = g_force
    # sleeper: -w^2 Ms zs - kp (w - zs) + kb (zs - zb) = 0
    A[N:2 * N, :N] = -kp * I
    A[N:2 * N, N:2 * N] = (-w * w * track.sleeper_mass_kg + kp + (kb if layers >= 2 else 0.0)) * I
    A[N:2 * N, 2 * N:] = -kb * I if layers == 3 else 0.0
    if layers == 1:
        A[N:2 * N, N:2 * N] = I
        A[N:2 * N, :N] = 0.0
    # ballast: -w^2 Mb zb - kb (zs - zb) + kf zb + ksh (2 zb - neighbours) = 0
    if layers == 3:
        T = 2 * I - np.eye(N, k=1) - np.eye(N, k=-1)
        T[0, 0] = T[-1, -1] = 1.0
        A[2 * N:, N:2 * N] = -kb * I
        A[2 * N:, 2 * N:] = (-w * w * track.ballast_mass_kg + kb + kf) * I + ksh * T
    else:
        A[2 * N:, 2 * N:] = I
    sol = np.linalg.solve(A, rhs)
    return kp * (sol[:N] - sol[N:2 * N])


def support_positions_m(track: TrackParams, n_supports: int) -> np.ndarray:
    """Supports at (j + 1/2) l_s, j centred on 0 (x = 0 is a bay boundary, i.e. mid-span)."""
    return (np.arange(n_supports) - n_supports // 2 + 0.5) * track.sleeper_spacing_m


def reference_receptance(sec: BeamSection, track: TrackParams, freqs_Hz: np.ndarray, x_force_m: float,
                         x_out_m: np.ndarray, n_supports: int = 161, reduced: bool = True) -> np.ndarray:
    """Infinite Timoshenko rail on n_supports discrete supports at (j + 1/2) l_s (j centred on 0),
    the rest of the rail free: w_i = G(x_i - x_F) - sum_j G(x_i - x_j) P_j, P_j the pad forces,
    with each sleeper/ballast block (and the ballast shear chain) as in the time-domain model.
    Returns receptance [len(x_out), n_f] [m/N]. Converges with n_supports (damped supports).
    G(x_i - x_j) depends on |i - j| only (one Green's function per lag) and the supports' sleeper
    and ballast are eliminated first (:func:`support_point_forces`): one N x N solve per point
    (``reduced`` False: the 3N x 3N system, :func:`support_point_forces_full`, for the benchmark)."""
    forces = support_point_forces if reduced else support_point_forces_full
    xs = support_positions_m(track, n_supports)
    out = np.zeros((len(x_out_m), len(freqs_Hz)), dtype=complex)
    lag = np.abs(np.subtract.outer(np.arange(n_supports), np.arange(n_supports)))   # evenly spaced: Toeplitz
    for fi, f in enumerate(freqs_Hz):
        w = 2 * math.pi * f
        Gss = timoshenko_green(sec, w, np.arange(n_supports) * track.sleeper_spacing_m)[lag]
        P = forces(Gss, timoshenko_green(sec, w, xs - x_force_m), track, w)
        out[:, fi] = timoshenko_green(sec, w, np.asarray(x_out_m) - x_force_m) \
            - timoshenko_green(sec, w, np.asarray(x_out_m)[:, None] - xs[None, :]) @ P
    return out


# Limits of a receptance grid (docs/reliability.md): the beam models are meant for <= 5 kHz, one
# frequency costs one sparse solve per model, a track of N bays one factorisation of ~(60 N) DOFs.
MAX_FREQ_HZ = 20000.0
MAX_FREQUENCIES = 20001
MAX_BAYS = 2000


def frequency_grid(fmin_Hz: float, fmax_Hz: float, df_Hz: float, points_per_decade: int = 0) -> np.ndarray:
    """Receptance frequencies [Hz]: ``points_per_decade`` > 0 gives a log-spaced grid from fmin to
    fmax inclusive (ceil(N log10(fmax/fmin)) + 1 points, equal ratio between neighbours), else the
    linear grid fmin, fmin + df, ... <= fmax."""
    if points_per_decade:
        n = int(math.ceil(points_per_decade * math.log10(fmax_Hz / fmin_Hz) - 1e-9)) + 1
        return np.geomspace(fmin_Hz, fmax_Hz, n)
    return np.arange(fmin_Hz, fmax_Hz + 0.5 * df_Hz, df_Hz)


MAX_POINTS_PER_DECADE = 2000


def is_linear_grid(freqs_Hz) -> bool:
    """Whether a frequency grid is equally spaced (else: the log-spaced grid of frequency_grid)."""
    f = np.asarray(freqs_Hz, dtype=float)
    return len(f) < 3 or bool(np.allclose(np.diff(f), f[1] - f[0], rtol=1e-6))


def check_grid(fmin_Hz, fmax_Hz, df_Hz, bays, names: tuple[str, ...], points_per_decade=0) -> None:
    """Refuse a receptance grid before any work: finite numbers, 0 < fmin < fmax <= MAX_FREQ_HZ,
    0 < df <= (fmax - fmin) / 4 (linear grid) or an integer 4 <= points_per_decade <=
    MAX_POINTS_PER_DECADE (log grid, then df is not used), at most MAX_FREQUENCIES points,
    20 <= bays <= MAX_BAYS. ``names``: how the settings (fmin, fmax, df, bays and, optionally,
    points per decade) are called where they were given (option or study field)."""
    import math
    for name, x in zip(names[:3], (fmin_Hz, fmax_Hz, df_Hz)):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise RailbenchInputError(name, x, "must be a finite number [Hz]")
    if not 0 < fmin_Hz < fmax_Hz:
        raise RailbenchInputError(names[0], fmin_Hz, f"allowed: 0 < fmin < fmax = {fmax_Hz:g} [Hz]")
    if fmax_Hz > MAX_FREQ_HZ:
        raise RailbenchInputError(names[1], fmax_Hz, f"allowed: <= {MAX_FREQ_HZ:g} Hz")
    if points_per_decade:
        pname = names[4] if len(names) > 4 else "points_per_decade"
        if isinstance(points_per_decade, bool) or not isinstance(points_per_decade, int) \
                or not 4 <= points_per_decade <= MAX_POINTS_PER_DECADE:
            raise RailbenchInputError(pname, points_per_decade, "allowed: an integer 4 <= points per decade <= "
                                      f"{MAX_POINTS_PER_DECADE} (0: the linear grid of df)")
        n = len(frequency_grid(fmin_Hz, fmax_Hz, 0.0, points_per_decade))
        if n > MAX_FREQUENCIES:
            raise RailbenchInputError(pname, points_per_decade, f"gives {n} frequencies; allowed: <= {MAX_FREQUENCIES}")
        if isinstance(bays, bool) or not isinstance(bays, int) or not 20 <= bays <= MAX_BAYS:
            raise RailbenchInputError(names[3], bays, f"allowed: an integer 20 <= bays <= {MAX_BAYS}")
        return
    if not 0 < df_Hz <= (fmax_Hz - fmin_Hz) / 4:
        raise RailbenchInputError(names[2], df_Hz, f"allowed: 0 < df <= {(fmax_Hz - fmin_Hz) / 4:g} [Hz]")
    n = int((fmax_Hz - fmin_Hz) / df_Hz) + 1
    if n > MAX_FREQUENCIES:
        raise RailbenchInputError(names[2], df_Hz, f"gives {n} frequencies; allowed: <= {MAX_FREQUENCIES} "
                                  f"(df >= {(fmax_Hz - fmin_Hz) / (MAX_FREQUENCIES - 1):.3g} Hz)")
    if isinstance(bays, bool) or not isinstance(bays, int) or not 20 <= bays <= MAX_BAYS:
        raise RailbenchInputError(names[3], bays, f"allowed: an integer 20 <= bays <= {MAX_BAYS}")


@dataclass
class ReceptanceResult:
    model: str
    freqs_Hz: np.ndarray
    drive_names: tuple                   # ('mid_span', 'above_sleeper')
    drive_x_m: np.ndarray                # [2] rail coordinate of the drive points
    point_m_per_N: np.ndarray            # [2, n_f] point receptance of the head (layer 0)
    foot_point_m_per_N: np.ndarray | None  # [2, n_f] foot displacement / force at the drive point
    transfer_x_m: np.ndarray             # [n_pos] offsets from the mid-span drive point
    transfer_m_per_N: np.ndarray         # [n_pos, n_f] head transfer receptance from the mid-span drive
    end_ratio: float                     # max |transfer to the last sleeper| / |point receptance|
    solver: str = ""                     # the linear-algebra path that ran (modal_solver's or fe_solver's method)


def _modal_track(rail: RailParams, track: TrackParams, vehicle: VehicleParams, n_bays: int, residual: bool = True):
    from ..inputs.params import ContactParams, ExcitationParams, RunConfig, RunParams
    from ..model.rail_modal import choose_n_modes
    from ..model.system import build_variant_model
    ls = track.sleeper_spacing_m
    L = n_bays * ls
    g = geometry(L, ls, choose_n_modes(rail, L, ls))
    cfg = RunConfig(label="receptance", vehicle=vehicle, track=track, rail=rail,
                    contact=ContactParams(residual_flexibility=residual),
                    excitation=ExcitationParams(), run=RunParams(speed_m_per_s=0.0, duration_s=1.0))
    m = build_variant_model(cfg, g, np.full(4, L / 2))
    free = m.free_mask()
    free[:10] = False
    return m, free


SMALL_BLOCK = 8        # connected blocks of A0 up to this size are solved as batched dense systems
SINE_TOL = 1e-12       # |entry| / U's largest entry below which an entry of U in the sine basis is a zero
SINE_MAX_COLUMNS = 4   # a small block touching more sine-basis columns disables the sine path
MODAL_METHODS = ("sine", "blocks", "lu")


def sleeper_sine_basis(n_sleepers: int) -> np.ndarray:
    """[Ns, Ns] orthonormal DST-II basis Q[i, c] ~ sin((c + 1) pi (i + 1/2) / Ns) of the values at
    Ns sleepers at the bay centres of a rail of Ns bays (columns scaled to unit norm: Ns/2, and Ns
    for the last column; Strang, SIAM Review 41 (1999) 135-147). Every mode sin(k pi x / L) is +-
    one column at the sleepers (the aliasing of workbench.model.rail_residual)."""
    i = np.arange(n_sleepers) + 0.5
    T = np.sin(np.outer(i, np.arange(1, n_sleepers + 1)) * math.pi / n_sleepers)
    return T / np.sqrt(np.sum(T * T, axis=0))


def _components(K0, C0):
    """Connected components of A0's sparsity graph: (labels, sizes, members sorted by label, starts)."""
    from scipy.sparse.csgraph import connected_components
    coupled = (K0 != 0) | (C0 != 0)
    _, label = connected_components(sp.csr_matrix(coupled), directed=False)
    sizes = np.bincount(label)
    members = np.argsort(label, kind="stable")
    return coupled, sizes, members, np.r_[0, np.cumsum(sizes)]


def modal_solver(m, f_idx: np.ndarray, F: np.ndarray, method: str = "sine"):
    """solve(w) -> A(w)^-1 F for the modal track's free DOFs f_idx, A = K + i w C - w^2 M, by the
    Woodbury identity on A = A0 + U Z U^T: A0 holds every element that couples the modal
    coordinates mode by mode or the supports along the track (sparse, block-diagonal), U [n, r]
    the sleeper-point rows of the pads and of a discrete web
    (workbench.model.system.sleeper_point_terms; r = Ns or 2 Ns) and Z = diag(k + i w c). Then
    A^-1 F = X_F - A0^-1 U (I + Z U^T A0^-1 U)^-1 Z U^T X_F with X_F = A0^-1 F: one r x r
    dense solve instead of the n x n one (n ~ 7 Ns for a single rail).

    A0 falls apart into independent blocks (the connected components of its sparsity graph: a
    mode with its partner in the other layer and the correction shapes it couples to, 1-3 DOFs;
    the sleeper-ballast chain along the track). Blocks of up to SMALL_BLOCK DOFs are solved as
    batched dense systems, the rest by one sparse LU in natural order. Methods:

    * ``sine`` (default): U's sleeper rows written in the DST-II basis Q of the sleeper values
      (:func:`sleeper_sine_basis`). With the sleepers at the bay centres every mode sin(k pi x/L)
      and every static-correction shape is one column of that table at the sleepers
      (workbench.model.rail_residual), so U Q has one entry per term on every rail DOF and
      U^T A0^-1 U is assembled block by block from 1-4 entries each, O(n); Z is the same scalar
      at every sleeper of a term, so Q^T Z Q = Z and the identity is unchanged. Only the
      sleeper-ballast chain gives a dense Ns x Ns part. Where U Q is not that sparse (checked:
      U Q Q^T = U within 1e-11 of U's largest entry, at most SINE_MAX_COLUMNS columns per small
      block) the solver falls back to ``blocks``; ``solve.method`` says which ran. Where the
      capacitance's columns not touched by the chain couple only to themselves (a discrete web),
      they are eliminated first (a diagonal Schur complement) and the dense solve is Ns x Ns.
    * ``blocks``: the same split with U in the physical sleeper basis: X_U = A0^-1 U and
      U^T X_U as dense products over the rows U touches (the previous default);
    * ``lu``: one sparse LU for the whole of A0 (the path before the block split; a test runs it).

    All equal the dense solve of the whole system within 1e-9 (tests/test_receptance.py)."""
    from ..model.system import assemble_linear, sleeper_point_terms
    if method not in MODAL_METHODS:
        raise ValueError(f"modal_solver method = {method!r}: allowed {MODAL_METHODS}")
    M, K0, C0 = assemble_linear(m, sleeper_points=False)
    n = len(f_idx)
    ix = np.ix_(f_idx, f_idx)
    K0, C0 = K0[ix], C0[ix]
    Mf = np.asarray(M[f_idx], dtype=float)                 # lumped: the diagonal mass [kg or kg m^2]
    coupled, sizes, members, starts = _components(K0, C0)
    small = 0 if method == "lu" else SMALL_BLOCK
    groups = []                                            # (idx [nb, s], K [nb, s, s], C, M) per block size
    for size in sorted(set(sizes[sizes <= small].tolist())):
        comps = np.nonzero(sizes == size)[0]
        idx = np.stack([members[starts[c]:starts[c] + size] for c in comps])
        groups.append((idx, K0[idx[:, :, None], idx[:, None, :]], C0[idx[:, :, None], idx[:, None, :]],
                       Mf[idx][:, :, None] * np.eye(size)))
    big = np.sort(np.concatenate([members[starts[c]:starts[c + 1]] for c in np.nonzero(sizes > small)[0]]
                                 or [np.zeros(0, dtype=int)]))
    if big.size:                                           # one CSC pattern; per frequency only the values
        bix = np.ix_(big, big)
        pattern = sp.csc_matrix((coupled[bix] | np.eye(big.size, dtype=bool)).astype(float))
        prow = pattern.indices
        pcol = np.repeat(np.arange(big.size), np.diff(pattern.indptr))
        kb, cb = K0[bix][prow, pcol], C0[bix][prow, pcol]
        mb = np.where(prow == pcol, Mf[big][pcol], 0.0)

    def factor_big(w):
        # natural order: the sleeper-ballast chain factors without fill (COLAMD, MMD: slower here)
        A0 = sp.csc_matrix((kb + 1j * w * cb - w * w * mb, pattern.indices, pattern.indptr), shape=pattern.shape)
        return spla.splu(A0, permc_spec="NATURAL")

    terms = sleeper_point_terms(m)
    U = np.hstack([B[:, f_idx].T for B, _, _ in terms])
    kz = np.concatenate([np.full(B.shape[0], k) for B, k, _ in terms])
    cz = np.concatenate([np.full(B.shape[0], c) for B, _, c in terms])
    r = U.shape[1]
    if method == "sine":
        sine = _sine_plan(U, [B.shape[0] for B, _, _ in terms], groups, big)
        if sine is not None:
            solve = _sine_solve(sine, groups, big, factor_big, F, kz, cz, n)
            solve.method = "sine"
            return solve
    on = np.nonzero(np.any(U != 0, axis=1))[0]             # rows U touches
    Ut = np.ascontiguousarray(U[on].T)                     # real: U^T X as two real products (half the work)
    rhs = np.hstack([U, F]).astype(complex)

    def solve(w):
        X = np.empty((n, rhs.shape[1]), dtype=complex)
        for idx, Kb, Cb, Mb in groups:
            X[idx] = np.linalg.inv(Kb + 1j * w * Cb - w * w * Mb) @ rhs[idx]    # 5x a batched solve here
        if big.size:
            X[big] = factor_big(w).solve(rhs[big])
        Xo = X[on]
        S = Ut @ Xo.real + 1j * (Ut @ Xo.imag)            # [r, r + n_rhs]: U^T A0^-1 [U, F]
        z = (kz + 1j * w * cz)[:, None]
        Y = np.linalg.solve(np.eye(r) + z * S[:, :r], z * S[:, r:])
        return X[:, r:] - X[:, :r] @ Y
    solve.method = "lu" if method == "lu" else "blocks"
    return solve


def _sine_plan(U, term_rows, groups, big):
    """U in the sleepers' sine basis, as the sine path of :func:`modal_solver` uses it, or None
    where it is not sparse enough (then the caller falls back to the physical basis)."""
    ns = term_rows[0]
    if any(t != ns for t in term_rows):
        return None
    Q = sleeper_sine_basis(ns)
    Us = np.hstack([U[:, j * ns:(j + 1) * ns] @ Q for j in range(len(term_rows))])   # [n, r]
    Us[np.abs(Us) <= SINE_TOL * np.max(np.abs(Us), initial=0.0)] = 0.0
    back = np.hstack([Us[:, j * ns:(j + 1) * ns] @ Q.T for j in range(len(term_rows))])
    if np.max(np.abs(back - U), initial=0.0) > 1e-11 * max(np.max(np.abs(U), initial=0.0), 1e-300):
        return None
    plan = []                                              # per group: (J [nb, j], Ub [nb, s, j])
    for idx, *_ in groups:
        touched = Us[idx] != 0                             # [nb, s, r]
        cols = np.any(touched, axis=1)                     # [nb, r]
        nj = int(cols.sum(axis=1).max(initial=0))
        if nj > SINE_MAX_COLUMNS:
            return None
        J = np.zeros((len(idx), max(nj, 1)), dtype=int)
        Ub = np.zeros((len(idx), idx.shape[1], max(nj, 1)))
        for b in range(len(idx)):                          # set-up only: a few hundred blocks
            jb = np.nonzero(cols[b])[0]
            J[b, :len(jb)] = jb
            Ub[b, :, :len(jb)] = Us[idx[b]][:, jb]         # padding columns keep U = 0 (add nothing)
        plan.append((J, Ub))
    Jbig = np.nonzero(np.any(Us[big] != 0, axis=0))[0] if big.size else np.zeros(0, dtype=int)
    dense = np.zeros(Us.shape[1], dtype=bool)
    dense[Jbig] = True
    # the columns the chain does not touch: do they couple only to themselves? (pattern of the small blocks)
    pat = np.zeros((Us.shape[1], Us.shape[1]), dtype=bool)
    for J, Ub in plan:
        live = np.any(Ub != 0, axis=1)                     # [nb, j]
        for b in range(len(J)):
            jb = J[b][live[b]]
            pat[np.ix_(jb, jb)] = True
    E, D = np.nonzero(~dense)[0], np.nonzero(dense)[0]
    schur = None
    if E.size and not np.any(pat[np.ix_(E, E)] & ~np.eye(E.size, dtype=bool)):
        schur = dict(E=E, D=D, DE=np.nonzero(pat[np.ix_(D, E)]), ED=np.nonzero(pat[np.ix_(E, D)]))
    return dict(Us=sp.csr_matrix(Us), UsT=sp.csr_matrix(Us.T), plan=plan, Jbig=Jbig,
                Ubig=np.ascontiguousarray(Us[big][:, Jbig]).astype(complex), schur=schur)


def _sine_solve(sine, groups, big, factor_big, F, kz, cz, n):
    """The per-frequency solve of :func:`modal_solver`'s sine path (see there)."""
    Us, UsT, plan, Jbig, Ubig, schur = (sine[k] for k in ("Us", "UsT", "plan", "Jbig", "Ubig", "schur"))
    r = Us.shape[1]
    nF = F.shape[1]
    nJ = len(Jbig)
    Fg = [F[idx] for idx, *_ in groups]
    Fbig = F[big]
    flat = []                                              # where each block adds into S (flat index, few distinct)
    for J, _ in plan:
        target, slot = np.unique((J[:, :, None] * r + J[:, None, :]).ravel(), return_inverse=True)
        flat.append((target, slot.ravel()))
    on = np.nonzero(np.any(Ubig != 0, axis=1))[0]          # the chain's rows the pads touch (the sleepers)
    UbigT_on = np.ascontiguousarray(Ubig[on].real.T)
    contiguous = len(Jbig) > 0 and np.array_equal(Jbig, np.arange(Jbig[0], Jbig[0] + len(Jbig)))
    chain_at = (slice(Jbig[0], Jbig[0] + len(Jbig)),) * 2 if contiguous else np.ix_(Jbig, Jbig)
    if schur is not None:                                  # CSR patterns of M_DE and M_ED, filled per frequency
        E, D, (i, j), (k, l) = schur["E"], schur["D"], schur["DE"], schur["ED"]
        csr_DE = sp.csr_matrix((np.arange(1.0, len(i) + 1), (i, j)), shape=(len(D), len(E)))
        csr_ED = sp.csr_matrix((np.arange(1.0, len(k) + 1), (k, l)), shape=(len(E), len(D)))
        at_DE = (D[i][csr_DE.data.astype(int) - 1], E[j][csr_DE.data.astype(int) - 1])
        at_ED = (E[k][csr_ED.data.astype(int) - 1], D[l][csr_ED.data.astype(int) - 1])
        e_of_DE = j[csr_DE.data.astype(int) - 1]
        csr_DE.data, csr_ED.data = csr_DE.data.astype(complex), csr_ED.data.astype(complex)
        at_DD = np.ix_(D, D)
    UbTs = [np.ascontiguousarray(np.swapaxes(Ub, 1, 2)) for _, Ub in plan]

    def solve(w):
        S = np.zeros(r * r, dtype=complex)
        XF = np.empty((n, nF), dtype=complex)
        inverses = []
        for (idx, Kb, Cb, Mb), (J, Ub), UbT, Fb, at in zip(groups, plan, UbTs, Fg, flat):
            Ai = np.linalg.inv(Kb + 1j * w * Cb - w * w * Mb)            # [nb, s, s]
            inverses.append(Ai)
            XF[idx] = Ai @ Fb
            part = (UbT @ (Ai @ Ub)).ravel()                             # U_b^T A_b^-1 U_b [nb, j, j]
            target, slot = at
            S[target] += np.bincount(slot, part.real, len(target)) + 1j * np.bincount(slot, part.imag, len(target))
        S = S.reshape(r, r)
        lu = None
        if big.size:
            lu = factor_big(w)
            X = lu.solve(np.hstack([Ubig, Fbig]))
            Xo = X[on, :nJ]
            S[chain_at] += (UbigT_on @ Xo.view(float)).view(complex)       # a real matrix times complex: one real GEMM
            XF[big] = X[:, nJ:]
        SF = UsT @ XF                                                    # [r, nF]: U^T A0^-1 F
        z = (kz + 1j * w * cz)[:, None]
        Mc = z * S
        Mc[np.diag_indices(r)] += 1.0                                    # I + Z U^T A0^-1 U
        b = z * SF
        d = Mc[E, E] if schur is not None else None
        if schur is None or np.min(np.abs(d)) <= 1e-12 * np.max(np.abs(Mc)):   # (a vanishing pivot: no elimination)
            Y = np.linalg.solve(Mc, b)
        else:                                                            # E couples only to itself: eliminate it
            csr_DE.data[:] = Mc[at_DE] / d[e_of_DE]                     # M_DE diag(d)^-1
            csr_ED.data[:] = Mc[at_ED]
            Y = np.empty_like(b)
            Y[D] = np.linalg.solve(Mc[at_DD] - (csr_DE @ csr_ED).toarray(), b[D] - csr_DE @ b[E])
            Y[E] = (b[E] - csr_ED @ Y[D]) / d[:, None]
        V = Us @ Y                                                       # [n, nF]
        out = XF
        for (idx, *_), Ai in zip(groups, inverses):
            out[idx] -= Ai @ V[idx]
        if lu is not None:
            out[big] -= lu.solve(V[big])
        return out
    return solve


FE_RESIDUAL_TOL = 1e-9     # relative residual above which an unpivoted FE factorisation is redone with pivoting
FE_METHODS = ("condensed", "ordered", "pivoted")


class FESolverStats:
    """Counts of an FE solver's solves: ``condensed`` and ``unpivoted`` accepted, ``pivoted``
    (the default factorisation, or the fall-back of a rejected solve)."""

    def __init__(self):
        self.condensed = 0
        self.unpivoted = 0
        self.pivoted = 0


def _dense_blocks(A: sp.csr_matrix, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """[nc, s, t] dense A[rows[c]][:, cols[c]] of each cell c (rows [nc, s], cols [nc, t]; a
    column index -1 is padding and gives zeros)."""
    nc, s = rows.shape
    t = cols.shape[1]
    R = A[rows.ravel()].tocsr()
    R.sum_duplicates()
    R = R.tocoo()
    cell = R.row // s
    order = np.argsort(cols, axis=1, kind="stable")
    n = A.shape[1] + 1
    keys = (np.arange(nc)[:, None] * n + np.take_along_axis(cols, order, axis=1) + 1).ravel()   # sorted
    want = cell * n + R.col + 1
    pos = np.minimum(np.searchsorted(keys, want), keys.size - 1)
    hit = keys[pos] == want
    out = np.zeros((nc, s, t))
    out[cell[hit], R.row[hit] % s, order[cell[hit], pos[hit] - cell[hit] * t]] = R.data[hit]
    return out


MAX_BAND = 200     # condensed FE tracks: widest band (kl + ku) of the reduced system solved banded


def _cell_plan(fe, K, C, M):
    """The FE track cut at its element ends: the DOFs at an element's end nodes and at the
    sleepers (rail nodes, sleeper, ballast) are the boundary, the interior nodes of one element
    (both layers) one cell; None where there are none (elements without interior nodes) or the
    reduced system is not banded along the track (kl + ku > MAX_BAND)."""
    from scipy.sparse.csgraph import connected_components
    x = fe.free_dof_x_m()
    bnd = np.isin(x, np.union1d(fe.node_x_m[::fe.order], fe.node_x_m[fe.sleeper_nodes]))
    Bi, Ii = np.nonzero(bnd)[0], np.nonzero(~bnd)[0]
    if Bi.size == 0 or Ii.size == 0:
        return None
    pat = (abs(K) + abs(C) + abs(M)).tocsr()
    _, lab = connected_components(pat[Ii][:, Ii], directed=False)
    local = np.full(K.shape[0], -1)
    local[Bi] = np.arange(Bi.size)                         # boundary DOF -> reduced index
    PIB = pat[Ii][:, Bi].tocsr()
    cells = {}
    for c in range(lab.max() + 1):
        mem = np.nonzero(lab == c)[0]
        nb = np.unique(PIB[mem].indices)
        cells.setdefault((mem.size, nb.size), []).append((Ii[mem], Bi[nb]))
    groups = []
    Kr, Cr, Mr = (A.tocsr() for A in (K, C, M))
    for _, cs in sorted(cells.items()):
        ii = np.stack([a for a, _ in cs])                  # [nc, s] interior DOFs (free numbering)
        bb = np.stack([b for _, b in cs])                  # [nc, nb] boundary neighbours (free numbering)
        blocks = {name: (_dense_blocks(A, ii, ii), _dense_blocks(A, ii, bb), _dense_blocks(A, bb, ii))
                  for name, A in (("K", Kr), ("C", Cr), ("M", Mr))}
        # cells with the same matrices (every element of a uniform rail): solved once per frequency
        flat = np.concatenate([b.reshape(len(ii), -1) for name in "KCM" for b in blocks[name]], axis=1)
        _, first, uid = np.unique(flat, axis=0, return_index=True, return_inverse=True)
        blocks = {name: tuple(b[first] for b in blocks[name]) for name in "KCM"}
        groups.append(dict(ii=ii, bb=bb, lb=local[bb], blocks=blocks, uid=uid.ravel()))
    # reduced matrix on the boundary, in track order (sleeper and ballast before the rail at a station)
    nB = Bi.size
    order = np.lexsort((np.arange(nB), fe.free_dof_on_rail()[Bi], x[Bi]))   # reduced position -> boundary index
    rank = np.empty(nB, dtype=int)
    rank[order] = np.arange(nB)
    PBB = pat[Bi][:, Bi].tocoo()
    r_all = [rank[PBB.row]] + [np.repeat(rank[g["lb"]], g["lb"].shape[1], axis=1).ravel() for g in groups]
    c_all = [rank[PBB.col]] + [np.tile(rank[g["lb"]], (1, g["lb"].shape[1])).ravel() for g in groups]
    r_all.append(np.arange(nB))
    c_all.append(np.arange(nB))
    pattern = sp.csc_matrix((np.ones(sum(len(a) for a in r_all)), (np.concatenate(r_all), np.concatenate(c_all))),
                            shape=(nB, nB))
    pattern.sum_duplicates()
    pattern.sort_indices()
    key = pattern.indices + nB * np.repeat(np.arange(nB), np.diff(pattern.indptr))   # sorted: column-major

    def slot(r, c):
        return np.searchsorted(key, r + nB * c)
    base = {name: np.zeros(pattern.nnz) for name in "KCM"}
    for name, A in (("K", Kr), ("C", Cr), ("M", Mr)):
        Ab = A[Bi][:, Bi].tocoo()
        np.add.at(base[name], slot(rank[Ab.row], rank[Ab.col]), Ab.data)
    for g in groups:
        lb = rank[g["lb"]]
        g["slots"] = slot(lb[:, :, None], lb[:, None, :]).ravel()           # where each cell's Schur term goes
        g["rows"] = lb                                                      # reduced rows of its boundary neighbours
    prow = pattern.indices                                                  # LAPACK band storage of the reduced matrix
    pcol = np.repeat(np.arange(nB), np.diff(pattern.indptr))
    kl, ku = int(max(np.max(prow - pcol), 0)), int(max(np.max(pcol - prow), 0))
    if kl + ku > MAX_BAND:                                                  # not banded along the track
        return None
    band = ((kl + ku + prow - pcol) * nB + pcol, (2 * kl + ku + 1, nB), kl, ku)
    return dict(Bi=Bi, order=order, rank=rank, base=base, groups=groups, band=band)


def fe_solver(fe, F: np.ndarray, method: str = "condensed", residual_tol: float = FE_RESIDUAL_TOL):
    """solve(w) -> A(w)^-1 F for an FE track, A = K + i w C - w^2 M (complex symmetric, sparse).

    ``condensed`` (default): the interior nodes of every spectral element (one cell: 12 DOFs for
    a double rail of order-4 elements) couple only to each other and to the element's two end
    nodes, so they are eliminated exactly, element by element (dynamic condensation:
    S = A_BB - sum_c A_Bc A_cc^-1 A_cB; A_cc^-1 once per distinct element matrix, i.e. once for a
    uniform rail, and batched over the cells' loads). The reduced system on the element ends and
    the supports is banded in track order (about 10 DOFs either side of the diagonal) and solved
    by LAPACK's banded LU with partial pivoting (zgbsv; 1.6x SuperLU on it), and each cell's
    DOFs follow from its ends' solution. A cell's A_cc is singular only at a natural frequency of one
    element with both ends held (far above the grid: the element is a quarter bay long); the
    residual check below catches that and any other breakdown. Elements without interior nodes
    (IIE, Hermite) are solved as ``ordered``.

    ``ordered``: the whole system with the DOFs in order along the track (FETrack.free_dof_x_m,
    the sleeper and ballast before the rail at a sleeper: 7 % less fill; the matrix is then
    banded, about one bay of DOFs wide: the ballast shear spans a bay), factorised by SuperLU in
    that order without pivoting (symmetric mode), on a CSC pattern built once.

    No pivoting is not guaranteed stable for an indefinite A, nor condensation accurate where a
    cell is near its own resonance, so every solve of both is checked:
    if the relative residual max|A u - F| / max|F| exceeds ``residual_tol`` (or the factorisation
    breaks down), the point is solved again by SuperLU's default pivoted factorisation.
    ``pivoted``: that default (COLAMD order, partial pivoting) at every point, the oracle of
    tests/test_receptance.py. ``solve.stats`` counts the kinds, ``solve.method`` names the one
    asked for (``ordered`` where the track cannot be condensed)."""
    if method not in FE_METHODS:
        raise ValueError(f"fe_solver method = {method!r}: allowed {FE_METHODS}")
    K, C, M = fe.K.tocsc(), fe.C.tocsc(), fe.M.tocsc()
    n = K.shape[0]
    stats = FESolverStats()
    F = np.asarray(F, dtype=complex)
    scale = max(float(np.max(np.abs(F))), 1e-300)

    def pivoted(w):
        stats.pivoted += 1
        return spla.splu((K + 1j * w * C - w * w * M).tocsc()).solve(F)
    pivoted.stats, pivoted.method = stats, "pivoted"
    if method == "pivoted":
        return pivoted
    order = np.lexsort((np.arange(n), fe.free_dof_on_rail(), fe.free_dof_x_m()))    # new position -> old DOF; supports first at a sleeper
    pattern = (abs(K) + abs(C) + abs(M) + sp.eye(n, format="csc"))[order][:, order].tocsc()
    pattern.sort_indices()
    rows = pattern.indices
    cols = np.repeat(np.arange(n), np.diff(pattern.indptr))
    kv, cv, mv = (np.asarray(A[order][:, order].tocsc()[rows, cols]).ravel() for A in (K, C, M))
    Fo = F[order]

    def assembled(w):
        return sp.csc_matrix((kv + 1j * w * cv - w * w * mv, pattern.indices, pattern.indptr), shape=(n, n))

    def unpivoted_lu(A):
        return spla.splu(A, permc_spec="NATURAL", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))

    def ordered(w):
        A = assembled(w)
        try:
            y = unpivoted_lu(A).solve(Fo)
            ok = np.max(np.abs(A @ y - Fo)) <= residual_tol * scale     # NaN compares False
        except RuntimeError:                                             # exactly singular pivot
            ok = False
        if not ok:
            return pivoted(w)
        stats.unpivoted += 1
        u = np.empty_like(y)
        u[order] = y
        return u
    ordered.stats, ordered.method = stats, "ordered"
    plan = _cell_plan(fe, K, C, M) if method == "condensed" else None
    if plan is None:
        return ordered
    Bi, border, groups = plan["Bi"], plan["order"], plan["groups"]
    at_band, band_shape, kl, ku = plan["band"]
    base = plan["base"]
    nB = Bi.size
    KCM = sp.vstack([K, C, M]).tocsr()
    FB = F[Bi][border]                                     # boundary loads in reduced order
    Fc = [F[g["ii"]] for g in groups]                      # [nc, s, nF] cell loads

    def solve(w):
        vals = base["K"] + 1j * w * base["C"] - w * w * base["M"]
        rhs = FB.copy()
        kept = []
        for g, Fg in zip(groups, Fc):
            (Kii, Kib, Kbi), (Cii, Cib, Cbi), (Mii, Mib, Mbi) = (g["blocks"][k] for k in "KCM")
            uid = g["uid"]                                                   # [nc] -> distinct cell matrices [nu]
            Abi = Kbi + 1j * w * Cbi - w * w * Mbi                           # [nu, nb, s]
            Aib = Kib + 1j * w * Cib - w * w * Mib
            try:
                Ai = np.linalg.inv(Kii + 1j * w * Cii - w * w * Mii)         # [nu, s, s]
            except np.linalg.LinAlgError:                                # a cell exactly at its own resonance
                return pivoted(w)
            TB = Ai @ Aib                                                    # A_cc^-1 A_cB
            schur = (Abi @ TB)[uid].ravel()
            vals -= np.bincount(g["slots"], schur.real, vals.size) + 1j * np.bincount(g["slots"], schur.imag, vals.size)
            TF = Ai[uid] @ Fg                                                # A_cc^-1 F_c [nc, s, nF]
            fr = Abi[uid] @ TF                                               # [nc, nb, nF]
            for j in range(rhs.shape[1]):
                rhs[:, j] -= (np.bincount(g["rows"].ravel(), fr[:, :, j].real.ravel(), nB)
                              + 1j * np.bincount(g["rows"].ravel(), fr[:, :, j].imag.ravel(), nB))
            kept.append((TB[uid], TF))
        ab = np.zeros(band_shape, dtype=complex, order="F")                 # banded LU, partial pivoting
        ab.flat[at_band] = vals
        _, _, y, info = zgbsv(kl, ku, ab, rhs, overwrite_ab=1, overwrite_b=1)
        if info != 0:                                                       # exactly singular
            return pivoted(w)
        uB = y[plan["rank"]]                                                # back to boundary order
        u = np.empty((n, F.shape[1]), dtype=complex)
        u[Bi] = uB
        for g, (TB, TF) in zip(groups, kept):
            u[g["ii"]] = TF - TB @ uB[g["lb"]]
        P = (KCM @ u.view(float)).view(complex)                             # [3 n, nF]: K u, C u, M u (real GEMV)
        if not np.max(np.abs(P[:n] + 1j * w * P[n:2 * n] - w * w * P[2 * n:] - F)) <= residual_tol * scale:
            return pivoted(w)                                               # NaN compares False
        stats.condensed += 1
        return u
    solve.stats, solve.method = stats, "condensed"
    return solve


def track_receptance(model: str, rail: RailParams, track: TrackParams, vehicle: VehicleParams,
                     freqs_Hz: np.ndarray, n_bays: int = 120, elements_per_bay: int | None = None,
                     transfer_bays: np.ndarray = EN15461_BAYS, residual: bool = True,
                     dense: bool = False, modal_method: str = "sine", fe_method: str = "condensed") -> ReceptanceResult:
    """Point receptance at mid-span and above a sleeper of the middle bay of a finite track, and
    the transfer receptance from the mid-span drive point to ``transfer_bays`` sleeper bays away
    (default: the 29 EN 15461 positions). Modal rails with ``residual`` carry the static-correction
    shapes of the omitted modes (workbench.model.rail_residual) as in the time-domain engine, and the
    point receptances add the drive point's remaining residual compliance c_rem(x), as the contact
    does. FE rails use ``rail.elements_per_bay`` unless ``elements_per_bay`` is given. Modal rails
    are solved by :func:`modal_solver`, FE rails by :func:`fe_solver`; ``dense`` True solves a
    modal track's whole assembled system densely instead, and an FE track by SuperLU's default
    pivoted factorisation at every point (the oracles of tests/test_receptance.py);
    ``modal_method`` is :func:`modal_solver`'s ``method``, ``fe_method`` :func:`fe_solver`'s. Runs with BLAS on one thread
    (threadpoolctl), as the engine's set-up does: the per-point dense products and solves are
    small (measured: a 120 x 120 complex solve 0.27 ms on one thread, 0.46 ms on two)."""
    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=1, user_api="blas"):
        return _track_receptance(model, rail, track, vehicle, freqs_Hz, n_bays, elements_per_bay, transfer_bays,
                                 residual, dense, modal_method, fe_method)


def _track_receptance(model, rail, track, vehicle, freqs_Hz, n_bays, elements_per_bay, transfer_bays, residual,
                      dense, modal_method, fe_method) -> ReceptanceResult:
    ls = track.sleeper_spacing_m
    x_mid = (n_bays // 2) * ls                     # a bay boundary = mid-span between two sleepers
    drives = np.array([x_mid, x_mid + 0.5 * ls])
    t_off = np.asarray(transfer_bays, dtype=float) * ls
    t_off = t_off[x_mid + t_off < n_bays * ls - 0.5 * ls]
    x_end = 0.5 * ls
    nf = len(freqs_Hz)
    point = np.zeros((2, nf), dtype=complex)
    transfer = np.zeros((len(t_off) + 1, nf), dtype=complex)
    foot = None
    ends = np.zeros(nf)
    solve = None                                   # solve(w) -> free-DOF displacements for both drives
    if model in FE_MODELS:
        epb = rail.elements_per_bay if elements_per_bay is None else elements_per_bay
        fe = assemble_fe_track(model, rail, track, n_bays, epb)
        F = np.column_stack([fe.load_vector(0, x) for x in drives]).astype(complex)
        # displacement at x = the element shape values at x . u (the load vector of a unit force at
        # x, by the same interpolation): one observation matrix for the whole grid
        Oh = np.array([fe.load_vector(0, x) for x in np.r_[drives, x_mid + t_off, x_end]])
        Of = np.array([fe.load_vector(1, x) for x in drives]) if fe.n_layers == 2 else None
        c_res = np.zeros(2)
        solve = fe_solver(fe, F, "pivoted" if dense else fe_method)
    elif model.startswith("modal-"):
        m, free = _modal_track(rail, track, vehicle, n_bays, residual)
        f_idx = np.nonzero(free)[0]

        def rows(layer, xx):
            return m.displacement_rows(layer, xx)[:, f_idx]
        F = rows(0, drives).T.astype(complex)
        Oh = rows(0, np.r_[drives, x_mid + t_off, x_end])
        Of = rows(1, drives) if m.n_layers == 2 else None
        c_res = m.contact_compliance_m_per_N(drives)    # what the static-correction shapes do not carry

        if dense:
            from ..model.system import assemble_linear
            M, K, C = assemble_linear(m)
            Kf, Cf, Mf = K[np.ix_(f_idx, f_idx)], C[np.ix_(f_idx, f_idx)], M[f_idx]

            def solve_dense(w):
                D = Kf + 1j * w * Cf
                D[np.diag_indices_from(D)] -= w * w * Mf
                return np.linalg.solve(D, F)     # LAPACK zgesv of the whole modal system
            solve = solve_dense
        else:
            solve = modal_solver(m, f_idx, F, modal_method)
    elif model == "reference":
        if rail.n_layers != 1:
            raise ValueError("the semi-analytical reference is a single Timoshenko rail")
        sec = rail.layers[0]
        f = np.asarray(freqs_Hz)
        x0 = 0.0                                   # a bay boundary in the reference's support layout
        mid = reference_receptance(sec, track, f, x0, np.r_[x0, x0 + t_off])
        point[0] = mid[0]
        transfer[0] = mid[0]
        transfer[1:] = mid[1:]
        point[1] = reference_receptance(sec, track, f, x0 + 0.5 * ls, np.array([x0 + 0.5 * ls]))[0]
    else:
        raise ValueError(model)
    if solve is not None:
        Oh = sp.csr_matrix(Oh) if model in FE_MODELS else np.asarray(Oh, dtype=complex)   # once, not per point
        if Of is not None:
            Of = sp.csr_matrix(Of) if model in FE_MODELS else np.asarray(Of, dtype=complex)
            foot = np.zeros_like(point)
        for i, f in enumerate(freqs_Hz):
            u = solve(2 * math.pi * f)
            r = Oh @ u
            point[0, i] = r[0, 0] + c_res[0]
            point[1, i] = r[1, 1] + c_res[1]
            transfer[0, i] = point[0, i]
            transfer[1:, i] = r[2:2 + len(t_off), 0]
            ends[i] = abs(r[-1, 0]) / max(abs(point[0, i]), 1e-300)
            if Of is not None:
                fo = Of @ u
                foot[0, i], foot[1, i] = fo[0, 0], fo[1, 1]
    return ReceptanceResult(model=model, freqs_Hz=np.asarray(freqs_Hz), drive_names=("mid_span", "above_sleeper"),
                            drive_x_m=drives, point_m_per_N=point, foot_point_m_per_N=foot,
                            transfer_x_m=np.r_[0.0, t_off], transfer_m_per_N=transfer, end_ratio=float(ends.max()),
                            solver=_solver_name(solve, dense, nf))


def _solver_name(solve, dense: bool, n_points: int) -> str:
    """The path that solved a receptance (ReceptanceResult.solver), with the FE fall-backs counted."""
    if solve is None:
        return "reference"
    name = getattr(solve, "method", "dense" if dense else "")
    stats = getattr(solve, "stats", None)
    if stats is not None and name != "pivoted" and stats.pivoted:
        name += f" ({stats.pivoted} of {n_points} points by the pivoted fall-back)"
    return name


def local_extremum(freqs: np.ndarray, mag: np.ndarray, f_lo: float, f_hi: float, kind: str = "max") -> float:
    """Frequency of the largest (or smallest) |.| in [f_lo, f_hi], refined by a parabola through
    the three samples around it (log magnitude against frequency on a linear grid, against log
    frequency on a log-spaced grid, where the samples are equally spaced in log f)."""
    sel = np.nonzero((freqs >= f_lo) & (freqs <= f_hi))[0]
    if sel.size < 3:
        return float("nan")
    y = np.log(mag[sel])
    i = int(np.argmax(y) if kind == "max" else np.argmin(y))
    if 0 < i < len(sel) - 1:
        y0, y1, y2 = y[i - 1], y[i], y[i + 1]
        den = y0 - 2 * y1 + y2
        shift = 0.5 * (y0 - y2) / den if den != 0 else 0.0
        if is_linear_grid(freqs):
            return float(freqs[sel[i]] + shift * (freqs[sel[1]] - freqs[sel[0]]))
        step = math.log(freqs[sel[1]] / freqs[sel[0]])
        return float(freqs[sel[i]] * math.exp(shift * step))
    return float(freqs[sel[i]])


def support_resonance_estimates_Hz(rail_mass_per_length: float, track: TrackParams) -> np.ndarray:
    """Lumped chain of one bay of rail (m l_s) on the pad, the sleeper on the ballast and the
    ballast block on the subgrade (shear ignored): its natural frequencies estimate the
    'sleeper on ballast' and 'rail on pad' resonances of the track (lowest two)."""
    ls = track.sleeper_spacing_m
    n = track.support_layers
    m = np.array([rail_mass_per_length * ls, track.sleeper_mass_kg, track.ballast_mass_kg])[:n]
    kp, kb, kf = track.pad_stiffness_N_per_m, track.ballast_stiffness_N_per_m, track.subgrade_stiffness_N_per_m
    K = np.array([[kp, -kp, 0], [-kp, kp + kb, -kb], [0, -kb, kb + kf]])[:n, :n]
    w2 = sla.eigh(K, np.diag(m), eigvals_only=True)
    return np.sqrt(w2) / (2 * math.pi)


def detect_resonances(res: ReceptanceResult, sec: BeamSection, track: TrackParams, euler: bool = False) -> dict:
    """Pinned-pinned peak (mid-span point receptance) and anti-resonance (above the sleeper),
    next to the closed-form estimate (first simply supported mode of one bay: Timoshenko, or
    Euler-Bernoulli (pi/l_s)^2 sqrt(EI/m) / 2 pi for the Euler rail); the lower support resonances
    next to the lumped-chain estimates. Peaks are searched within +-25 % of the estimate."""
    f = res.freqs_Hz
    if euler:
        est = (math.pi / track.sleeper_spacing_m) ** 2 * math.sqrt(sec.bending_stiffness_N_m2 / sec.mass_per_length_kg_per_m) / (2 * math.pi)
    else:
        est = pinned_pinned_estimate_Hz(sec, track.sleeper_spacing_m)
    mid = np.abs(res.point_m_per_N[0])
    above = np.abs(res.point_m_per_N[1])
    out = {"pinned_pinned_estimate_Hz": est,
           "pinned_pinned_peak_Hz": local_extremum(f, mid, 0.75 * est, 1.25 * est, "max"),
           "pinned_pinned_antiresonance_Hz": local_extremum(f, above, 0.75 * est, 1.25 * est, "min")}
    chain = support_resonance_estimates_Hz(sec.mass_per_length_kg_per_m, track)
    for name, fe in zip(("sleeper_on_ballast", "rail_on_pad"), chain[:2]):
        out[f"{name}_estimate_Hz"] = float(fe)
        out[f"{name}_peak_Hz"] = local_extremum(f, mid, 0.6 * fe, 1.6 * fe, "max")
    return out


def third_octave_bands(f_lo: float, f_hi: float) -> np.ndarray:
    """[n, 3] (lower edge, centre, upper edge) of base-10 third-octave bands, f_c = 10^(n/10) Hz,
    edges f_c 10^(+-1/20), whose edges lie inside [f_lo, f_hi]."""
    n = np.arange(math.floor(10 * math.log10(max(f_lo, 1e-3))) - 1, math.ceil(10 * math.log10(f_hi)) + 2)
    fc = 10.0 ** (n / 10.0)
    lo, hi = fc * 10 ** (-1 / 20), fc * 10 ** (1 / 20)
    keep = (lo >= f_lo * (1 - 1e-9)) & (hi <= f_hi * (1 + 1e-9))
    return np.column_stack([lo[keep], fc[keep], hi[keep]])


def decay_rate_dB_per_m(freqs_Hz: np.ndarray, transfer: np.ndarray, x_m: np.ndarray,
                        bands: np.ndarray) -> np.ndarray:
    """EN 15461 track decay rate per band: TDR = 4.343 / sum_{n=0}^{N} (|A(x_n)|^2 / |A(x_0)|^2) dx_n
    [dB/m], |A|^2 the band mean of the squared transfer magnitude at position x_n (x_0 the drive
    point, row 0 of ``transfer``), dx_n the distance between the midpoints to the neighbouring
    positions (dx_0 = (x_1 - x_0)/2, last interval = last spacing). Receptance is used for A; the
    band ratio differs from mobility's only through the variation of w over a third octave. The
    band mean weighs each frequency by its share of the axis (uniform on a linear grid, ~f on a
    log grid)."""
    x = np.asarray(x_m, dtype=float)
    dx = np.empty(len(x))
    dx[0] = 0.5 * (x[1] - x[0])
    dx[1:-1] = 0.5 * (x[2:] - x[:-2])
    dx[-1] = x[-1] - x[-2]
    out = np.zeros(len(bands))
    f = np.asarray(freqs_Hz, dtype=float)
    w = np.gradient(f) if len(f) > 1 else np.ones(1)      # each point's share of the frequency axis [Hz]
    for b, (lo, _, hi) in enumerate(bands):
        m = (freqs_Hz >= lo) & (freqs_Hz < hi)
        if not np.any(m):
            out[b] = np.nan
            continue
        p = np.average(np.abs(transfer[:, m]) ** 2, axis=1, weights=w[m])   # mean over frequency
        out[b] = 4.343 / np.sum(p / p[0] * dx)
    return out


def single_rail_of(rail: RailParams) -> RailParams:
    """The single Timoshenko rail of a rail definition (the combined section for a double rail)."""
    import dataclasses
    from ..model.fe_rail import combined_section
    if rail.n_layers == 1:
        return rail
    return dataclasses.replace(rail, model="modal-timoshenko", section=combined_section(rail), head=None, foot=None, web=None)


RECEPTANCE_MODELS = ("modal-timoshenko", "modal-double-timoshenko", "fe-timoshenko", "fe-double-timoshenko",
                     "fe-euler", "reference")


def models_for(rail: RailParams) -> list[str]:
    """Every rail model that can be built from a rail definition (double rails also give the
    single rail of their combined section)."""
    base = ["modal-timoshenko", "fe-timoshenko", "fe-euler", "reference"]
    if rail.n_layers == 2:
        return ["modal-double-timoshenko", "fe-double-timoshenko"] + base
    return base


def select_models(models, allowed: list[str], field: str = "models") -> list[str]:
    """The rail models asked for: ``"all"``, a comma-separated string or a list of names, each
    one of ``allowed``, at least one, none twice (RailbenchInputError naming ``field`` otherwise)."""
    if isinstance(models, str):
        if models.strip() == "all":
            return list(allowed)
        names = [m.strip() for m in models.split(",")]
    else:
        names = [str(m).strip() for m in models]
    names = [n for n in names if n]
    if not names:
        raise RailbenchInputError(field, models, "allowed: 'all' or one or more of " + ", ".join(allowed))
    for n in names:
        if n not in allowed:
            raise RailbenchInputError(field, n, "allowed for this rail: " + ", ".join(allowed))
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise RailbenchInputError(field, ", ".join(dup), "each model at most once")
    return names


def receptance_study(rail: RailParams, track: TrackParams, vehicle: VehicleParams, models: list[str],
                     freqs_Hz: np.ndarray, n_bays: int = 120, residual: bool = True,
                     progress=None) -> tuple[list, list, np.ndarray, np.ndarray]:
    """Receptance, resonances and decay rates of several models on one track (every rail field of
    ``rail`` is honoured: cutoff, mode count, condensation, damping, FE elements per bay;
    ``residual`` = the configuration's contact.residual_flexibility). ``progress(name)`` is
    called after each model."""
    results, resonances = [], []
    single = single_rail_of(rail)
    for name in models:
        r = rail if name in ("modal-double-timoshenko", "fe-double-timoshenko") else single
        if name in ("modal-double-timoshenko", "fe-double-timoshenko") and rail.n_layers != 2:
            raise ValueError(f"{name} needs a double rail definition")
        res = track_receptance(name, r, track, vehicle, freqs_Hz, n_bays=n_bays, residual=residual)
        results.append(res)
        resonances.append(detect_resonances(res, single.layers[0] if r.n_layers == 1 else rail.head, track,
                                            euler=name == "fe-euler"))
        if progress is not None:
            progress(name)
    bands = third_octave_bands(float(freqs_Hz[0]), float(freqs_Hz[-1]))
    decay = np.array([decay_rate_dB_per_m(freqs_Hz, res.transfer_m_per_N, res.transfer_x_m, bands) for res in results])
    return results, resonances, bands, decay
