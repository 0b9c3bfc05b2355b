"""Static deflection of the supported modal rail against an independent direct stiffness solve
and against the beam-on-elastic-foundation formula."""

import dataclasses
import math

import numpy as np
import pytest

from helpers import configs, track_static
from workbench.inputs.params import with_override

P_N = 1.0e5


def modal_static_deflection(cfg, L, ls, n_modes, x_load):
    """Deflection under the load: modes + static-correction shapes + the remaining residual c_rem P
    (the last two only with contact.residual_flexibility)."""
    m, x, phi = track_static(cfg, L, ls, n_modes, x_load, P_N)
    return phi @ x + m.contact_compliance_m_per_N(np.array([x_load]))[0] * P_N


def direct_stiffness_deflection(cfg, L, ls, x_load):
    """Independent oracle: exact two-node Timoshenko beam elements (Przemieniecki's shear-flexible
    stiffness, exact for nodal loads), nodes at the ends, at every sleeper and at the load; pad,
    ballast, subgrade and ballast-shear springs as in Zhai's three-layer model; w = 0 at both ends."""
    sec = cfg.rail.section
    EI, kGA = sec.bending_stiffness_N_m2, sec.shear_stiffness_N
    tr = cfg.track
    ns = int(round(L / ls))
    xs = (np.arange(ns) + 0.5) * ls
    nodes = np.unique(np.concatenate([[0.0, L], xs, [x_load]]))
    nn = len(nodes)
    ndof = 2 * nn + 2 * ns
    K = np.zeros((ndof, ndof))
    for e in range(nn - 1):
        le = nodes[e + 1] - nodes[e]
        ph = 12 * EI / (kGA * le * le)
        c = EI / (le**3 * (1 + ph))
        ke = c * np.array([[12, 6 * le, -12, 6 * le],
                           [6 * le, (4 + ph) * le * le, -6 * le, (2 - ph) * le * le],
                           [-12, -6 * le, 12, -6 * le],
                           [6 * le, (2 - ph) * le * le, -6 * le, (4 + ph) * le * le]])
        idx = [2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3]
        K[np.ix_(idx, idx)] += ke

    def spring(a, b, k):
        K[a, a] += k
        K[b, b] += k
        K[a, b] -= k
        K[b, a] -= k

    fixed = [0, 2 * (nn - 1)]
    for i, x in enumerate(xs):
        n = int(np.argmin(np.abs(nodes - x)))
        s, b = 2 * nn + i, 2 * nn + ns + i
        spring(2 * n, s, tr.pad_stiffness_N_per_m)
        if tr.support_layers >= 2:
            spring(s, b, tr.ballast_stiffness_N_per_m)
        else:
            fixed.append(s)
        if tr.support_layers == 3:
            K[b, b] += tr.subgrade_stiffness_N_per_m
            if i < ns - 1:
                spring(b, b + 1, tr.ballast_shear_stiffness_N_per_m)
        else:
            fixed.append(b)
    F = np.zeros(ndof)
    n_load = int(np.argmin(np.abs(nodes - x_load)))
    F[2 * n_load] = P_N
    free = np.setdiff1d(np.arange(ndof), fixed)
    u = np.zeros(ndof)
    u[free] = np.linalg.solve(K[np.ix_(free, free)], F[free])
    return u[2 * n_load]


@pytest.mark.parametrize("where", ["mid_span", "above_sleeper", "quarter_bay"])
def test_static_correction_makes_the_modal_rail_exact_at_every_mode_count(where):
    """Oracle: the direct stiffness solve above (exact for point loads). With the static-correction
    shapes at the sleepers and the remaining residual at the load (workbench.model.rail_residual) the
    modal rail's static response is exact up to the series' own truncation (explicit alias sums,
    closed-form 1/k^2 tail, linear tables over l_s/64): within 2e-4 at NM = 2, 4 and 8 times
    2 L / l_s, on the default track and on a 1000 MN/m pad (where the uncorrected rail is worst)."""
    cfg = configs(rail="chn60")[0]
    ls = cfg.track.sleeper_spacing_m
    L = 30 * ls
    x_load = {"mid_span": 15 * ls, "above_sleeper": 15.5 * ls, "quarter_bay": 15.25 * ls}[where]
    for pad in (cfg.track.pad_stiffness_N_per_m, 1.0e9):
        c = with_override(cfg, "track.pad_stiffness_N_per_m", pad)
        ref = direct_stiffness_deflection(c, L, ls, x_load)
        for n in np.array([2, 4, 8]) * int(2 * L / ls):
            err = abs(modal_static_deflection(c, L, ls, n, x_load) / ref - 1)
            assert err < 2e-4, (pad, n, err)


