"""Excitation geometry: random samples against their spectra, measured-profile import, local
defects, wheel flats and polygons."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import welch

from workbench.errors import RailbenchInputError
from workbench.inputs.excitation import wheel_tables
from workbench.inputs.irregularity import (cosine_defect, dipped_joint, flat_deviation, level_dB_to_amplitude_m,
                                    measured_profile, polygon_deviation, random_profile, read_profile_csv,
                                    rolled_distance_to_angle)
from workbench.inputs.params import WheelExcitationParams
from workbench.inputs.spectra import band_rms_m, spectrum

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("name,band", [("china-tbt3352", (2.0, 200.0)), ("german-low", (1.0, 80.0))])
@pytest.mark.parametrize("method", ["harmonic", "ifft"])
def test_random_sample_matches_its_spectrum(name, band, method):
    """Oracle: the target PSD. A 20 km seeded sample's Welch PSD (Hann, 2048-m segments), integrated
    over every whole octave inside the wavelength band, must match the target's integral within
    +-1.5 dB, and the sample RMS must match sqrt(int S df) within 3 %."""
    sp = spectrum(name)
    lo, hi = band
    dx = lo / 8
    s = np.arange(0.0, 20000.0, dx)
    z = random_profile(sp, s, lo, hi, seed=11, method=method)
    f, P = welch(z, fs=1 / dx, window="hann", nperseg=int(2048 / dx))
    edges = (1 / hi) * 2.0 ** np.arange(0, 20)
    edges = edges[edges <= 1 / lo]
    for f1, f2 in zip(edges[:-1], edges[1:]):
        m = (f >= f1) & (f < f2)
        ff = np.geomspace(f1, f2, 2001)
        target = np.trapezoid(sp.s_f(ff), ff)
        got = np.trapezoid(P[m], f[m]) * (f2 - f1) / (f[m][-1] - f[m][0])
        assert abs(10 * math.log10(got / target)) < 1.5, (f1, f2, 10 * math.log10(got / target))
    assert abs(np.std(z) / band_rms_m(sp, lo, hi) - 1) < 0.03


@pytest.mark.parametrize("n", [16, 1000, 50_001])
def test_blocked_harmonic_sum_equals_term_by_term(n):
    """Oracle: the term-by-term sum sum_k a_k cos(2 pi f_k x + phi_k) (harmonic_sum_direct). The
    blocked complex product (cos(A + B) = Re e^{iA} e^{iB}, exact identity) must equal it within
    1e-12 of sum |a_k| on uniform grids of several lengths (n not a multiple of the block), with
    the seed study's band (0.05-50 m) and a grid starting away from zero; a non-uniform grid
    takes the direct path and is equal to it bit for bit."""
    from workbench.inputs.irregularity import harmonic_sum, harmonic_sum_direct
    rng = np.random.default_rng(5)
    f = np.geomspace(1 / 50.0, 1 / 0.05, 400)
    a = rng.uniform(0.1, 1.0, f.size) * 1e-3
    ph = rng.uniform(0, 2 * math.pi, f.size)
    x = 37.5 + np.arange(n) * 8.3e-4
    ref = harmonic_sum_direct(x, f, a, ph)
    assert np.max(np.abs(harmonic_sum(x, f, a, ph) - ref)) < 1e-12 * a.sum()
    xn = np.sort(rng.uniform(0.0, 5.0, n))
    np.testing.assert_array_equal(harmonic_sum(xn, f, a, ph), harmonic_sum_direct(xn, f, a, ph))


def test_random_sample_is_seeded():
    sp = spectrum("china-tbt3352")
    s = np.arange(0.0, 500.0, 0.25)
    a = random_profile(sp, s, 2.0, 200.0, seed=3)
    np.testing.assert_array_equal(a, random_profile(sp, s, 2.0, 200.0, seed=3))
    assert np.max(np.abs(a - random_profile(sp, s, 2.0, 200.0, seed=4))) > 1e-4


def test_bundled_synthetic_profile_is_what_it_says():
    """The shipped 'measured' sample is documented as synthetic (China spectrum, 2-120 m, seed 7):
    regenerating it with the library reproduces the file to its printed precision (1e-6 mm)."""
    sys.path.insert(0, str(REPO / "data" / "irregularity"))
    from generate_synthetic import profile
    x, z = read_profile_csv(REPO / "data/irregularity/synthetic_china_tbt3352_seed7.csv")
    x2, z2 = profile()
    np.testing.assert_allclose(x, x2, atol=1e-9)
    np.testing.assert_allclose(z, z2, atol=1e-9 + 0.6e-9)


def _csv(tmp_path, text, name="p.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_measured_profile_resample_detrend_and_band_pass(tmp_path):
    """Oracle: a known profile, 0.5 mm at 5 m wavelength + 0.1 mm at 0.5 m + a 1 mm/100 m trend,
    written in mm on a 0.05 m grid: resampling reproduces it within the linear-interpolation
    bound A (pi h / lambda)^2 / 2 of its shortest wave, detrending removes the trend, and a 1-20 m
    band-pass keeps only the 5 m wave (within 2 % of its amplitude)."""
    x = np.arange(0.0, 200.0, 0.05)
    z = 0.5 * np.sin(2 * math.pi * x / 5) + 0.1 * np.sin(2 * math.pi * x / 0.5) + 0.01 * x
    p = _csv(tmp_path, "position [m], irregularity [mm]\n" + "\n".join(f"{a:.3f}, {b:.9f}" for a, b in zip(x, z)))
    s = np.arange(-20.0, 150.0, 0.01)
    raw = measured_profile(p, s, offset_m=-30.0)
    ref = (0.5 * np.sin(2 * math.pi * (s + 30) / 5) + 0.1 * np.sin(2 * math.pi * (s + 30) / 0.5) + 0.01 * (s + 30)) * 1e-3
    bound = 0.1e-3 * (math.pi * 0.05 / 0.5) ** 2 / 2 + 0.5e-3 * (math.pi * 0.05 / 5) ** 2 / 2
    assert np.max(np.abs(raw - ref)) < 1.01 * bound
    det = measured_profile(p, s, offset_m=-30.0, detrend=True)
    assert abs(np.polyfit(s, det, 1)[0]) < 1e-7
    bp = measured_profile(p, s, offset_m=-30.0, detrend=True, min_wavelength_m=1.0, max_wavelength_m=20.0)
    wave = 0.5e-3 * np.sin(2 * math.pi * (s + 30) / 5)
    mid = slice(len(s) // 5, -len(s) // 5)
    assert np.max(np.abs(bp[mid] - wave[mid])) < 0.02 * 0.5e-3


BAD_FILES = [
    ("non-monotonic", "position [m], irregularity [mm]\n0, 0\n1, 0\n0.5, 0\n", "p.csv:4", "non-monotonic"),
    ("duplicate", "position [m], irregularity [mm]\n0, 0\n1, 0\n1, 0.1\n", "p.csv:4", "duplicate"),
    ("nan", "position [m], irregularity [mm]\n0, 0\n1, nan\n", "p.csv:3", "NaN"),
    ("missing column", "position [m], irregularity [mm]\n0, 0\n1\n", "p.csv:3", "missing column"),
    ("unknown unit", "position [m], irregularity [inch]\n0, 0\n1, 0\n", "p.csv:1", "unknown value unit"),
    ("no unit", "position, irregularity\n0, 0\n1, 0\n", "p.csv:1", "unit in brackets"),
    ("too deep", "position [m], irregularity [mm]\n0, 0\n1, 1e6\n", "p.csv:3", "|value| <= 50 mm"),
]


@pytest.mark.parametrize("name,text,where,what", BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_profile_files_name_the_line_and_the_problem(tmp_path, name, text, where, what):
    p = _csv(tmp_path, text)
    with pytest.raises(RailbenchInputError) as exc:
        measured_profile(p, np.arange(0.0, 0.5, 0.1), offset_m=0.0)
    assert where in str(exc.value) and what in str(exc.value)


def test_a_measured_wheel_deviation_beyond_the_ceiling_is_refused(tmp_path):
    """Oracle: the analytic wheel inputs' ceiling (polygon amplitude, flat depth <= 0.01 m): a
    measured wheel whose radius deviation is 500 mm (more than the 430 mm radius) used to give a
    table of zeros and the smooth wheel's forces; it is refused naming the line and the limit."""
    from workbench.inputs.irregularity import measured_wheel_deviation
    p = _csv(tmp_path, "angle [deg], radius_deviation [mm]\n0, 0\n10, 500\n20, 0\n")
    with pytest.raises(RailbenchInputError) as exc:
        measured_wheel_deviation(p, np.linspace(0.0, 1.0, 5))
    assert "p.csv:3" in str(exc.value) and "|value| <= 10 mm" in str(exc.value) and "500 mm" in str(exc.value)


