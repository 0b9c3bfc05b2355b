"""Track receptance: the semi-analytical reference, FE and modal rails against it, pinned-pinned
detection, EN 15461 decay rate, and the time-domain engine against the frequency domain."""

import dataclasses
import math

import numpy as np
import pytest

from helpers import configs
from test_kernel_twin import DISCRETE
from test_rail_modal import CHN60
from workbench.analysis.receptance import (EN15461_BAYS, decay_rate_dB_per_m, detect_resonances, reference_receptance,
                                  third_octave_bands, timoshenko_green, track_receptance)

FREQS = np.r_[np.arange(20.0, 900.0, 20.0), np.arange(900.0, 1400.0, 5.0), np.arange(1400.0, 2001.0, 50.0)]


@pytest.fixture(scope="module")
def single():
    c = configs(rail="single", cutoff=3000.0)[0]
    out = {"cfg": c}
    for model in ("reference", "fe-timoshenko", "modal-timoshenko"):
        out[model] = track_receptance(model, c.rail, c.track, c.vehicle, FREQS)
    return out


def test_green_function_euler_limit():
    """Oracle: infinite free Euler-Bernoulli beam, receptance (1/(4 EI k^3)) [-i e^{-ik|x|} - e^{-k|x|}],
    k^4 = m w^2 / EI (Thompson, Railway Noise and Vibration, eq. 3.17 with s = 0, via reference
    data 5.4). A section 1e4 times stiffer in shear with negligible rotary inertia must reproduce it
    within 1e-3."""
    sec = dataclasses.replace(CHN60, area_m2=CHN60.area_m2 * 1e4, density_kg_per_m3=CHN60.density_kg_per_m3 / 1e4,
                              second_moment_m4=CHN60.second_moment_m4)
    EI, m = sec.bending_stiffness_N_m2, sec.mass_per_length_kg_per_m
    x = np.array([0.0, 0.3, 1.1, 2.5])
    for f in (50.0, 300.0, 1000.0):
        w = 2 * math.pi * f
        k = (m * w * w / EI) ** 0.25
        euler = (-1j * np.exp(-1j * k * x) - np.exp(-k * x)) / (4 * EI * k**3)
        np.testing.assert_allclose(timoshenko_green(sec, w, x), euler, rtol=1e-3, atol=1e-3 * abs(euler[0]))


def test_reference_converges_with_the_number_of_supports(single):
    """The reference's only truncation is the number of supports: the default 161 (96 m of
    supported rail) and 241 supports must agree within 0.1 % (point receptance, 20-2000 Hz);
    damping in pads and ballast makes distant supports irrelevant."""
    c = single["cfg"]
    f = FREQS[::6]
    a = reference_receptance(c.rail.section, c.track, f, 0.0, np.array([0.0]), n_supports=161)
    b = reference_receptance(c.rail.section, c.track, f, 0.0, np.array([0.0]), n_supports=241)
    assert np.max(np.abs(a / b - 1)) < 1e-3


def test_fe_converges_to_the_reference(single):
    """Oracle: the semi-analytical infinite rail. The default FE rail (order-4 spectral elements,
    8 node intervals per bay, 120 bays, driven in the middle) must match |receptance| within 1e-4
    below 900 Hz at mid-span and above a sleeper (measured 1.1e-6 and 3.6e-7 on 2026-12-19: both
    are near-exact solutions of the same Timoshenko rail on discrete supports) and put the pinned-pinned peak within 0.5 %; for
    the IIE element, coarser meshes (l_s/2, l_s/4) must be worse than l_s/8 (convergence)."""
    ref, fe = single["reference"], single["fe-timoshenko"]
    low = FREQS < 900
    for d in range(2):
        err = np.abs(np.abs(fe.point_m_per_N[d, low]) / np.abs(ref.point_m_per_N[d, low]) - 1)
        assert err.max() < 1e-4, (d, err.max())
    c = single["cfg"]
    r_ref = detect_resonances(ref, c.rail.section, c.track)
    r_fe = detect_resonances(fe, c.rail.section, c.track)
    assert abs(r_fe["pinned_pinned_peak_Hz"] / r_ref["pinned_pinned_peak_Hz"] - 1) < 5e-3
    assert fe.end_ratio < 0.05
    f_chk = FREQS[(FREQS > 400) & (FREQS < 900)][::4]
    errs = []
    iie = dataclasses.replace(c.rail, fe_element="iie")
    for epb in (2, 4, 8):
        r = track_receptance("fe-timoshenko", iie, c.track, c.vehicle, f_chk, elements_per_bay=epb)
        errs.append(np.max(np.abs(np.abs(r.point_m_per_N[0]) / np.abs(track_receptance(
            "reference", c.rail, c.track, c.vehicle, f_chk).point_m_per_N[0]) - 1)))
    assert errs[0] > errs[1] > errs[2], errs


