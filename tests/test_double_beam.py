"""Double Timoshenko rail: the stiff-web limit is the single beam with the combined section;
head and foot separate where they should."""

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg as sla

from helpers import configs, rail_displacement, track_static
from workbench.inputs.params import with_override
from workbench.model.rail_modal import geometry
from workbench.model.system import assemble_linear, build_variant_model

LS = 0.6
L = 30 * LS


def double_and_single(web_stiffness, proportional):
    """A double-beam config (Table 2 head; foot either Table 2 or proportional to the head:
    same I/A and kappa) and the single beam with the combined section."""
    d = configs(rail="double")[0]
    head, foot = d.rail.head, d.rail.foot
    if proportional:
        foot = dataclasses.replace(foot, second_moment_m4=head.second_moment_m4 * foot.area_m2 / head.area_m2,
                                   shear_coefficient=head.shear_coefficient)
    web = dataclasses.replace(d.rail.web, stiffness_N_per_m2=web_stiffness, damping_N_s_per_m2=0.0)
    d = dataclasses.replace(d, rail=dataclasses.replace(d.rail, foot=foot, web=web))
    A = head.area_m2 + foot.area_m2
    kappa = (head.shear_coefficient * head.area_m2 + foot.shear_coefficient * foot.area_m2) / A
    comb = dataclasses.replace(head, area_m2=A, second_moment_m4=head.second_moment_m4 + foot.second_moment_m4,
                               shear_coefficient=kappa)
    s = dataclasses.replace(d, rail=dataclasses.replace(d.rail, model="modal-timoshenko", section=comb,
                                                        head=None, foot=None, web=None))
    return d, s


def track_frequencies_Hz(cfg, n_modes, f_max):
    g = geometry(L, LS, n_modes)
    m = build_variant_model(cfg, g, np.full(4, L / 2))
    M, K, _ = assemble_linear(m)
    free = m.free_mask()
    free[:10] = False
    w2 = sla.eigh(K[np.ix_(free, free)], np.diag(M[free]), eigvals_only=True)
    f = np.sqrt(np.maximum(w2, 0)) / (2 * math.pi)
    return f[(f > 1.0) & (f < f_max)]


def test_stiff_web_reproduces_the_single_beam():
    """Oracle: the single Timoshenko beam with the combined section (A_h + A_f, I_h + I_f,
    kappa G A summed). With a foot proportional to the head (same I/A and kappa) and a rigid web
    the double-beam equations reduce to the single beam's. What remains at a finite k_web is the
    web's local compression under point loads, which the static-correction shapes resolve: a
    shear beam on an elastic layer under a point load P deflects locally by
    P / (2 sqrt(kGA_h k_web)) (string on a Winkler foundation, Hetenyi 1946). So the difference of
    the static deflections under the load must match that formula within 15 % at k_web = 1e11 ..
    1e13 N/m^2, the track natural frequencies below 2.5 kHz must converge to the single beam's at
    the same rate (fitted 0.5 +- 0.1 per decade of k_web) and agree within 1e-3 at 1e13. With the
    seed's Table 2 foot the limit is the combined beam with the head's shear stiffness (see
    below), within 0.1 %."""
    nm = int(2 * L / LS)
    errs = []
    ks = np.array([1e11, 1e12, 1e13])
    P = 1e5
    x = 15 * LS
    for k in ks:
        d, s = double_and_single(k, proportional=True)
        md, xd, _ = track_static(d, L, LS, nm, x, P)
        ms, xs, _ = track_static(s, L, LS, nm, x, P)
        wd = rail_displacement(md, xd, 0, x)[0] + md.contact_compliance_m_per_N(np.array([x]))[0] * P
        ws = rail_displacement(ms, xs, 0, x)[0] + ms.contact_compliance_m_per_N(np.array([x]))[0] * P
        local = P / (2 * math.sqrt(d.rail.head.shear_stiffness_N * k))
        assert abs((wd - ws) / local - 1) < 0.15, (k, wd - ws, local)
        fd = track_frequencies_Hz(d, nm, 2500.0)
        fs = track_frequencies_Hz(s, nm, 2800.0)[:len(fd)]
        errs.append(np.max(np.abs(fd / fs - 1)))
    rate = -np.polyfit(np.log10(ks), np.log10(errs), 1)[0]
    assert abs(rate - 0.5) < 0.1, (rate, errs)
    assert errs[-1] < 1e-3
    # Table 2 foot: its bending stiffness is so small that its rotation follows the slope w' and
    # its shear strain vanishes, so the rigid-web limit is the combined beam with the *head's*
    # shear stiffness only (0.57 % softer than with the summed kGA on this track).
    d, s = double_and_single(1e13, proportional=False)
    head, comb = d.rail.head, s.rail.section
    s_head_shear = dataclasses.replace(s, rail=dataclasses.replace(s.rail, section=dataclasses.replace(
        comb, shear_coefficient=head.shear_coefficient * head.area_m2 / comb.area_m2)))
    md, xd, _ = track_static(d, L, LS, nm, 15 * LS)
    ms, xs, _ = track_static(s_head_shear, L, LS, nm, 15 * LS)
    ratio = rail_displacement(md, xd, 0, 15 * LS)[0] / rail_displacement(ms, xs, 0, 15 * LS)[0]
    assert abs(ratio - 1) < 1e-3, ratio