def test_profile_too_short_for_the_run(tmp_path):
    p = _csv(tmp_path, "position [m], irregularity [mm]\n0, 0\n10, 0\n")
    with pytest.raises(RailbenchInputError, match="too short for the run"):
        measured_profile(p, np.arange(-25.0, 40.0, 0.1), offset_m=-30.0)


def test_local_defect_geometry():
    """Dip / bump: depth d at the centre, zero value and zero slope at both ends (C^1), zero
    outside. Dipped joint: the running surface descends at alpha/2 towards the joint and rises at
    alpha/2 after it (eta positive downward), depth alpha l / 2 at the joint."""
    s = np.linspace(0.0, 3.0, 30001)
    ds = s[1] - s[0]
    dip = cosine_defect(s, 1.0, 1.0, 2e-3)
    assert dip[np.argmin(np.abs(s - 1.5))] == pytest.approx(2e-3)
    assert np.all(dip[(s < 1.0) | (s > 2.0)] == 0.0)
    slope = np.gradient(dip, ds)
    assert abs(slope[np.argmin(np.abs(s - 1.0))]) < 1e-5 and abs(slope[np.argmin(np.abs(s - 2.0))]) < 1e-5
    np.testing.assert_allclose(cosine_defect(s, 1.0, 1.0, -2e-3), -dip)
    j = dipped_joint(s, 1.5, 10.0, 0.5)
    assert j[np.argmin(np.abs(s - 1.5))] == pytest.approx(0.5 * 10e-3 * 0.5)
    sl = np.gradient(j, ds)
    assert sl[np.argmin(np.abs(s - 1.25))] == pytest.approx(5e-3, rel=1e-6)
    assert sl[np.argmin(np.abs(s - 1.75))] == pytest.approx(-5e-3, rel=1e-6)
    assert np.all(j[np.abs(s - 1.5) > 0.5] == 0.0)


