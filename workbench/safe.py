"""Semi-analytical finite elements (SAFE, waveguide FE) of a prismatic elastic section: the free
rail's cross-section reference (issue 10, first part: formulation, assembly, dispersion).

Displacement u(x, y, z, t) = U(y, z) e^{i (k x - w t)}, three components per node, the section
(y lateral, z vertical) meshed in 6-node quadratic triangles (linear ones lock in thin parts).
With engineering strains (e_xx, e_yy, e_zz, g_yz, g_xz, g_xy) = (B0 + i k B1) U, B0 holding the
in-plane derivatives and B1 the x-derivative's factor, the weak form gives (Gavric 1995)::

    [K00 + i k K1 + k^2 K11 - w^2 M] U = 0,     K1 = K01 - K01^T (real, skew),
    K00 = int B0^T D B0,  K01 = int B0^T D B1,  K11 = int B1^T D B1,  M = int rho N^T N,

Hermitian for real k. Substituting U_x = i U~_x (Hayashi, Song & Rose 2003; Bartoli et al. 2006)
makes it real symmetric, because K00 and K11 do not couple U_x with (U_y, U_z) and K1 only does::

    [K00 + k K1s + k^2 K11 - w^2 M] U~ = 0,     K1s = S K1, S = diag(+1 on U_x, -1 on U_y, U_z).

That real symmetric form is used throughout: real k gives real symmetric eigenproblems (sparse
shift-invert), a real w a quadratic eigenproblem in k (linearised, complex k). Group velocity
from the eigenvector (Hellmann-Feynman): c_g = U~^T (K1s + 2 k K11) U~ / (2 w U~^T M U~).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

# Dunavant's 6-point rule on the reference triangle (exact to degree 4: the mass of quadratic
# elements), points in (xi, eta), weights summing to 1/2
_A1, _W1 = 0.445948490915965, 0.223381589678011
_A2, _W2 = 0.091576213509771, 0.109951743655322
QUAD_PTS = np.array([[_A1, _A1], [1 - 2 * _A1, _A1], [_A1, 1 - 2 * _A1],
                     [_A2, _A2], [1 - 2 * _A2, _A2], [_A2, 1 - 2 * _A2]])
QUAD_W = 0.5 * np.array([_W1, _W1, _W1, _W2, _W2, _W2])


def shape_t6(xi: float, eta: float) -> tuple[np.ndarray, np.ndarray]:
    """6-node triangle (corners 0, 1, 2; mid-sides 3 = 01, 4 = 12, 5 = 20): N [6], dN/d(xi, eta) [6, 2]."""
    l1, l2, l3 = 1.0 - xi - eta, xi, eta
    N = np.array([l1 * (2 * l1 - 1), l2 * (2 * l2 - 1), l3 * (2 * l3 - 1), 4 * l1 * l2, 4 * l2 * l3, 4 * l3 * l1])
    dl = np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]])       # d(l1, l2, l3)/d(xi, eta)
    dN = np.empty((6, 2))
    for a in range(2):
        d1, d2, d3 = dl[0, a], dl[1, a], dl[2, a]
        dN[0, a] = (4 * l1 - 1) * d1
        dN[1, a] = (4 * l2 - 1) * d2
        dN[2, a] = (4 * l3 - 1) * d3
        dN[3, a] = 4 * (d1 * l2 + l1 * d2)
        dN[4, a] = 4 * (d2 * l3 + l2 * d3)
        dN[5, a] = 4 * (d3 * l1 + l3 * d1)
    return N, dN


def elasticity_matrix(E_Pa: float, nu: float) -> np.ndarray:
    """Isotropic D [6, 6] for (e_xx, e_yy, e_zz, g_yz, g_xz, g_xy), Pa."""
    lam = E_Pa * nu / ((1 + nu) * (1 - 2 * nu))
    mu = E_Pa / (2 * (1 + nu))
    D = np.zeros((6, 6))
    D[:3, :3] = lam
    D[np.arange(3), np.arange(3)] += 2 * mu
    D[3, 3] = D[4, 4] = D[5, 5] = mu
    return D


def element_matrices(yz: np.ndarray, D: np.ndarray, rho: float) -> tuple[np.ndarray, ...]:
    """(K00, K01, K11, M) [18, 18] of one quadratic triangle with node coordinates yz [6, 2] (m);
    DOFs node-major (U_x, U_y, U_z)."""
    K00 = np.zeros((18, 18))
    K01 = np.zeros((18, 18))
    K11 = np.zeros((18, 18))
    M = np.zeros((18, 18))
    for (xi, eta), w in zip(QUAD_PTS, QUAD_W):
        N, dN = shape_t6(xi, eta)
        J = dN.T @ yz                            # [2, 2] d(y, z)/d(xi, eta)
        det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
        if det <= 0:
            raise ValueError("element with non-positive Jacobian (nodes must be counter-clockwise)")
        dxy = dN @ np.linalg.inv(J).T            # [6, 2] dN/dy, dN/dz
        Ny, Nz = dxy[:, 0], dxy[:, 1]
        B0 = np.zeros((6, 18))
        B1 = np.zeros((6, 18))
        B0[1, 1::3] = Ny          # e_yy
        B0[2, 2::3] = Nz          # e_zz
        B0[3, 1::3] = Nz          # g_yz
        B0[3, 2::3] = Ny
        B0[4, 0::3] = Nz          # g_xz (in-plane part)
        B0[5, 0::3] = Ny          # g_xy
        B1[0, 0::3] = N           # e_xx = i k U_x
        B1[4, 2::3] = N           # g_xz: + i k U_z
        B1[5, 1::3] = N           # g_xy: + i k U_y
        dw = w * det
        K00 += dw * B0.T @ D @ B0
        K01 += dw * B0.T @ D @ B1
        K11 += dw * B1.T @ D @ B1
        NN = np.outer(N, N) * (rho * dw)
        for c in range(3):
            M[c::3, c::3] += NN
    return K00, K01, K11, M


@dataclass(frozen=True)
class SafeSection:
    """Assembled real symmetric SAFE matrices of one section (sparse, n = 3 x nodes)."""

    nodes_m: np.ndarray         # [n_nodes, 2] (y, z) m
    elements: np.ndarray        # [n_el, 6] int
    K00: sp.csr_matrix          # N/m per metre of rail ... (all K in N/m^2 x m^2 units of the weak form)
    K1s: sp.csr_matrix
    K11: sp.csr_matrix
    M: sp.csr_matrix            # kg/m
    density_kg_per_m3: float

    @property
    def n_dof(self) -> int:
        return 3 * len(self.nodes_m)

    def stiffness(self, k_rad_per_m: float) -> sp.csr_matrix:
        return (self.K00 + k_rad_per_m * self.K1s + k_rad_per_m**2 * self.K11).tocsr()

    def area_m2(self) -> float:
        """Section area from the mass matrix: the x-component block sums to rho A."""
        return float(self.M[0::3, 0::3].sum() / self.density_kg_per_m3)


def assemble(nodes_m: np.ndarray, elements: np.ndarray, E_Pa: float, nu: float, rho_kg_per_m3: float) -> SafeSection:
    D = elasticity_matrix(E_Pa, nu)
    n = 3 * len(nodes_m)
    rows, cols = [], []
    vals = {k: [] for k in ("K00", "K1", "K11", "M")}
    for el in elements:
        k00, k01, k11, m = element_matrices(nodes_m[el], D, rho_kg_per_m3)
        dofs = (3 * el[:, None] + np.arange(3)[None, :]).ravel()
        r = np.repeat(dofs, 18)
        c = np.tile(dofs, 18)
        rows.append(r)
        cols.append(c)
        vals["K00"].append(k00.ravel())
        vals["K1"].append((k01 - k01.T).ravel())
        vals["K11"].append(k11.ravel())
        vals["M"].append(m.ravel())
    r, c = np.concatenate(rows), np.concatenate(cols)
    mat = {k: sp.coo_matrix((np.concatenate(v), (r, c)), shape=(n, n)).tocsr() for k, v in vals.items()}
    S = sp.diags(np.tile([1.0, -1.0, -1.0], len(nodes_m)))
    K1s = (S @ mat["K1"]).tocsr()
    return SafeSection(nodes_m=np.asarray(nodes_m, float), elements=np.asarray(elements), K00=mat["K00"], K1s=K1s,
                       K11=mat["K11"], M=mat["M"], density_kg_per_m3=rho_kg_per_m3)


def frequencies_at(section: SafeSection, k_rad_per_m: float, n_modes: int,
                   shift_rad_per_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Lowest n_modes angular frequencies [rad/s] and real eigenvectors U~ [n, n_modes] at a real
    wavenumber, by sparse shift-invert. The default shift -(w_ref)^2 lies below the four rigid-body
    branches of k = 0, with w_ref = 1e-3 c_s / d (c_s the shear-wave speed, d the section size)."""
    K = section.stiffness(k_rad_per_m)
    if shift_rad_per_s is None:
        span = np.ptp(section.nodes_m, axis=0).max()
        cs = math.sqrt(float(section.K00.diagonal().max()) / float(section.M.diagonal().max())) * span
        shift_rad_per_s = 1e-3 * cs / span
    sigma = -shift_rad_per_s**2
    if section.n_dof <= 600:
        lam, vec = sla.eigh(K.toarray(), section.M.toarray())
        lam, vec = lam[:n_modes], vec[:, :n_modes]
    else:
        lam, vec = spla.eigsh(K.tocsc(), k=n_modes, M=section.M.tocsc(), sigma=sigma, which="LM")
        order = np.argsort(lam)
        lam, vec = lam[order], vec[:, order]
    return np.sqrt(np.maximum(lam, 0.0)), vec