@pytest.mark.parametrize("where", ["mid_span", "above_sleeper"])
def test_uncorrected_modal_static_deflection_converges_like_1_over_NM(where):
    """Why the correction exists. Oracle: the direct stiffness solve above. Without it
    (contact.residual_flexibility = false) the modal series of a point-load deflection converges
    like its shear-flexibility tail sum_{k>NM} 2 / (L kGA kb^2) ~ 1/NM, so the error must fall at
    the fitted rate 1.0 (+-0.1) and be below 1 % at NM = 4 L / l_s."""
    cfg = with_override(configs(rail="chn60")[0], "contact.residual_flexibility", False)
    ls = cfg.track.sleeper_spacing_m
    L = 30 * ls
    x_load = 15 * ls if where == "mid_span" else 15.5 * ls
    ref = direct_stiffness_deflection(cfg, L, ls, x_load)
    n_list = np.array([2, 4, 8]) * int(2 * L / ls)
    err = np.array([abs(modal_static_deflection(cfg, L, ls, n, x_load) - ref) / ref for n in n_list])
    rate = -np.polyfit(np.log(n_list), np.log(err), 1)[0]
    assert abs(rate - 1.0) < 0.1, rate
    assert err[0] < 0.01
    assert 0.5e-3 < ref < 2e-3     # plausibility: ~1.2 mm under 100 kN on this track


def test_static_deflection_against_beam_on_elastic_foundation():
    """Oracle: infinite Euler beam on a Winkler foundation, w0 = P beta / (2k), beta = (k/(4EI))^1/4
    (Hetenyi 1946), k = per-sleeper series stiffness of pad and ballast / l_s (two-layer support).
    (a) In its own limit (sleepers 0.15 m apart, shear stiffness x 100, same k) the modal rail must
    agree within 1 %. (b) On the real track (0.6 m discrete supports, Timoshenko shear) the formula
    is an estimate: discreteness and shear add 5-9 % (measured here: +8.5 % at mid-span,
    +4.8 % above a sleeper); require agreement within 10 % and that the rail is softer than w0."""
    cfg = with_override(configs(rail="chn60")[0], "track.support_layers", 2)
    tr, sec = cfg.track, cfg.rail.section
    ls = tr.sleeper_spacing_m
    k_seat = 1.0 / (1.0 / tr.pad_stiffness_N_per_m + 1.0 / tr.ballast_stiffness_N_per_m)
    k = k_seat / ls
    beta = (k / (4 * sec.bending_stiffness_N_m2)) ** 0.25
    w0 = P_N * beta / (2 * k)
    L = 30 * ls
    for x in (15 * ls, 15.5 * ls):
        w = modal_static_deflection(cfg, L, ls, int(8 * L / ls), x)
        assert w0 < w < 1.10 * w0, (x, w, w0)
    # (a) continuous, shear-rigid limit
    ls2 = 0.15
    stiff = dataclasses.replace(sec, area_m2=sec.area_m2 * 100, density_kg_per_m3=sec.density_kg_per_m3 / 100)
    lim = dataclasses.replace(cfg, rail=dataclasses.replace(cfg.rail, section=stiff),
                              track=dataclasses.replace(tr, sleeper_spacing_m=ls2,
                                                        pad_stiffness_N_per_m=tr.pad_stiffness_N_per_m * ls2 / ls,
                                                        ballast_stiffness_N_per_m=tr.ballast_stiffness_N_per_m * ls2 / ls))
    L2 = 120 * ls2
    w = modal_static_deflection(lim, L2, ls2, int(4 * L2 / ls2), 60 * ls2)
    assert abs(w / w0 - 1) < 0.01, (w, w0)
    assert math.isfinite(w)