def test_modal_rail_against_the_reference(single):
    """The modal rail (240 modes on 72 m at the 3 kHz cutoff, residual compliance at the drive
    point) is a different discretisation of the same track. Below 1 kHz and away from the
    pinned-pinned peak and anti-resonance (+-10 %) its error against the reference is truncation
    (measured 2026-12-19, with the static correction of issue 9: 0.20 % at 980 Hz with the 3 kHz
    cutoff, 0.012 % with 6 kHz; 2.6 % and 0.2 % before it): it must fall at least 5x when the
    cutoff doubles and stay below 0.5 % at the default; the pinned-pinned peak within 0.5 %.
    (Above the pinned-pinned frequency the modal error is not monotone in the cutoff: 1-2.5 %.)"""
    ref, mo = single["reference"], single["modal-timoshenko"]
    c = single["cfg"]
    f_pp = detect_resonances(ref, c.rail.section, c.track)["pinned_pinned_peak_Hz"]
    away = (np.abs(FREQS / f_pp - 1) > 0.10) & (FREQS < 1000.0)
    sub = away & (np.arange(len(FREQS)) % 3 == 0)
    c6 = dataclasses.replace(c, rail=dataclasses.replace(c.rail, cutoff_frequency_Hz=6000.0))
    mo6 = track_receptance("modal-timoshenko", c6.rail, c6.track, c6.vehicle, FREQS[sub])
    for d in range(2):
        e3 = np.abs(np.abs(mo.point_m_per_N[d, sub]) / np.abs(ref.point_m_per_N[d, sub]) - 1)
        e6 = np.abs(np.abs(mo6.point_m_per_N[d]) / np.abs(ref.point_m_per_N[d, sub]) - 1)
        assert e3.max() < 0.005, (d, e3.max())
        assert e6.max() < 0.2 * e3.max(), (d, e6.max(), e3.max())
    assert abs(detect_resonances(mo, c.rail.section, c.track)["pinned_pinned_peak_Hz"] / f_pp - 1) < 5e-3


def test_pinned_pinned_and_support_resonances_are_detected(single):
    """Closed form: first simply supported Timoshenko mode of one bay (1093 Hz here); the
    detected mid-span peak lies within 3 % of it (the supports are elastic, not pins) and above
    the sleeper the matching anti-resonance lies within 5 % of the peak. The lumped chain (one bay
    of rail on the pad, sleeper on ballast, ballast on subgrade) estimates the sleeper-on-ballast
    and rail-on-pad resonances; the detected peaks lie within 15 % of them."""
    c = single["cfg"]
    r = detect_resonances(single["reference"], c.rail.section, c.track)
    assert abs(r["pinned_pinned_peak_Hz"] / r["pinned_pinned_estimate_Hz"] - 1) < 0.03
    assert abs(r["pinned_pinned_antiresonance_Hz"] / r["pinned_pinned_peak_Hz"] - 1) < 0.05
    for name in ("sleeper_on_ballast", "rail_on_pad"):
        assert abs(r[f"{name}_peak_Hz"] / r[f"{name}_estimate_Hz"] - 1) < 0.15, (name, r)