def test_wheel_flat_geometry():
    """New flat: a chord of length l on radius R, depth = sagitta R - sqrt(R^2 - l^2/4)
    (0.72736 mm for l = 50 mm, R = 0.43 m), zero at the chord ends, and the deficit follows
    R - (R - d)/cos(phi). Rounded (haversine) flat: depth l^2 / (16 R) = 0.3634 mm, smooth ends.
    Both repeat once per revolution in the wheel table (period 2 pi R of rolled distance)."""
    R, l = 0.43, 0.05
    d = R - math.sqrt(R * R - l * l / 4)
    assert d == pytest.approx(7.2736e-4, rel=1e-4)
    phi0 = math.asin(l / 2 / R)
    assert flat_deviation(np.array([0.0]), R, l, 0.0, "new")[0] == pytest.approx(d)
    assert flat_deviation(np.array([phi0 * (1 - 1e-9)]), R, l, 0.0, "new")[0] == pytest.approx(0.0, abs=1e-11)
    assert flat_deviation(np.array([phi0 * 1.01]), R, l, 0.0, "new")[0] == 0.0
    ph = 0.5 * phi0
    assert flat_deviation(np.array([ph]), R, l, 0.0, "new")[0] == pytest.approx(R - (R - d) / math.cos(ph))
    assert flat_deviation(np.array([0.0]), R, l, 0.0, "rounded")[0] == pytest.approx(l * l / (16 * R))
    w = WheelExcitationParams(kind="flat", wheels=(2,), flat_length_m=l, flat_shape="rounded")
    tab, ds = wheel_tables(w, R, 4097)
    assert ds * 4096 == pytest.approx(2 * math.pi * R)
    assert np.all(tab[[0, 2, 3]] == 0.0) and tab[1, 0] == pytest.approx(l * l / (16 * R))
    assert tab[1, -1] == tab[1, 0]


