"""Wheel polygons in the coupled run: passing frequency and the two application methods."""

import dataclasses
import math

import numpy as np
import pytest

from helpers import configs
from workbench.engine.runner import prepare, run_batch

R = 0.43
V_KMH = 300.0


def polygon_batch(method: str, amplitude_m: float = 2e-5):
    """Orders 3, 10 and 19 on every wheel (documented amplitude 20 um, well below contact loss),
    300 km/h, R = 0.43 m, single Timoshenko rail, smooth rail, 0.3 s."""
    base = configs(rail="single", kind="smooth", speed_kmh=V_KMH, duration=0.3, rate=5000.0, cutoff=1500.0)[0]
    out = []
    for n in (3, 10, 19):
        c = dataclasses.replace(base, label=f"n{n}", excitation=dataclasses.replace(
            base.excitation, wheel=dataclasses.replace(base.excitation.wheel, kind="polygon", orders=(n,),
                                                    amplitudes_m=(amplitude_m,), method=method)))
        out.append(c)
    return out


@pytest.fixture(scope="module")
def runs(taichi_cpu):
    res = {}
    for method in ("equivalent", "radius"):
        b = prepare(polygon_batch(method))
        res[method] = (b, run_batch(b, workers=1).arrays["o_force"])
    return res


def test_force_peaks_at_the_polygon_passing_frequency(runs):
    """Oracle: a wheel of radius R with an order-n polygon rolling at v excites at f = n v / (2 pi R):
    92.5, 308.4 and 586.0 Hz for n = 3, 10, 19 at 300 km/h, R = 0.43 m (reference data section 6;
    the paper prints 92.7 Hz for order 3).
    The leading wheel's force spectrum (Hann window, last 0.25 s) must peak there within one bin."""
    b, F = runs["equivalent"]
    fs = 1.0 / (b.decim * b.dt_s)
    v = V_KMH / 3.6
    for i, n in enumerate((3, 10, 19)):
        x = F[i, -int(0.25 * fs):, 0]
        x = (x - x.mean()) * np.hanning(len(x))
        spec = np.abs(np.fft.rfft(x))
        freqs = np.fft.rfftfreq(len(x), 1 / fs)
        f_peak = freqs[np.argmax(spec[1:]) + 1]
        f_n = n * v / (2 * math.pi * R)
        assert abs(f_peak - f_n) <= freqs[1], (n, f_peak, f_n)


def test_equivalent_and_radius_methods_agree_at_small_amplitude(runs):
    """For A = 20 um the two methods' wheel tables differ by 2 A^2 / R = 2e-9 m (see
    test_irregularity); the force histories must agree within 0.1 % of their dynamic range."""
    _, Fe = runs["equivalent"]
    _, Fr = runs["radius"]
    for i in range(3):
        rng = Fe[i, :, 0].max() - Fe[i, :, 0].min()
        assert rng > 1e3                                       # the polygon is felt (> 1 kN)
        assert np.max(np.abs(Fe[i] - Fr[i])) < 1e-3 * rng
