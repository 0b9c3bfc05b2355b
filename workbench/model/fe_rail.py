"""Finite-element rails: two-node beam elements and the assembled track (rail + supports).

Elements (node DOFs (w, psi): deflection positive downward [m] and section rotation [rad]):

* ``timoshenko``: the interdependent-interpolation element (IIE; Reddy, Comput. Methods Appl.
  Mech. Eng. 149 (1997) 113-132; Friedman & Kosmatka, Comput. Struct. 47 (1993) 473-481). Its
  shape functions solve the static homogeneous Timoshenko equations exactly, so it is free of
  shear locking (no reduced integration needed) and its stiffness is the exact static one. With
  Phi = 12 EI / (kGA l^2), mu = 1 / (1 + Phi), xi = x / l::

      N_w  = mu [2xi^3 - 3xi^2 - Phi xi + 1 + Phi,  l (xi^3 - (2 + Phi/2) xi^2 + (1 + Phi/2) xi),
                 -2xi^3 + 3xi^2 + Phi xi,          l (xi^3 - (1 - Phi/2) xi^2 - (Phi/2) xi)]
      N_psi = mu [6 (xi^2 - xi)/l,  3xi^2 - (4 + Phi) xi + 1 + Phi,  -6 (xi^2 - xi)/l,  3xi^2 - (2 - Phi) xi]

  K = int EI N_psi'^T N_psi' + kGA (N_w' - N_psi)^T (N_w' - N_psi) dx,
  M = int rhoA N_w^T N_w + rhoI N_psi^T N_psi dx (consistent), both by 6-point Gauss quadrature
  (exact for these polynomial degrees).
* ``euler``: Hermite cubic Euler-Bernoulli element (psi = w'), M with translational inertia only.

Track: a rail of length L = N_s l_s, simply supported (w = 0) at both ends, nodes at every sleeper
and ``elements_per_bay`` (default 8, so l_e = l_s/8) per bay; supports at the sleeper nodes exactly
as in the modal model (pad, sleeper, ballast, ballast shear, subgrade). Double rail: two beams
(head, foot) on the same nodes joined by the web, continuous (k_web int N_w^T N_w over each element,
i.e. a consistent elastic layer) or discrete (springs k_web l_s at the sleeper nodes).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..inputs.params import BeamSection, RailParams, TrackParams

GAUSS_X, GAUSS_W = np.polynomial.legendre.leggauss(6)


def iie_shape(xi: np.ndarray, l: float, phi: float) -> tuple[np.ndarray, ...]:
    """IIE shape functions and their x-derivatives at xi in [0, 1]: (N_w, N_psi, N_w', N_psi') [.., 4]."""
    mu = 1.0 / (1.0 + phi)
    x = np.asarray(xi, dtype=float)
    Nw = mu * np.stack([2 * x**3 - 3 * x**2 - phi * x + 1 + phi,
                        l * (x**3 - (2 + phi / 2) * x**2 + (1 + phi / 2) * x),
                        -2 * x**3 + 3 * x**2 + phi * x,
                        l * (x**3 - (1 - phi / 2) * x**2 - (phi / 2) * x)], axis=-1)
    dNw = mu / l * np.stack([6 * x**2 - 6 * x - phi,
                             l * (3 * x**2 - (4 + phi) * x + (1 + phi / 2)),
                             -6 * x**2 + 6 * x + phi,
                             l * (3 * x**2 - (2 - phi) * x - phi / 2)], axis=-1)
    Np = mu * np.stack([6 * (x**2 - x) / l, 3 * x**2 - (4 + phi) * x + 1 + phi,
                        -6 * (x**2 - x) / l, 3 * x**2 - (2 - phi) * x], axis=-1)
    dNp = mu / l * np.stack([6 * (2 * x - 1) / l, 6 * x - (4 + phi), -6 * (2 * x - 1) / l, 6 * x - (2 - phi)], axis=-1)
    return Nw, Np, dNw, dNp


def element_matrices(sec: BeamSection, l: float, kind: str = "timoshenko") -> tuple[np.ndarray, np.ndarray]:
    """(K, M) 4x4 of one element, DOF order (w1, psi1, w2, psi2)."""
    EI, kGA, m, rI = sec.bending_stiffness_N_m2, sec.shear_stiffness_N, sec.mass_per_length_kg_per_m, sec.rotary_inertia_kg_m
    xi = 0.5 * (GAUSS_X + 1.0)
    wq = 0.5 * GAUSS_W * l
    if kind == "timoshenko":
        phi = 12.0 * EI / (kGA * l * l)
        Nw, Np, dNw, dNp = iie_shape(xi, l, phi)
        gam = dNw - Np
        K = EI * np.einsum("q,qi,qj->ij", wq, dNp, dNp) + kGA * np.einsum("q,qi,qj->ij", wq, gam, gam)
        M = m * np.einsum("q,qi,qj->ij", wq, Nw, Nw) + rI * np.einsum("q,qi,qj->ij", wq, Np, Np)
        return K, M
    if kind == "euler":
        Nw, _, _, _ = iie_shape(xi, l, 0.0)
        c = EI / l**3
        K = c * np.array([[12, 6 * l, -12, 6 * l], [6 * l, 4 * l * l, -6 * l, 2 * l * l],
                          [-12, -6 * l, 12, -6 * l], [6 * l, 2 * l * l, -6 * l, 4 * l * l]])
        M = m * np.einsum("q,qi,qj->ij", wq, Nw, Nw)
        return K, M
    raise ValueError(kind)


def element_layer_matrix(l: float, phi: float, phi_other: float | None = None) -> np.ndarray:
    """int N_w(phi)^T N_w(phi_other) dx over one element: the consistent elastic-layer matrix
    per unit stiffness between two beams whose elements have shear parameters phi, phi_other."""
    xi = 0.5 * (GAUSS_X + 1.0)
    wq = 0.5 * GAUSS_W * l
    Nw, _, _, _ = iie_shape(xi, l, phi)
    No = Nw if phi_other is None else iie_shape(xi, l, phi_other)[0]
    return np.einsum("q,qi,qj->ij", wq, Nw, No)


SPECTRAL_ORDER = 4


def gll_nodes(p: int = SPECTRAL_ORDER) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Lobatto-Legendre nodes on [0, 1] and their quadrature weights (sum 1)."""
    c = np.zeros(p + 1)
    c[-1] = 1.0
    x = np.concatenate([[-1.0], np.sort(np.real(np.polynomial.legendre.legroots(np.polynomial.legendre.legder(c)))),
                        [1.0]])
    w = 2.0 / (p * (p + 1) * np.polynomial.legendre.legval(x, c) ** 2)
    return 0.5 * (x + 1.0), 0.5 * w