@pytest.mark.parametrize("G", [None, 1e-11])
def test_static_equilibrium_on_a_rough_start_and_a_stiff_contact(G):
    """Oracles: the vehicle's global force balance (the four wheel loads carry the whole vehicle,
    sum P = (M_c + 2 M_t + 4 M_w) g / 2 per rail; Newton's law for the free body) and the contact
    law at every wheel (G P^(2/3) + c P = b.x - eta). The start is rough - the wheels sit on
    irregularities of +1, -0.5, 0 and +2 mm - and the contact either the worn tread's or a Hertz
    spring 4000x stiffer (G = 1e-11 m/N^(2/3)); Newton on the true contact tangent, open wheels
    stepping as springs through delta = 0, must converge in at most 20 iterations (measured 7 and
    14; the frozen tangent took 52, and never converged at G = 1e-11). The vehicle is statically
    determinate (two wheelsets per bogie, two bogies per car), so the loads come out equal."""
    from workbench.inputs.params import with_override
    from workbench.model.contact import contact_force
    from workbench.model.rail_modal import geometry
    from workbench.model.system import build_variant_model, static_equilibrium
    c = configs(rail="single")[0]
    if G is not None:
        c = with_override(c, "contact.contact_constant_m_per_N2_3", G)
    L = 60.0
    m = build_variant_model(c, geometry(L, c.track.sleeper_spacing_m, 200), L / 2 + np.array([10.0, 7.5, -7.5, -10.0]))
    eta = np.array([1.0e-3, -0.5e-3, 0.0, 2.0e-3])
    st = static_equilibrium(m, eta)
    assert st.iterations <= 20
    v = c.vehicle
    weight = (v.car_body_mass_kg + 2 * v.bogie_mass_kg + 4 * v.wheelset_mass_kg) * v.gravity_m_per_s2 / 2.0
    assert st.wheel_load_N.sum() == pytest.approx(weight, rel=1e-9)
    np.testing.assert_allclose(st.wheel_load_N, weight / 4.0, rtol=1e-9)
    B = m.contact_vectors()
    P = contact_force(B @ st.x - eta, m.G_m_per_N2_3, m.contact_compliance_m_per_N())
    np.testing.assert_allclose(P, st.wheel_load_N, rtol=1e-9)      # k eps |x|: 3e-11 at G = 1e-11


def test_grid_shapes_equal_the_interpolated_shapes_on_the_table_grid():
    """Oracle: Augmentation.shapes_at (the kernel's interpolation, sines evaluated). On the table
    grid x_i = i l_s / n the integer-phase lookup of workbench.model.rail_residual.grid_shapes
    (used for the wheel residual c_rem and c_rel) gives the same shapes to round-off (1e-12 of
    their largest value), for both layers of a double rail and an odd and an even bay count; a grid
    that is not the bays times the table intervals is refused."""
    from workbench.model.rail_residual import TABLE_POINTS, build_augmentation, grid_shapes
    rail = configs(rail="double")[0].rail
    assert rail.n_layers == 2
    for ns, nm in ((35, 70), (40, 90)):
        aug = build_augmentation(rail, ns * 0.6, 0.6, nm)
        n_grid = TABLE_POINTS * ns
        x = np.arange(n_grid + 1) * (0.6 / TABLE_POINTS)
        for si, st in enumerate(aug.sets):
            for layer in range(2):
                ref = aug.shapes_at(si, layer, x)
                got = grid_shapes(st.tables[layer], n_grid)
                assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))
    with pytest.raises(ValueError, match="n_grid"):
        grid_shapes(aug.sets[0].tables[0], n_grid + 1)