def test_head_and_foot_move_in_antiphase_at_the_web_cut_on():
    """Oracle: two masses per metre m_h, m_f joined by the web k_web have, at long wavelength,
    one in-phase (rigid-body-like) and one antiphase motion at w^2 = k_web (1/m_h + 1/m_f) with
    m_h w_h + m_f w_f = 0. For the unsupported double beam's first mode (L = 60 m) the modal
    4x4 block must show that frequency within 0.1 % (bending enters as (kb)^4 EI / k_web ~ 1e-9)
    and the antiphase shape; with the default web that cut-on is the documented 5.0 kHz."""
    d = configs(rail="double")[0]
    Lr = 60.0
    g = geometry(Lr, LS, 4)
    m = build_variant_model(d, g, np.full(4, Lr / 2))
    w = m.web_coefficients()
    lh, lf = m.layers
    k = 0
    Kb = np.zeros((4, 4))
    Kb[0, 0] = lh.k_qq[k] + w["k_hh"]
    Kb[0, 1] = Kb[1, 0] = lh.k_qr[k]
    Kb[1, 1] = lh.k_rr[k]
    Kb[2, 2] = lf.k_qq[k] + w["k_ff"]
    Kb[2, 3] = Kb[3, 2] = lf.k_qr[k]
    Kb[3, 3] = lf.k_rr[k]
    Kb[0, 2] = Kb[2, 0] = -w["k_hf"]
    lam, vec = np.linalg.eigh(Kb)
    mh, mf = m.masses_per_length_kg_per_m
    kw = d.rail.web.stiffness_N_per_m2
    target = math.sqrt(kw * (1 / mh + 1 / mf))
    i = int(np.argmin(np.abs(np.sqrt(lam) - target)))
    assert abs(math.sqrt(lam[i]) / target - 1) < 1e-3
    assert abs(target / (2 * math.pi) - 5000.0) < 1.0
    # physical displacements: w = Z_k q = sqrt(2/(m L)) sin(.) q
    wh = vec[0, i] * lh.norm
    wf = vec[2, i] * lf.norm
    assert wh * wf < 0
    assert abs(mh * wh + mf * wf) < 1e-3 * mf * abs(wf)


@pytest.mark.parametrize("kind", ["continuous", "discrete"])
def test_web_carries_the_wheel_load_and_separates_only_near_it(kind):
    """Oracle: statics of the head beam, which rests only on the web (pads act on the foot):
    the total web force must equal the applied load P. The integral over the modal and
    static-correction fields misses only the share carried by the point load's remaining residual
    (a compliance c_rem at the load, not a field: ~0.1 % here), so the deficit must stay below
    0.2 % at NM = 2, 4, 8 L / l_s and below 0.1 % at 8 L / l_s. Head and foot separate where the load passes through the web: the
    web is compressed (head below foot) under the load and over the next two sleepers, and the
    separation dies out with the rail's deflection: below 0.5 % of its peak 4.8 m away."""
    d = configs(rail="double")[0]
    if kind == "discrete":
        d = with_override(d, "rail.web.kind", "discrete")
    P = 1e5
    x_load = 15 * LS + 0.5 * LS           # above a sleeper
    kw = d.rail.web.stiffness_N_per_m2
    deficits = []
    for factor in (2, 4, 8):
        m, x, _ = track_static(d, L, LS, int(factor * L / LS), x_load, P)
        if kind == "continuous":
            xs = np.linspace(0, L, 40001)
            total = np.trapezoid(kw * (rail_displacement(m, x, 0, xs) - rail_displacement(m, x, 1, xs)), xs)
        else:
            xs = m.geom.sleeper_x_m
            total = np.sum(kw * LS * (rail_displacement(m, x, 0, xs) - rail_displacement(m, x, 1, xs)))
        deficits.append(abs(total / P - 1))
    assert deficits[2] < 1e-3 and max(deficits) < 2e-3, deficits
    rel = [(rail_displacement(m, x, 0, x_load + o) - rail_displacement(m, x, 1, x_load + o))[0]
           for o in (0.0, LS, 2 * LS, 8 * LS, 10 * LS)]
    assert rel[0] > rel[1] > rel[2] > 0
    assert max(abs(rel[3]), abs(rel[4])) < 5e-3 * rel[0], rel


