"""Modal truncation augmentation (MTA) of the modal rail: static-correction shapes for the point
loads at the sleepers, and the position-dependent residual compliance left at the wheels.

Why. A simply supported modal rail truncated at NM modes is too stiff under *every* point load:
under the wheels and under each of the N_s pad forces. The local (mostly shear) deflection of
the omitted modes converges only like 1/NM. A quasi-static compliance at the wheels alone (the
engine before issue 9) left the pads seeing a truncated rail: receptances 1-12 % too stiff at the
default 3 kHz cutoff and converging non-monotonically with NM, because how many aliases of each
sleeper column are kept depends on NM mod 2 N_s.

What. Static response of the omitted modes k > NM of the free simply supported rail (no supports:
the supports are external point forces) to unit loads at the sleepers. With sleepers at bay
centres (workbench.model.rail_modal), sin(k pi x_i / L) = sigma_k T[i, c_k]: every mode folds onto one
of N_s columns c of the DST table T. Hence the omitted modes' static response to sleeper loads F
on layer l lies exactly in the span of N_s shapes, one per column::

    psi^a_{l,c}(x) = (2/L) sum_{k > NM, k -> c} sigma_k sin(k pi x / L) F_k[a, l]      [m/N]

(F_k [m^2/N] the static flexibility of the sine shape k per unit length: 1/s_k for one layer,
s_k = [1/(EI kb^4) + 1/(kGA kb^2)]^-1, the inverse of the 2 x 2 head/foot stiffness with a
continuous web, diagonal with a discrete web.) The shapes are orthogonal to the retained modes
and to each other in mass and stiffness, so each is one extra oscillator (Rayleigh-Ritz on the
retained modes plus these shapes; Dickens & Wilson's modal truncation augmentation; see also
Cornwell, Craig & Johnson, Earthquake Eng. Struct. Dyn. 11 (1983) 679-688, mode acceleration)::

    K_c = (2/L) rho_c,  rho_c = sum_{k -> c, k > NM} F_k[l, l]              stiffness [N/m ... per N^2]
    M_c = (2/L) sum_{k -> c} sum_a (m_a + rhoI_a beta_{a,k}^2) F_k[a, l]^2  (static rotation beta)
    psi_{l,c}(x_i) = (2/L) rho_c T[i, c]                                     at the sleepers

With mass-normalised coordinates u_c = sqrt(M_c) * (amplitude), the kernel folds a_c u_c with
a_c = K_c / sqrt(M_c) into the sleeper columns (same tables as the modes). At a wheel x the
shapes are written psi_c(x) = sin(c' pi x / L) A_c(xi) + cos(c' pi x / L) B_c(xi), c' = c + 1,
xi = x / l_s mod 1, with A_c, B_c periodic over one bay (k = 2 N_s n +- c' gives
sin(n theta +- phi)); A_c, B_c are tabulated on ``TABLE_POINTS`` + 1 points per bay.

The static residual of a wheel load that these shapes do not carry is put in series with Hertz
(as before, but now position-dependent, zero above a sleeper)::

    c_rem(x) = (2/L) sum_{k > NM} sin^2(k pi x / L) F_k[0, 0]  -  sum_c psi^0_c(x)^2 / K_c   >= 0

On a double rail the same wheel load also moves the foot through the omitted modes; the foot's
share, by the same superposition (the foot's row of the flexibility, the shapes' foot tables)::

    c_foot(x) = (2/L) sum_{k > NM} sin^2(k pi x / L) F_k[1, 0]  -  sum_c psi^1_c(x) psi^0_c(x) / K_c

and the head-foot relative displacement under the wheel carries c_rel = c_rem - c_foot times the
contact force (zero for a single rail; c_foot = 0 with a discrete web, whose layers the omitted
modes do not couple). F_k[1, 0] falls like k^-4 (both layers' shear in series with the web), so
its explicit sum over REST_PERIODS alias periods needs no tail.

The first sum uses sum_{k>=1} sin^2(k a)/k^2 = (pi a - a^2)/2 (0 <= a <= pi) for its shear
asymptote F ~ L^2 / (pi^2 kGA k^2) and an explicit sum of the O(k^-4) rest.
Tests: tests/test_static.py (static deflection under a load anywhere in a bay against an exact
direct-stiffness solve at every mode count), tests/test_double_beam.py (the head-foot relative
displacement with c_rel P independent of the mode count), tests/test_fe_time_domain.py (modal
against FE under the moving wheel).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..inputs.params import RailParams

TABLE_POINTS = 64        # intervals per sleeper bay of the A_c, B_c and c_rem tables
ALIAS_PERIODS = 256      # explicit alias periods n of each column (k = 2 Ns n +- c'); 1/n^2 tail in closed form
REST_PERIODS = 16        # alias periods of the explicit O(k^-4) part of the wheel's residual compliance


def sine_stiffness_N_per_m2(sec, kb: np.ndarray) -> np.ndarray:
    """Static stiffness per unit length of w = sin(kb x) on a Timoshenko layer: bending and shear in
    series, s = [1/(EI kb^4) + 1/(kGA kb^2)]^-1 [N/m^2]."""
    return 1.0 / (1.0 / (sec.bending_stiffness_N_m2 * kb**4) + 1.0 / (sec.shear_stiffness_N * kb**2))


def static_flexibility(rail: RailParams, kb: np.ndarray) -> np.ndarray:
    """[nL, nL, nk] static flexibility F_k [m^2/N] of the sine shapes of the free rail (per unit
    length of load amplitude): single layer 1/s; double rail with a continuous web the inverse of
    [[s_h + k_w, -k_w], [-k_w, s_f + k_w]]; with a discrete web (springs at the sleepers, i.e.
    external point forces) the layers are uncoupled."""
    layers = rail.layers
    s = np.array([sine_stiffness_N_per_m2(sec, kb) for sec in layers])
    if len(layers) == 1:
        return (1.0 / s)[None]
    F = np.zeros((2, 2, len(kb)))
    if rail.web.kind == "continuous":
        kw = rail.web.stiffness_N_per_m2
        det = (s[0] + kw) * (s[1] + kw) - kw * kw
        F[0, 0] = (s[1] + kw) / det
        F[1, 1] = (s[0] + kw) / det
        F[0, 1] = F[1, 0] = kw / det
    else:
        F[0, 0], F[1, 1] = 1.0 / s[0], 1.0 / s[1]
    return F


def loaded_layers(rail: RailParams) -> tuple[int, ...]:
    """Layers that carry point loads at the sleepers: the pad layer, and the head too with a discrete
    web. The last entry is always the pad layer (the kernel's convention)."""
    if rail.n_layers == 1:
        return (0,)
    return (0, 1) if rail.web.kind == "discrete" else (1,)


@dataclass(frozen=True)
class RitzSet:
    """Static-correction shapes for sleeper loads on one layer, mass-normalised (arrays [Ns])."""

    layer: int                 # layer the sleeper loads act on
    omega2: np.ndarray         # [Ns] K_c / M_c, 1/s^2
    damping: np.ndarray        # [Ns] 2 zeta omega_c, 1/s (the rail's modal damping ratio)
    sleeper_coef: np.ndarray   # [Ns] a_c = K_c / sqrt(M_c): displacement a_c T[i, c] u_c at sleeper i, 1/sqrt(kg)
    tables: np.ndarray         # [nL, 2, Ns, TABLE_POINTS + 1] A_c, B_c / sqrt(M_c) per layer, 1/sqrt(kg)


@dataclass(frozen=True)
class Augmentation:
    """All static-correction sets of one rail and the wheel's remaining residual compliance."""

    sets: tuple[RitzSet, ...]
    length_m: float
    sleeper_spacing_m: float
    cres_m_per_N: np.ndarray   # [TABLE_POINTS * Ns + 1] c_rem at x = j l_s / TABLE_POINTS, m/N
    crel_m_per_N: np.ndarray | None = None   # [same] c_rel = c_rem - c_foot (double rail; None: zero), m/N

    @property
    def n_sleepers(self) -> int:
        return len(self.sets[0].omega2)

    @property
    def table_dx_m(self) -> float:
        return self.sleeper_spacing_m / TABLE_POINTS

    def shapes_at(self, set_index: int, layer: int, x_m: np.ndarray) -> np.ndarray:
        """[len(x), Ns] mass-normalised shapes psi_c(x) / sqrt(M_c) of one set on one layer, from the
        tables by linear interpolation in xi (exactly what the kernel evaluates)."""
        return shapes_from_tables(self.sets[set_index].tables[layer], self.length_m, self.sleeper_spacing_m, x_m)

    def residual_at(self, x_m: np.ndarray) -> np.ndarray:
        """c_rem(x) [m/N] by linear interpolation in the table (as the kernel)."""
        x = np.asarray(x_m, dtype=float)
        u = np.clip(x / self.table_dx_m, 0.0, len(self.cres_m_per_N) - 1.0)
        i = np.minimum(np.floor(u).astype(int), len(self.cres_m_per_N) - 2)
        fr = u - i
        return self.cres_m_per_N[i] * (1 - fr) + self.cres_m_per_N[i + 1] * fr

    def relative_at(self, x_m: np.ndarray) -> np.ndarray:
        """c_rel(x) [m/N], head minus foot per unit wheel load, by linear interpolation (as the kernel)."""
        x = np.asarray(x_m, dtype=float)
        if self.crel_m_per_N is None:
            return np.zeros_like(x)
        tab = self.crel_m_per_N
        u = np.clip(x / self.table_dx_m, 0.0, len(tab) - 1.0)
        i = np.minimum(np.floor(u).astype(int), len(tab) - 2)
        fr = u - i
        return tab[i] * (1 - fr) + tab[i + 1] * fr


def shapes_from_tables(tab: np.ndarray, L: float, ls: float, x_m: np.ndarray) -> np.ndarray:
    """tab [2, Ns, n + 1] (A, B over one bay) -> [len(x), Ns] sin(c' pi x/L) A(xi) + cos(c' pi x/L) B(xi)."""
    x = np.atleast_1d(np.asarray(x_m, dtype=float))
    n = tab.shape[2] - 1
    ns = tab.shape[1]
    u = np.mod(x / ls, 1.0) * n
    i = np.minimum(np.floor(u).astype(int), n - 1)
    fr = (u - i)[:, None]
    A = tab[0][:, i].T * (1 - fr) + tab[0][:, i + 1].T * fr
    B = tab[1][:, i].T * (1 - fr) + tab[1][:, i + 1].T * fr
    ph = np.pi * np.outer(x, np.arange(1, ns + 1)) / L
    return np.sin(ph) * A + np.cos(ph) * B


def grid_shapes(tab: np.ndarray, n_grid: int) -> np.ndarray:
    """shapes_from_tables on the table grid x_i = i L / n_grid, i = 0..n_grid (n_grid = Ns n, the
    tables' n = tab.shape[2] - 1 intervals per bay): xi = (i mod n) / n falls on a table node and
    c' pi x_i / L = pi (i c' mod 2 n_grid) / n_grid, so the sines and cosines are 2 n_grid values
    looked up by an integer phase instead of (n_grid + 1) Ns evaluated (the wheel residual's set-up,
    4 ms per call at 70 bays against 12 ms)."""
    n = tab.shape[2] - 1
    ns = tab.shape[1]
    if n_grid != ns * n:
        raise ValueError(f"n_grid = {n_grid}: must be the {ns} bays times the tables' {n} intervals")
    i = np.arange(n_grid + 1)
    node = np.mod(i, n)
    m = np.mod(np.outer(i, np.arange(1, ns + 1)), 2 * n_grid)          # [n_grid + 1, Ns] integer phases
    ang = np.pi * np.arange(2 * n_grid) / n_grid
    return np.sin(ang)[m] * tab[0][:, node].T + np.cos(ang)[m] * tab[1][:, node].T


def _cos_series_1_over_n2(t: np.ndarray) -> np.ndarray:
    """sum_{n>=1} cos(n t) / n^2 = pi^2/6 - pi t/2 + t^2/4 for t in [0, 2 pi] (t reduced mod 2 pi)."""
    t = np.mod(t, 2 * np.pi)
    return np.pi**2 / 6 - np.pi * t / 2 + t * t / 4


def _sin2_series(w: np.ndarray, k: np.ndarray, n: int) -> np.ndarray:
    """sum_k w_k sin^2(pi i k / n) at i = 0..n, by sin^2 = (1 - cos(2 pi i k / n)) / 2: the
    cosine sum is the real part of a length-n FFT of the weights folded onto k mod n (exact
    up to round-off; the direct sum would take len(k) (n + 1) sines)."""
    folded = np.bincount(np.mod(k, n), weights=w, minlength=n)
    c = np.fft.fft(folded).real
    return 0.5 * (np.sum(w) - np.r_[c, c[0]])


def build_augmentation(rail: RailParams, length_m: float, sleeper_spacing_m: float, n_modes: int) -> Augmentation:
    """Static-correction sets and c_rem for a rail of N_s = L / l_s bays and NM retained modes."""
    L, ls, nm = length_m, sleeper_spacing_m, n_modes
    ns = int(round(L / ls))
    layers = rail.layers
    nl = len(layers)
    P = ALIAS_PERIODS
    n = np.arange(P + 1)
    cp = np.arange(1, ns + 1)
    kp = 2 * ns * n[:, None] + cp[None, :]                # [P+1, Ns]  k = 2 Ns n + c'
    km = 2 * ns * n[:, None] - cp[None, :]                # k = 2 Ns n - c'
    use_p = kp > nm
    use_m = (km > nm) & (n[:, None] >= 1) & (cp[None, :] != ns)   # c' = Ns: both branches are the same k
    Fp = static_flexibility(rail, np.maximum(kp, 1).ravel() * np.pi / L).reshape(nl, nl, P + 1, ns) * use_p
    Fm = static_flexibility(rail, np.maximum(km, 1).ravel() * np.pi / L).reshape(nl, nl, P + 1, ns) * use_m
    theta = 2 * np.pi * np.linspace(0.0, 1.0, TABLE_POINTS + 1)          # in-bay phase 2 pi xi
    sgn = np.where(n % 2 == 0, 1.0, -1.0)
    cos_nt = np.cos(np.outer(theta, n)) * sgn                             # [n_th, P+1]
    sin_nt = np.sin(np.outer(theta, n)) * sgn
    # closed-form tail n > P of the shear asymptote F ~ Cl / k^2 (k ~ 2 Ns n), diagonal entries only
    nn = np.arange(1, P + 1)
    tail = _cos_series_1_over_n2(theta + np.pi) - np.cos(np.outer(theta + np.pi, nn)) @ (1.0 / nn**2)   # [n_th]
    branches = np.where(cp == ns, 1.0, 2.0)
    sets = []
    for l in loaded_layers(rail):
        C_l = L * L / (np.pi**2 * layers[l].shear_stiffness_N)
        Gsum = Fp[:, l] + Fm[:, l]                                         # [nL, P+1, Ns]
        Gdif = Fp[:, l] - Fm[:, l]
        A = (2 / L) * np.einsum("tn,anc->act", cos_nt, Gsum)               # [nL, Ns, n_th]
        B = (2 / L) * np.einsum("tn,anc->act", sin_nt, Gdif)
        A[l] += (2 / L) * (C_l / (2 * ns) ** 2) * branches[:, None] * tail[None, :]
        rho = Gsum[l].sum(axis=0) + (C_l / (2 * ns) ** 2) * branches * (np.pi**2 / 6 - np.sum(1.0 / nn**2))
        K = (2 / L) * rho
        mass = np.zeros(ns)
        for a, sec in enumerate(layers):
            for kk, FF in ((kp, Fp[a, l]), (km, Fm[a, l])):
                kb = np.maximum(kk, 1) * np.pi / L
                beta = sec.shear_stiffness_N * kb / (sec.bending_stiffness_N_m2 * kb**2 + sec.shear_stiffness_N)
                mu = sec.mass_per_length_kg_per_m + sec.rotary_inertia_kg_m * beta**2
                mass += np.sum(mu * FF**2, axis=0)
        M = (2 / L) * mass
        sq = np.sqrt(M)
        w2 = K / M
        sets.append(RitzSet(layer=l, omega2=w2, damping=2.0 * rail.modal_damping_ratio * np.sqrt(w2),
                            sleeper_coef=K / sq, tables=np.stack([A, B], axis=1) / sq[None, None, :, None]))
    # wheel (layer 0): exact residual of the omitted modes minus what the shapes carry
    x = np.arange(TABLE_POINTS * ns + 1) * (ls / TABLE_POINTS)
    alpha = np.pi * x / L
    C0 = L * L / (np.pi**2 * layers[0].shear_stiffness_N)
    k_ret = np.arange(1, nm + 1)
    kmax = nm + 2 * ns * REST_PERIODS
    k_rest = np.arange(nm + 1, kmax + 1)
    F00 = static_flexibility(rail, k_rest * np.pi / L)[0, 0]
    n_grid = TABLE_POINTS * ns                            # x_i = i L / n_grid: alpha_i = pi i / n_grid
    shear = (np.pi * alpha - alpha**2) / 2 - _sin2_series(1.0 / k_ret**2, k_ret, n_grid)
    rest = _sin2_series(F00 - C0 / k_rest**2, k_rest, n_grid)
    full = (2 / L) * (C0 * shear + rest)
    carried = np.zeros_like(x)
    head = [grid_shapes(st.tables[0], n_grid) for st in sets]       # shapes_at(si, 0, x) on x's grid
    for psi, st in zip(head, sets):
        carried += np.sum(psi**2 / st.omega2[None, :], axis=1)
    cres = full - carried
    if np.min(cres) < -1e-3 * np.max(full):
        raise AssertionError(f"residual compliance negative ({np.min(cres):.3g} m/N): shapes inconsistent")
    cres = np.maximum(cres, 0.0)
    crel = None
    if nl == 2:                                           # the foot's share of the same wheel load
        F10 = static_flexibility(rail, k_rest * np.pi / L)[1, 0]
        foot = (2 / L) * _sin2_series(F10, k_rest, n_grid)
        for psi, st in zip(head, sets):
            foot -= np.sum(grid_shapes(st.tables[1], n_grid) * psi / st.omega2[None, :], axis=1)
        crel = cres - foot
    return Augmentation(sets=tuple(sets), length_m=L, sleeper_spacing_m=ls, cres_m_per_N=cres, crel_m_per_N=crel)