def test_third_octave_bands_and_decay_rate_formula():
    """Base-10 third octaves: 1 kHz band 891.3-1122.0 Hz. EN 15461 on a synthetic transfer
    function decaying at exactly D dB/m, |A(x)|^2 = 10^(-D x / 10): the discrete 29-position sum
    must return D within 3 % (the grid's quadrature error), for D = 1, 3, 10 dB/m."""
    b = third_octave_bands(100.0, 5000.0)
    i = int(np.argmin(np.abs(b[:, 1] - 1000.0)))
    np.testing.assert_allclose(b[i], [891.25, 1000.0, 1122.02], rtol=1e-4)
    x = np.r_[0.0, EN15461_BAYS * 0.6]
    f = np.array([1000.0])
    for D in (1.0, 3.0, 10.0):
        A = 10 ** (-D * x / 20)[:, None] * np.ones((1, 1))
        tdr = decay_rate_dB_per_m(f, A, x, np.array([[900.0, 1000.0, 1100.0]]))[0]
        assert abs(tdr / D - 1) < 0.03, (D, tdr)


def test_fe_decay_rate_matches_the_reference(single):
    """Decay rates of the FE and reference transfer receptances agree within 5 % in the third
    octaves 100-800 Hz (where both are resolved on this frequency grid)."""
    ref, fe = single["reference"], single["fe-timoshenko"]
    bands = third_octave_bands(90.0, 900.0)
    a = decay_rate_dB_per_m(FREQS, ref.transfer_m_per_N, ref.transfer_x_m, bands)
    b = decay_rate_dB_per_m(FREQS, fe.transfer_m_per_N, fe.transfer_x_m, bands)
    ok = np.isfinite(a) & np.isfinite(b)
    assert ok.sum() >= 5
    assert np.max(np.abs(b[ok] / a[ok] - 1)) < 0.05, (a, b)


def test_double_beam_modal_converges_towards_fe_and_head_follows_foot():
    """Modal and FE double rails (continuous web) are two discretisations of one model. The FE
    double rail is mesh-converged (l_s/8 vs l_s/16 within 0.5 % below 900 Hz). With the static
    correction of the truncated modes (issue 9) the modal double rail agrees with it to 0.35 % at
    the default 3 kHz cutoff and 0.010 % at 8 kHz (measured 2026-12-19; before the correction 8 %
    and 2.5 %): the test requires < 1 % at 3 kHz and the error to fall at least 5x from 3 to 8
    kHz (convergence under mode refinement). A modal web of half the stiffness is 8.1 % off and
    fails. Below 1 kHz, far under the 5 kHz web cut-on, the foot moves with the
    head when driven at mid-span (|foot/head| within 5 %); driven above a sleeper the pad holds
    the foot and the web compresses (foot below head, but by less than 15 %)."""
    c = configs(rail="double", cutoff=3000.0)[0]
    f = np.array([50.0, 150.0, 300.0, 450.0, 700.0, 850.0])
    fe = track_receptance("fe-double-timoshenko", c.rail, c.track, c.vehicle, f, n_bays=80)
    fe16 = track_receptance("fe-double-timoshenko", c.rail, c.track, c.vehicle, f, n_bays=80, elements_per_bay=16)
    assert np.max(np.abs(np.abs(fe.point_m_per_N) / np.abs(fe16.point_m_per_N) - 1)) < 5e-3
    errs = []
    for cut in (3000.0, 8000.0):
        c2 = dataclasses.replace(c, rail=dataclasses.replace(c.rail, cutoff_frequency_Hz=cut))
        mo = track_receptance("modal-double-timoshenko", c2.rail, c2.track, c2.vehicle, f, n_bays=80)
        errs.append(np.max(np.abs(np.abs(mo.point_m_per_N) / np.abs(fe16.point_m_per_N) - 1)))
    assert errs[1] < 0.2 * errs[0] and errs[0] < 0.01, errs
    ratio = np.abs(fe.foot_point_m_per_N) / np.abs(fe.point_m_per_N)
    assert np.max(np.abs(ratio[0] - 1)) < 0.05
    assert np.all(ratio[1] < 1.0) and np.all(ratio[1] > 0.85)