@pytest.mark.parametrize("kind", ["continuous", "discrete"])
def test_assembled_matrices_add_each_point_term_as_its_full_gram_product(kind):
    """Oracle: the sleeper-point, ballast and ballast-shear terms of assemble_linear added as the
    full n x n products k B^T B (the assembly before it was restricted to the columns each B
    touches). The same sums, so K and C agree to round-off (1e-14 of their largest entry), with
    a continuous and a discrete web (the web springs at the sleepers are a second point term)."""
    from workbench.model.system import sleeper_point_terms
    c = configs(rail="double", cutoff=3000.0)[0]
    if kind == "discrete":
        c = with_override(with_override(c, "rail.web.kind", "discrete"), "rail.web.stiffness_N_per_m2", 4.2857e9)
    g = geometry(24 * 0.6, 0.6, 48)
    m = build_variant_model(c, g, 7.2 + np.array([-1.5, -0.5, 0.5, 1.5]))
    M, K, C = assemble_linear(m)
    _, K0, C0 = assemble_linear(m, sleeper_points=False)
    tr = c.track
    ns, n = g.n_sleepers, m.n_dof
    si, bi = m.sleeper_index, m.ballast_index
    Bb = np.zeros((ns, n))
    Bb[:, si], Bb[:, bi] = np.eye(ns), -np.eye(ns)
    Bs = np.zeros((ns - 1, n))
    Bs[np.arange(ns - 1), bi.start + np.arange(ns - 1)] = 1.0
    Bs[np.arange(ns - 1), bi.start + np.arange(1, ns)] = -1.0
    Kf, Cf = np.zeros((n, n)), np.zeros((n, n))
    for B, k, cc in sleeper_point_terms(m):
        Kf += k * B.T @ B
        Cf += cc * B.T @ B
    np.testing.assert_allclose(K - K0, Kf, rtol=0, atol=1e-14 * np.abs(K).max())
    np.testing.assert_allclose(C - C0, Cf, rtol=0, atol=1e-14 * np.abs(C).max())
    for A, ks in ((K0, (tr.ballast_stiffness_N_per_m, tr.ballast_shear_stiffness_N_per_m)),
                  (C0, (tr.ballast_damping_N_s_per_m, tr.ballast_shear_damping_N_s_per_m))):
        full = ks[0] * Bb.T @ Bb + ks[1] * Bs.T @ Bs
        part = A[np.ix_(np.r_[si, bi], np.r_[si, bi])]  # sleepers and ballast only
        ref = full[np.ix_(np.r_[si, bi], np.r_[si, bi])]
        ref[ns:, ns:] += np.eye(ns) * (tr.subgrade_stiffness_N_per_m if A is K0 else tr.subgrade_damping_N_s_per_m)
        np.testing.assert_allclose(part, ref, rtol=0, atol=1e-14 * np.abs(A).max())


@pytest.mark.parametrize("kind", ["continuous", "discrete"])
def test_head_foot_relative_displacement_under_the_load_is_independent_of_the_mode_count(kind):
    """Oracle: convergence under mode refinement (the static solution of one load does not depend
    on how many modes represent it). The head-minus-foot displacement under a point load is the
    modes' and static-correction shapes' share plus c_rel(x) P, the share of the omitted modes
    (workbench/model/rail_residual.py: c_rel = c_rem - c_foot). With it the value at NM = 2, 4 and
    8 L / l_s must equal the one at NM = 32 L / l_s within 1e-3 (measured: <= 1e-4, both web kinds,
    load above a sleeper and at mid-bay). Without it the modal value misses 0.7-120 % (measured at
    these mode counts: mid-bay with a continuous web -119 / -93 / -53 %), so the check can fail; the
    missing share must also shrink as the mode count grows (it is the omitted modes')."""
    d = configs(rail="double")[0]
    if kind == "discrete":
        d = with_override(d, "rail.web.kind", "discrete")
    P = 1e5
    for x_load, over_sleeper in ((15 * LS + 0.5 * LS, True), (15 * LS, False)):
        xl = np.array([x_load])
        with_c, without_c = [], []
        for factor in (2, 4, 8, 32):
            m, x, _ = track_static(d, L, LS, int(factor * L / LS), x_load, P)
            r = (rail_displacement(m, x, 0, xl) - rail_displacement(m, x, 1, xl))[0]
            without_c.append(r)
            with_c.append(r + m.aug.relative_at(xl)[0] * P)
        ref = with_c[-1]
        err_with = np.abs(np.array(with_c[:3]) / ref - 1)
        err_without = np.abs(np.array(without_c[:3]) / ref - 1)
        assert np.max(err_with) < 1e-3, (kind, x_load, err_with)
        if kind == "discrete" and over_sleeper:
            # the discrete web's spring sits at the sleeper, where the shapes are exact: nothing is left
            assert np.max(err_without) < 1e-6, err_without
        else:
            assert np.min(err_without) > 5e-3 and np.all(np.diff(err_without) < 0), (kind, x_load, err_without)