def group_velocity_m_per_s(section: SafeSection, k_rad_per_m: float, omega_rad_per_s: float,
                           vec: np.ndarray) -> float:
    """c_g = U~^T (K1s + 2 k K11) U~ / (2 w U~^T M U~) (derivative of the Rayleigh quotient)."""
    num = vec @ ((section.K1s + 2 * k_rad_per_m * section.K11) @ vec)
    den = 2 * omega_rad_per_s * (vec @ (section.M @ vec))
    return float(num / den)


def wavenumbers_at(section: SafeSection, omega_rad_per_s: float) -> tuple[np.ndarray, np.ndarray]:
    """All complex wavenumbers k [rad/m] at a real frequency and their section shapes [n, 2n], from
    the linearised quadratic eigenproblem (dense; for small sections):
    [[0, I], [-(K00 - w^2 M), -K1s]] z = k [[I, 0], [0, K11]] z, z = (U~, k U~)."""
    n = section.n_dof
    A0 = (section.K00 - omega_rad_per_s**2 * section.M).toarray()
    A1 = section.K1s.toarray()
    A2 = section.K11.toarray()
    I = np.eye(n)
    Z = np.zeros((n, n))
    A = np.block([[Z, I], [-A0, -A1]])
    B = np.block([[I, Z], [Z, A2]])
    k, z = sla.eig(A, B)
    return k, z[:n]