def test_time_domain_impulse_reproduces_the_frequency_domain_receptance(taichi_cpu):
    """Cross-check of the time-domain engine: a unit impulse on the rail (initial modal
    velocities q_k' = Z_k(x0) * 1 N s) at a mid-span point 15 m ahead of the standing vehicle,
    integrated by the Taichi kernel, Fourier transformed (H = sum_n w(t_n) e^{-i w t_n} dt), must
    reproduce the frequency-domain receptance of the same linearised system (assembled M, C, K
    with the contact tangent) within 1 % at 100-1500 Hz away from the lightly damped
    pinned-pinned resonance (+-15 %: there the integrator's O(dt^2) period error shifts the sharp
    peak and its steep flanks; 1.2 % at 1200 Hz with dt = 25 us). Measured ~0.1 % elsewhere,
    falling 4x when dt halves."""
    from kernels import layout as LY
    from workbench.inputs.params import with_override
    from workbench.engine.runner import prepare, run_batch
    from workbench.model.system import assemble_linear
    cfg = configs(rail="single", kind="smooth", speed_kmh=0.0, duration=0.25, cutoff=2000.0, margin=25.0)[0]
    cfg = with_override(cfg, "run.observation_position_m", 15.0)
    cfg = with_override(cfg, "run.output_rate_Hz", 1e6)              # every step
    b = prepare([cfg])
    m = b.models[0]
    x0 = b.obs_x_m[0]
    phi0 = m.layers[0].norm * np.sin(np.arange(1, m.n_modes + 1) * np.pi * x0 / m.geom.length_m)
    b.arrays["rail"][0, LY.STATE_V, 0] += phi0
    r = run_batch(b, workers=1)
    t = np.arange(b.n_out) * b.decim * b.dt_s
    w = r.arrays["o_obs"][0, :, 0, 0, 0]
    w = w - w[0]                     # displacement from the static state (sample 0 is t = 0)
    f = np.arange(100.0, 1500.0, 25.0)
    H_td = np.array([np.sum(w * np.exp(-2j * np.pi * fk * t)) * b.decim * b.dt_s for fk in f])
    M, K, C = assemble_linear(m)
    free = m.free_mask()
    B = m.contact_vectors()
    Kt = K + (B.T * b.statics[0].contact_stiffness_N_per_m) @ B
    idx = np.nonzero(free)[0]
    F = np.zeros(m.n_dof)
    F[m.q_index(0)] = phi0
    H_fd = []
    for fk in f:
        om = 2 * np.pi * fk
        A = Kt[np.ix_(idx, idx)] + 1j * om * C[np.ix_(idx, idx)] - om * om * np.diag(M[idx])
        u = np.linalg.solve(A, F[idx])
        H_fd.append(F[idx] @ u)
    H_fd = np.array(H_fd)
    f_pp = 1093.0
    keep = np.abs(f / f_pp - 1) > 0.15
    err = np.abs(np.abs(H_td[keep]) / np.abs(H_fd[keep]) - 1)
    assert err.max() < 0.01, (f[keep][np.argmax(err)], err.max())