def test_polygon_levels_and_the_two_application_methods():
    """Oracles: roughness level L = 10 log10(r_rms^2 / (1 um)^2) with r_rms = A / sqrt(2)
    (so 20 dB -> A = 14.14 um); the polygon dr = sum A_n sin(n beta + beta0_n). The equivalent-
    irregularity method (beta = s/R) and the rolling-radius method (ds = r(beta) dbeta) differ by
    the radius method's phase drift, beta - s/R = (1/R) int_0^beta dr dbeta' = A (1 - cos n beta)/(n R)
    to first order, so their tables differ by at most n A * 2A/(n R) = 2 A^2 / R whatever the
    order: 1e-4 of A for A = 10 um (they agree), 0.5 % of A for a 1 mm polygon. Checked within 1 %
    of that first-order value."""
    assert level_dB_to_amplitude_m(np.array([20.0]))[0] == pytest.approx(math.sqrt(2) * 1e-5)
    assert polygon_deviation(np.array([math.pi / 6]), (3,), (1e-4,), (0.0,))[0] == pytest.approx(1e-4)
    R = 0.43
    for A in (1e-5, 1e-3):
        for n in (3, 19):
            w_eq = WheelExcitationParams(kind="polygon", orders=(n,), amplitudes_m=(A,), method="equivalent")
            w_r = WheelExcitationParams(kind="polygon", orders=(n,), amplitudes_m=(A,), method="radius")
            t_eq, ds_eq = wheel_tables(w_eq, R, 8193)
            t_r, ds_r = wheel_tables(w_r, R, 8193)
            assert ds_r == pytest.approx(ds_eq, rel=1e-9)        # zero-mean polygon: same rolled circumference
            diff = np.max(np.abs(t_eq - t_r))
            assert diff == pytest.approx(2 * A * A / R, rel=0.01), (A, n, diff)
    beta, ds = rolled_distance_to_angle(lambda b: np.zeros_like(b), R, "radius", 101)
    np.testing.assert_allclose(beta, np.arange(101) * ds / R)


def test_each_wheel_can_have_its_own_polygon_and_phase():
    """[excitation.wheel] on wheels 1 and 2 (wheel 2 rotated by pi/2) and [excitation.wheel_4] with
    its own orders: each table row is that wheel's own deviation; wheel 3 stays round."""
    from workbench.inputs.params import ExcitationParams
    common = WheelExcitationParams(kind="polygon", orders=(3,), amplitudes_m=(1e-4,), wheels=(1, 2),
                                   wheel_phase_rad=(0.0, math.pi / 2, 0.0, 0.0))
    own = WheelExcitationParams(kind="polygon", orders=(10, 20), amplitudes_m=(2e-5, 1e-5))
    tab, ds = wheel_tables(ExcitationParams(wheel=common, wheel_4=own), 0.43, 1025)
    beta = np.arange(1025) * ds / 0.43
    np.testing.assert_allclose(tab[0], 1e-4 * np.sin(3 * beta), atol=1e-15)
    np.testing.assert_allclose(tab[1], 1e-4 * np.sin(3 * (beta + math.pi / 2)), atol=1e-15)
    assert np.all(tab[2] == 0.0)
    np.testing.assert_allclose(tab[3], 2e-5 * np.sin(10 * beta) + 1e-5 * np.sin(20 * beta), atol=1e-15)


def test_variants_with_the_same_random_excitation_share_one_sample_and_equal_their_own():
    """Oracle: each variant's excitation tables built on its own. build_tables samples an
    excitation once for all variants that share it on the same grid (a fit's members: one random
    profile of 2 000 components each), and the copies must be bit-identical to sampling each
    variant alone; a different seed must still give its own profile."""
    from helpers import configs
    from workbench.inputs.excitation import build_tables
    from workbench.inputs.params import with_override
    c = with_override(configs(rail="single", kind="random", duration=0.05)[0], "excitation.seed", 7)
    other = with_override(c, "excitation.seed", 8)
    stiff = with_override(c, "track.pad_stiffness_N_per_m", 3e8)     # same excitation, another track
    vs = [c, stiff, other, c]
    lead = np.array([5.0, 5.0, 5.0, 5.0])
    t = build_tables(vs, lead, -2.0, 10.0)
    for v, cfg in enumerate(vs):
        alone = build_tables([cfg], lead[:1], -2.0, 10.0)
        np.testing.assert_array_equal(t.rail_m[v], alone.rail_m[0])
    assert np.ptp(t.rail_m[0]) > 1e-5                               # a real random profile
    assert np.array_equal(t.rail_m[0], t.rail_m[1]) and not np.array_equal(t.rail_m[0], t.rail_m[2])