def lagrange_basis(xi: np.ndarray, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lagrange basis on ``nodes`` (in [0, 1]) at xi: values and d/dxi, each [len(xi), len(nodes)]."""
    xi = np.atleast_1d(np.asarray(xi, dtype=float))
    n = len(nodes)
    V = np.ones((len(xi), n))
    D = np.zeros((len(xi), n))
    for j in range(n):
        others = [k for k in range(n) if k != j]
        for k in others:
            V[:, j] *= (xi - nodes[k]) / (nodes[j] - nodes[k])
        for a in others:
            term = np.full(len(xi), 1.0 / (nodes[j] - nodes[a]))
            for k in others:
                if k != a:
                    term *= (xi - nodes[k]) / (nodes[j] - nodes[k])
            D[:, j] += term
    return V, D


def spectral_element_matrices(sec: BeamSection, le: float, p: int = SPECTRAL_ORDER) -> tuple[np.ndarray, np.ndarray]:
    """(K, M) of an order-p spectral Timoshenko element, DOF order (w_0..w_p, psi_0..psi_p): w and
    psi interpolated independently on the p + 1 GLL nodes, stiffness integrated exactly (Gauss,
    p + 1 points), mass lumped by GLL quadrature (diagonal; spectral accuracy, so the explicit
    scheme needs no solve). The spectral element method: Patera (1984), J. Comput. Phys. 54,
    468-488; GLL nodes with GLL-quadrature (diagonal) mass: Komatitsch & Tromp (1999), Geophys. J.
    Int. 139, 806-822. Frequency error of one simply supported bay at 2 elements per bay: 1.4e-6
    against 2.2e-3 for 8 IIE elements (test_reference_tracks, benchmarks/fe_element_passing.py)."""
    EI, kGA, m, rI = sec.bending_stiffness_N_m2, sec.shear_stiffness_N, sec.mass_per_length_kg_per_m, sec.rotary_inertia_kg_m
    nodes, wn = gll_nodes(p)
    xg, wg = np.polynomial.legendre.leggauss(p + 1)
    xg, wg = 0.5 * (xg + 1.0), 0.5 * wg * le
    V, D = lagrange_basis(xg, nodes)
    D = D / le
    Kww = kGA * (D.T * wg) @ D
    Kwp = -kGA * (D.T * wg) @ V
    Kpp = EI * (D.T * wg) @ D + kGA * (V.T * wg) @ V
    K = np.block([[Kww, Kwp], [Kwp.T, Kpp]])
    M = np.diag(np.concatenate([m * wn * le, rI * wn * le]))
    return K, M


FE_MODELS = ("fe-timoshenko", "fe-double-timoshenko", "fe-euler")


@dataclass(frozen=True)
class FETrack:
    """Assembled FE track (no vehicle). DOFs: beam layers' (w, psi) per node, then sleepers, then
    ballast blocks; fixed DOFs (ends, fixed support layers) removed."""

    M: sp.csr_matrix
    K: sp.csr_matrix
    C: sp.csr_matrix
    node_x_m: np.ndarray          # [n_nodes]
    n_layers: int
    sleeper_nodes: np.ndarray     # [Ns] node index of each sleeper
    free: np.ndarray              # [n_all] bool
    n_all: int

    def element_at(self, layer: int, x_m: float) -> tuple[np.ndarray, np.ndarray, float]:
        """(full-vector DOF indices of the w values the element under x interpolates, their shape
        values, xi in [0, 1]): IIE elements (w1, psi1, w2, psi2), spectral elements the w of their
        p + 1 nodes."""
        xs = self.node_x_m
        nn = len(xs)
        p = self.order
        n_el = (nn - 1) // p
        le = self.element_length_m
        e = int(np.clip(np.floor(x_m / le), 0, n_el - 1))
        xi = (x_m - xs[e * p]) / le
        base = 2 * (layer * nn + e * p)
        if self.kind == "spectral":
            V, _ = lagrange_basis(np.array([xi]), gll_nodes(p)[0])
            return base + 2 * np.arange(p + 1), V[0], xi
        return base + np.arange(4), self._shape_w(np.array([xi]), le, layer)[0], xi

    @property
    def element_length_m(self) -> float:
        return float(self.node_x_m[self.order] - self.node_x_m[0])

    def load_vector(self, layer: int, x_m: float) -> np.ndarray:
        """Consistent nodal load of a unit downward point force at x (element shape functions)."""
        F = np.zeros(self.n_all)
        idx, N, _ = self.element_at(layer, x_m)
        F[idx] = N
        return F[self.free]

    def free_dof_x_m(self) -> np.ndarray:
        """[n_free] position along the track [m] of every free DOF: a rail DOF at its node, a
        sleeper and its ballast block at the sleeper's node."""
        nn, ns = len(self.node_x_m), len(self.sleeper_nodes)
        rail = 2 * nn * self.n_layers
        x = np.empty(self.n_all)
        x[:rail] = self.node_x_m[(np.arange(rail) // 2) % nn]
        x[rail:rail + ns] = self.node_x_m[self.sleeper_nodes]
        x[rail + ns:] = self.node_x_m[self.sleeper_nodes]
        return x[self.free]

    def free_dof_on_rail(self) -> np.ndarray:
        """[n_free] True for a rail-layer DOF, False for a sleeper or ballast block."""
        return np.nonzero(self.free)[0] < 2 * len(self.node_x_m) * self.n_layers

    def displacement_at(self, u_free: np.ndarray, layer: int, x_m: float) -> complex:
        full = np.zeros(self.n_all, dtype=u_free.dtype)
        full[self.free] = u_free
        idx, N, _ = self.element_at(layer, x_m)
        return complex(N @ full[idx])

    phis: tuple = ()               # Phi = 12 EI / (kGA l_e^2) per layer (uniform mesh)
    kind: str = "timoshenko"       # "timoshenko" (IIE), "euler" (Hermite) or "spectral" (order-p GLL)
    order: int = 1                 # node intervals per element (1 for IIE / Hermite, p for spectral)

    def _shape_w(self, xi: np.ndarray, l: float, layer: int) -> np.ndarray:
        phi = self.phis[layer] if self.kind == "timoshenko" else 0.0
        return iie_shape(xi, l, phi)[0]


def assemble_fe_track(model: str, rail: RailParams, track: TrackParams, n_bays: int,
                      elements_per_bay: int = 8, lumped: bool = False, full: bool = False) -> FETrack:
    """Sparse M, K, C of the FE track (see module docstring). ``lumped``: HRZ diagonal mass
    (Hinton, Rock & Zienkiewicz 1976: the consistent diagonal scaled so that each element keeps
    its translational mass rho A l), for explicit time integration. ``full``: keep the fixed DOFs
    (rows/columns present, ``free`` marks the moving ones)."""
    ls = track.sleeper_spacing_m
    kind = "euler" if model == "fe-euler" else "timoshenko"
    layers = rail.layers if model == "fe-double-timoshenko" else (rail.layers[0] if rail.n_layers == 1 else combined_section(rail),)
    if model == "fe-double-timoshenko" and rail.n_layers != 2:
        raise ValueError("fe-double-timoshenko needs a double rail section (head, foot, web)")
    nl = len(layers)
    spectral = kind == "timoshenko" and rail.fe_element == "spectral4"
    if elements_per_bay % (8 if spectral else 2):
        raise ValueError("elements_per_bay must be even (sleepers at bay centres are nodes); a multiple of 8 "
                         "for spectral4")
    order = SPECTRAL_ORDER if spectral else 1
    ne = n_bays * elements_per_bay // order           # elements
    le = ls * order / elements_per_bay                # element length
    if spectral:
        g = gll_nodes(order)[0]
        nodes = np.concatenate([e * le + g[:-1] * le for e in range(ne)] + [[ne * le]])
    else:
        nodes = np.arange(ne + 1) * le
    nn = len(nodes)
    sleeper_nodes = np.arange(n_bays) * elements_per_bay + elements_per_bay // 2   # bay centres are nodes
    ns = n_bays
    n_all = 2 * nn * nl + 2 * ns
    rows, cols, kv, mv, cv = [], [], [], [], []

    def add(i, j, k=0.0, m=0.0, c=0.0):
        rows.append(i)
        cols.append(j)
        kv.append(k)
        mv.append(m)
        cv.append(c)

    phis = []
    for layer, sec in enumerate(layers):
        if spectral:                       # GLL-lumped: the same (diagonal) mass either way
            Ke, Me = spectral_element_matrices(sec, le, order)
            local = np.concatenate([2 * np.arange(order + 1), 2 * np.arange(order + 1) + 1])   # (w.., psi..) -> interleaved
            phis.append(0.0)
        else:
            Ke, Me = element_matrices(sec, le, kind)
            if lumped:
                Me = np.diag(np.diag(Me) * sec.mass_per_length_kg_per_m * le / (Me[0, 0] + Me[2, 2]))
            local = np.arange(4)
            phis.append(12 * sec.bending_stiffness_N_m2 / (sec.shear_stiffness_N * le * le))
        for e in range(ne):
            idx = 2 * (layer * nn + e * order) + local
            for a in range(len(idx)):
                for b_ in range(len(idx)):
                    if Ke[a, b_] != 0.0 or Me[a, b_] != 0.0:
                        add(idx[a], idx[b_], Ke[a, b_], Me[a, b_])
    if nl == 2:
        web = rail.web
        if web.kind == "continuous" and spectral:
            wn = gll_nodes(order)[1] * le            # GLL-lumped layer: a spring per node pair
            kw, cw = web.stiffness_N_per_m2, web.damping_N_s_per_m2
            for e in range(ne):
                for a in range(order + 1):
                    _spring(add, 2 * (e * order + a), 2 * (nn + e * order + a), kw * wn[a], cw * wn[a])
        elif web.kind == "continuous":
            ph_h, ph_f = (phis[0], phis[1]) if kind == "timoshenko" else (0.0, 0.0)
            Lhh = element_layer_matrix(le, ph_h)
            Lff = element_layer_matrix(le, ph_f)
            Lhf = element_layer_matrix(le, ph_h, ph_f)
            kw, cw = web.stiffness_N_per_m2, web.damping_N_s_per_m2
            for e in range(ne):
                ih = 2 * e + np.arange(4)
                ifo = 2 * (nn + e) + np.arange(4)
                for a in range(4):
                    for b_ in range(4):
                        add(ih[a], ih[b_], kw * Lhh[a, b_], 0, cw * Lhh[a, b_])
                        add(ifo[a], ifo[b_], kw * Lff[a, b_], 0, cw * Lff[a, b_])
                        add(ih[a], ifo[b_], -kw * Lhf[a, b_], 0, -cw * Lhf[a, b_])
                        add(ifo[b_], ih[a], -kw * Lhf[a, b_], 0, -cw * Lhf[a, b_])
        else:
            k, c = web.stiffness_N_per_m2 * ls, web.damping_N_s_per_m2 * ls
            for n in sleeper_nodes:
                _spring(add, 2 * n, 2 * (nn + n), k, c)
    p = nl - 1
    s0 = 2 * nn * nl
    b0 = s0 + ns
    for i, n in enumerate(sleeper_nodes):
        _spring(add, 2 * (p * nn + n), s0 + i, track.pad_stiffness_N_per_m, track.pad_damping_N_s_per_m)
        _spring(add, s0 + i, b0 + i, track.ballast_stiffness_N_per_m, track.ballast_damping_N_s_per_m)
        add(b0 + i, b0 + i, track.subgrade_stiffness_N_per_m, 0, track.subgrade_damping_N_s_per_m)
        if i < ns - 1:
            _spring(add, b0 + i, b0 + i + 1, track.ballast_shear_stiffness_N_per_m, track.ballast_shear_damping_N_s_per_m)
        add(s0 + i, s0 + i, 0, track.sleeper_mass_kg, 0)
        add(b0 + i, b0 + i, 0, track.ballast_mass_kg, 0)
    shape = (n_all, n_all)
    K = sp.coo_matrix((kv, (rows, cols)), shape=shape).tocsr()
    M = sp.coo_matrix((mv, (rows, cols)), shape=shape).tocsr()
    C = sp.coo_matrix((cv, (rows, cols)), shape=shape).tocsr()
    free = np.ones(n_all, dtype=bool)
    for layer in range(nl):
        free[2 * (layer * nn)] = False            # w = 0 at x = 0
        free[2 * (layer * nn + nn - 1)] = False   # w = 0 at x = L
    if track.support_layers < 3:
        free[b0:b0 + ns] = False
    if track.support_layers < 2:
        free[s0:s0 + ns] = False
    f = np.nonzero(free)[0] if not full else np.arange(n_all)
    sub = lambda A: A[f][:, f].tocsr()  # noqa: E731
    return FETrack(M=sub(M), K=sub(K), C=sub(C), node_x_m=nodes, n_layers=nl, sleeper_nodes=sleeper_nodes,
                   free=free, n_all=n_all, phis=tuple(phis), kind="spectral" if spectral else kind, order=order)


def _spring(add, a: int, b: int, k: float, c: float) -> None:
    add(a, a, k, 0, c)
    add(b, b, k, 0, c)
    add(a, b, -k, 0, -c)
    add(b, a, -k, 0, -c)


def combined_section(rail: RailParams) -> BeamSection:
    """Single beam of a double rail's combined section (areas, second moments, kGA summed)."""
    import dataclasses
    h, f = rail.head, rail.foot
    A = h.area_m2 + f.area_m2
    return dataclasses.replace(h, area_m2=A, second_moment_m4=h.second_moment_m4 + f.second_moment_m4,
                               shear_coefficient=(h.shear_coefficient * h.area_m2 + f.shear_coefficient * f.area_m2) / A)


INTERIOR_TABLE_POINTS = 64   # intervals of the interior-compliance table over one element


def interior_compliance_m_per_N(sec: BeamSection, le: float, kind: str = "timoshenko",
                                n: int = INTERIOR_TABLE_POINTS) -> np.ndarray:
    """[n + 1] compliance [m/N] of an element clamped at both nodes under a point load at
    xi = i / n: what the interpolated displacement under a load between nodes misses.

    With shape functions that solve the static beam equations (IIE; Hermite for Euler-Bernoulli),
    the nodal displacements under a consistent point load are exact, and the exact deflection at
    the load point is the interpolated one plus the particular solution of the element with both
    ends clamped (superposition). That clamped-clamped compliance is computed exactly by splitting
    the element at the load point into two exact sub-elements (lengths a = xi l, b = l - a) and
    condensing to the joint: c(xi) = [K_left(end) + K_right(start)]^-1_ww; Euler limit
    a^3 b^3 / (3 EI l^3) (Roark, fixed-fixed beam, centre load l^3 / (192 EI)). Put in series with
    Hertz it makes the static load-point stiffness independent of the load's position inside the
    element, which removes the spurious element-passing excitation at v / l_e (issue 9). The web
    (double rail) and the element's inertia are neglected over one element (l_e ~ 4-8 cm)."""
    out = np.zeros(n + 1)
    for i in range(1, n):
        a = le * i / n
        Ka, _ = element_matrices(sec, a, kind)
        Kb, _ = element_matrices(sec, le - a, kind)
        J = Ka[2:, 2:] + Kb[:2, :2]
        out[i] = np.linalg.inv(J)[0, 0]
    return out


@functools.lru_cache(maxsize=32)
def spectral_correction_m_per_N(model: str, rail: RailParams, track: TrackParams,
                                n: int = INTERIOR_TABLE_POINTS, n_bays: int = 24) -> np.ndarray:
    """[n_eb, n + 1] static correction of the spectral rail's load point, m/N, for each of the
    n_eb elements of a bay at xi = i / n: c = exact - L^T K^-1 L, where L are the element's
    Lagrange shapes (they cannot follow the kink of the deflection under a point load) and
    "exact" is the two-node IIE rail at 32 elements per bay with its clamped interior compliance
    (exact statically for a single rail: nodal values exact, test_reference_tracks). Galerkin
    makes c >= 0; it is 0 at the element's end nodes. Computed on a track of n_bays bays of the
    variant's own supports, in the middle bay (the correction is local to the loaded element)."""
    import dataclasses

    import scipy.sparse.linalg as spla
    spec = assemble_fe_track(model, rail, track, n_bays, rail.elements_per_bay)
    ref_rail = dataclasses.replace(rail, fe_element="iie")
    ref = assemble_fe_track(model, ref_rail, track, n_bays, 32)
    layers = rail.layers if model == "fe-double-timoshenko" else (rail.layers[0] if rail.n_layers == 1 else combined_section(rail),)
    ls = track.sleeper_spacing_m
    tab = interior_compliance_m_per_N(layers[0], ls / 32, "timoshenko")
    s_spec, s_ref = spla.splu(spec.K.tocsc()), spla.splu(ref.K.tocsc())
    le = spec.element_length_m
    n_eb = int(round(ls / le))
    x0 = (n_bays // 2) * ls
    out = np.zeros((n_eb, n + 1))
    for k in range(n_eb):
        for i in range(1, n):
            x = x0 + (k + i / n) * le
            xi_r = (x / (ls / 32)) % 1.0
            exact = ref.displacement_at(s_ref.solve(ref.load_vector(0, x)), 0, x).real + \
                np.interp(xi_r * (len(tab) - 1), np.arange(len(tab)), tab)
            L = spec.load_vector(0, x)
            out[k, i] = max(0.0, exact - float(L @ s_spec.solve(L)))
    return out


def simply_supported_frequencies_Hz(sec: BeamSection, L: float, n_elements: int, kind: str = "timoshenko",
                                    n_modes: int = 5) -> np.ndarray:
    """Lowest flexural natural frequencies of a simply supported FE beam (no supports)."""
    import scipy.linalg as sla
    le = L / n_elements
    Ke, Me = element_matrices(sec, le, kind)
    n = 2 * (n_elements + 1)
    K = np.zeros((n, n))
    M = np.zeros((n, n))
    for e in range(n_elements):
        idx = slice(2 * e, 2 * e + 4)
        K[idx, idx] += Ke
        M[idx, idx] += Me
    keep = np.setdiff1d(np.arange(n), [0, n - 2])
    w2 = sla.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)
    f = np.sqrt(np.maximum(w2, 0)) / (2 * math.pi)
    return f[:n_modes]