def test_log_spaced_grid_peak_refinement_and_band_means():
    """Oracles: (1) a single-degree-of-freedom receptance 1 / (f0^2 - f^2 + i 2 zeta f0 f) peaks at
    f0 sqrt(1 - 2 zeta^2); the parabolic refinement on a log-spaced grid of 120 points per decade
    (fitted in log f there) finds it within 0.1 % (measured 0.064 %) and at least 5x closer than the
    nearest grid point (the grid step at 1 kHz is 1.9 %; the linear-grid formula, which takes the
    first interval's width as the step, gives 0.14 %, measured);
    (2) the EN 15461 band mean weighs each frequency by its share of the axis, so a transfer
    function linear in f gives the same decay rate on a linear and a log-spaced grid (1e-3);
    (3) the grid settings are refused with the field named (points per decade below 4)."""
    from workbench.errors import RailbenchInputError
    from workbench.analysis.receptance import check_grid, frequency_grid, is_linear_grid, local_extremum
    f0, zeta = 1064.3, 0.02
    f_log = frequency_grid(20.0, 3000.0, 0.0, 120)
    assert not is_linear_grid(f_log) and is_linear_grid(frequency_grid(20.0, 3000.0, 5.0))
    assert len(f_log) == math.ceil(120 * math.log10(3000.0 / 20.0)) + 1
    mag = 1.0 / np.abs(f0**2 - f_log**2 + 2j * zeta * f0 * f_log)
    peak = f0 * math.sqrt(1 - 2 * zeta**2)
    err = abs(local_extremum(f_log, mag, 800.0, 1300.0) / peak - 1)
    sel = (f_log > 800.0) & (f_log < 1300.0)
    grid_err = abs(f_log[sel][np.argmax(mag[sel])] / peak - 1)
    assert err < 1e-3 and err < grid_err / 5, (err, grid_err)
    x = np.array([0.0, 0.6, 1.2, 2.4])
    bands = third_octave_bands(200.0, 2000.0)
    rates = []
    for f in (frequency_grid(150.0, 2500.0, 0.5), frequency_grid(150.0, 2500.0, 0.0, 2000)):
        transfer = np.array([(1.0 + f / 1000.0) * math.exp(-0.1 * xi) for xi in x])
        rates.append(decay_rate_dB_per_m(f, transfer, x, bands))
    np.testing.assert_allclose(rates[1], rates[0], rtol=1e-3)
    with pytest.raises(RailbenchInputError) as exc:
        check_grid(20.0, 3000.0, 5.0, 60, ("fmin", "fmax", "df", "bays", "receptance.points_per_decade"), 2)
    assert exc.value.field == "receptance.points_per_decade"


@pytest.mark.parametrize("rail,extra,layers", [("single", "", 3), ("single", "", 1), ("double", "", 3),
                                               ("double", DISCRETE, 3), ("double", DISCRETE, 1)])
def test_modal_woodbury_solve_equals_the_dense_solve(rail, extra, layers, monkeypatch):
    """Oracle: the whole assembled modal system solved densely (LAPACK zgesv, ``dense=True``) - the
    default path splits it into a sparse block-diagonal part and the sleeper-point terms of rank
    N_s (pads) or 2 N_s (pads and a discrete web) and applies the Woodbury identity with the
    sleeper rows in the DST-II basis (``sine``; it must be the path that ran); ``blocks`` does the
    same in the physical sleeper basis and ``lu`` solves all of A0 by one sparse LU. They are the
    same linear algebra, so they agree to round-off: within 1e-9 of each receptance's largest
    value, at frequencies through the support resonances and around pinned-pinned, with the
    supports' three layers or the sleepers held fixed. The sine path's fall-back is exercised by
    allowing no sine column per block (it must then report ``blocks`` and give the same answer)."""
    from workbench.analysis import receptance
    from workbench.inputs.params import with_override
    c = configs(rail=rail, cutoff=3000.0, extra=extra)[0]
    c = with_override(c, "track.support_layers", layers)
    f = np.array([30.0, 95.0, 240.0, 480.0, 900.0, 1020.0, 1060.0, 1100.0, 1500.0, 2500.0])
    model = "modal-timoshenko" if rail == "single" else "modal-double-timoshenko"
    b = track_receptance(model, c.rail, c.track, c.vehicle, f, n_bays=60, dense=True)
    runs = {m: track_receptance(model, c.rail, c.track, c.vehicle, f, n_bays=60, modal_method=m)
            for m in receptance.MODAL_METHODS}
    monkeypatch.setattr(receptance, "SINE_MAX_COLUMNS", 0)
    runs["fall-back"] = track_receptance(model, c.rail, c.track, c.vehicle, f, n_bays=60)
    assert {k: r.solver for k, r in runs.items()} == {"sine": "sine", "blocks": "blocks", "lu": "lu",
                                                      "fall-back": "blocks"}
    for r in runs.values():
        for x, y in ((r.point_m_per_N, b.point_m_per_N), (r.transfer_m_per_N, b.transfer_m_per_N),
                     (r.foot_point_m_per_N, b.foot_point_m_per_N)):
            if y is not None:
                assert np.max(np.abs(x - y)) <= 1e-9 * np.max(np.abs(y))