def classify_waves(k: np.ndarray, rel_tol: float = 1e-6) -> np.ndarray:
    """'propagating' (k real), 'evanescent' (k imaginary) or 'complex', per wavenumber."""
    k = np.asarray(k)
    scale = np.maximum(np.abs(k), 1e-300)
    out = np.full(k.shape, "complex", dtype=object)
    out[np.abs(k.imag) <= rel_tol * scale] = "propagating"
    out[(np.abs(k.real) <= rel_tol * scale) & (np.abs(k.imag) > rel_tol * scale)] = "evanescent"
    return out


def rectangle_mesh(width_m: float, height_m: float, ny: int, nz: int) -> tuple[np.ndarray, np.ndarray]:
    """Structured quadratic-triangle mesh of a width x height rectangle centred on (0, 0): nodes
    [(2 ny + 1)(2 nz + 1), 2] (y, z) m and elements [2 ny nz, 6] (counter-clockwise), mirror
    symmetric about y = 0 for even ny."""
    ys = np.linspace(-width_m / 2, width_m / 2, 2 * ny + 1)
    zs = np.linspace(-height_m / 2, height_m / 2, 2 * nz + 1)
    Y, Zg = np.meshgrid(ys, zs, indexing="ij")
    nodes = np.column_stack([Y.ravel(), Zg.ravel()])
    idx = lambda i, j: i * (2 * nz + 1) + j  # noqa: E731
    els = []
    for i in range(ny):
        for j in range(nz):
            a, b = 2 * i, 2 * j
            p00, p20, p02, p22 = idx(a, b), idx(a + 2, b), idx(a, b + 2), idx(a + 2, b + 2)
            p10, p01, p11, p21, p12 = idx(a + 1, b), idx(a, b + 1), idx(a + 1, b + 1), idx(a + 2, b + 1), idx(a + 1, b + 2)
            if i >= ny / 2:        # diagonals mirrored about y = 0: the mesh is symmetric for even ny
                els.append([p00, p20, p22, p10, p21, p11])
                els.append([p00, p22, p02, p11, p12, p01])
            else:
                els.append([p00, p20, p02, p10, p11, p01])
                els.append([p20, p22, p02, p21, p12, p11])
    return nodes, np.array(els, dtype=int)