def test_sleeper_sine_basis_is_orthonormal_and_carries_every_mode_as_one_column():
    """Oracle: the DST-II orthogonality sum_i sin((c+1) pi (i+1/2)/N) sin((c'+1) pi (i+1/2)/N) =
    N/2 delta (N for c = N-1), and the aliasing identity of sleepers at bay centres (x_i = (i+1/2)
    l_s, L = N l_s): sin(k pi x_i / L) = +-sin(c' pi x_i / L) with c' = k mod 2N folded into 1..N
    (workbench.model.rail_residual) - so a mode's sleeper values have exactly one non-zero
    coefficient in the basis, which is what the sine path of modal_solver relies on."""
    from workbench.analysis.receptance import sleeper_sine_basis
    for ns in (7, 60):
        Q = sleeper_sine_basis(ns)
        np.testing.assert_allclose(Q.T @ Q, np.eye(ns), atol=1e-13)
        x = (np.arange(ns) + 0.5) / ns                     # x / L at the sleepers
        for k in (1, ns - 1, ns, ns + 1, 2 * ns - 1, 3 * ns + 2, 5 * ns):
            coef = np.sin(k * math.pi * x) @ Q
            big = np.abs(coef) > 1e-12 * max(np.abs(coef).max(), 1e-300)
            assert big.sum() <= 1                          # k = 2N n: zero at every sleeper
            if k % (2 * ns):
                c = min(k % (2 * ns), 2 * ns - k % (2 * ns)) - 1
                assert big[c]


@pytest.mark.parametrize("model,extra", [("fe-timoshenko", ""), ("fe-double-timoshenko", ""),
                                         ("fe-double-timoshenko", DISCRETE), ("fe-euler", "")])
def test_fe_condensed_and_ordered_solves_equal_the_pivoted_solve(model, extra, monkeypatch):
    """Oracle: SuperLU's default factorisation (COLAMD order, partial pivoting; ``dense=True``).
    The default path eliminates the spectral elements' interior nodes element by element (exact
    dynamic condensation) and solves the element ends and supports by a banded LU; ``ordered``
    factorises the whole system in track order without pivoting. Both check every solve's
    residual. The same linear system, so the receptances agree to round-off (1e-9 of the largest
    value) through the support resonances and pinned-pinned. With the residual check made
    impossible to pass (``residual_tol = -1``) every point falls back to the pivoted
    factorisation and still gives the same answer - the fall-back path is exercised, not
    assumed. Elements without interior nodes (Hermite, ``fe-euler``) cannot be condensed: the
    default must then say it ran ``ordered``, as must a track whose reduced system is wider than
    the banded solve takes (MAX_BAND)."""
    from workbench.analysis.receptance import fe_solver
    from workbench.model.fe_rail import assemble_fe_track
    rail = "double" if "double" in model else "single"
    c = configs(rail=rail, cutoff=3000.0, extra=extra)[0]
    f = np.array([30.0, 95.0, 240.0, 480.0, 900.0, 1020.0, 1060.0, 1100.0, 1500.0, 2500.0])
    a = track_receptance(model, c.rail, c.track, c.vehicle, f, n_bays=40, elements_per_bay=8)
    b = track_receptance(model, c.rail, c.track, c.vehicle, f, n_bays=40, elements_per_bay=8, dense=True)
    default = "ordered" if model == "fe-euler" else "condensed"
    assert (a.solver, b.solver) == (default, "pivoted")
    for x, y in ((a.point_m_per_N, b.point_m_per_N), (a.transfer_m_per_N, b.transfer_m_per_N),
                 (a.foot_point_m_per_N, b.foot_point_m_per_N)):
        if y is not None:
            assert np.max(np.abs(x - y)) <= 1e-9 * np.max(np.abs(y))
    fe = assemble_fe_track(model, c.rail, c.track, 40, 8)
    ls = c.track.sleeper_spacing_m
    F = np.column_stack([fe.load_vector(0, 20 * ls), fe.load_vector(0, 20.5 * ls)]).astype(complex)
    ref = fe_solver(fe, F, "pivoted")
    runs = {m: (fe_solver(fe, F, m), fe_solver(fe, F, m, residual_tol=-1.0)) for m in ("condensed", "ordered")}
    for w in 2 * np.pi * f:
        u0 = ref(w)
        for pair in runs.values():
            for s in pair:
                assert np.max(np.abs(s(w) - u0)) <= 1e-9 * np.max(np.abs(u0))
    nf = len(f)
    counts = {m: [vars(s.stats) for s in pair] for m, pair in runs.items()}
    accepted = "unpivoted" if default == "ordered" else "condensed"
    none = {"condensed": 0, "unpivoted": 0, "pivoted": 0}
    assert counts["condensed"] == [none | {accepted: nf}, none | {"pivoted": nf}]
    assert counts["ordered"] == [none | {"unpivoted": nf}, none | {"pivoted": nf}]
    from workbench.analysis import receptance
    monkeypatch.setattr(receptance, "MAX_BAND", 0)
    assert fe_solver(fe, F).method == "ordered"


@pytest.mark.parametrize("layers", [1, 2, 3])
def test_reduced_support_solve_equals_the_whole_support_system(layers):
    """Oracle: the 3N x 3N linear system of the rail, sleeper and ballast displacements at N
    supports (``support_point_forces_full``, the reference's solve before the reduction). The
    default eliminates sleepers and ballast first (P = K_s w, K_s diagonal in the DCT-II basis of
    the free-end ballast-shear chain, T = Q diag(lam) Q^T - checked here too) and solves N x N:
    the same linear algebra, so the pad forces agree to round-off (1e-11 of the largest), for
    both time conventions (e^{+iwt} of the beams, e^{-iwt} of the SAFE rail), one to three
    support layers, below, at and above the support resonances."""
    from workbench.analysis.receptance import (_chain_basis, support_point_forces, support_point_forces_full,
                                               support_positions_m)
    from workbench.inputs.params import with_override
    c = configs(rail="single", cutoff=3000.0)[0]
    tr = with_override(c, "track.support_layers", layers).track
    n = 41
    Q, lam = _chain_basis(n)
    T = 2 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1)
    T[0, 0] = T[-1, -1] = 1.0
    np.testing.assert_allclose(Q @ np.diag(lam) @ Q.T, T, atol=1e-12)
    xs = support_positions_m(tr, n)
    for sign in (1.0, -1.0):
        for f in (30.0, 95.0, 250.0, 480.0, 1060.0, 2800.0):
            w = 2 * math.pi * f
            G = timoshenko_green(c.rail.section, w, xs[:, None] - xs[None, :])
            g = timoshenko_green(c.rail.section, w, xs - 0.1)
            a = support_point_forces(G, g, tr, w, sign)
            b = support_point_forces_full(G, g, tr, w, sign)
            assert np.max(np.abs(a - b)) <= 1e-11 * np.max(np.abs(b))
