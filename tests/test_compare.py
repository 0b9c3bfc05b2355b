"""Comparison functions against signals with known answers, and the compare command."""

import math

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from helpers import config_text
from workbench.cli import app
from workbench.analysis.compare import amplitude_spectrum, attenuation_time_s, band_level_dB, band_rms, psd


def test_amplitude_spectrum_and_band_rms_of_a_sine():
    """Oracles: a sinusoid of amplitude A peaks at A in the Hann-corrected amplitude spectrum
    (within the window's scalloping, < 1 % on a bin centre) and has RMS A / sqrt(2) in any band
    holding it; the PSD integrated over all frequencies is the variance (Parseval)."""
    fs, T, f0, A = 5000.0, 2.0, 312.5, 3.0
    t = np.arange(0, T, 1 / fs)
    x = A * np.sin(2 * math.pi * f0 * t) + 0.2 * np.sin(2 * math.pi * 50 * t)
    f, amp = amplitude_spectrum(x, fs)
    i = int(np.argmin(np.abs(f - f0)))
    assert abs(amp[i] / A - 1) < 0.01
    fp, p = psd(x, fs, segment_s=0.5)
    assert abs(band_rms(fp, p, 200.0, 1000.0) / (A / math.sqrt(2)) - 1) < 0.02
    assert abs(band_rms(fp, p, 0.0, fs / 2) ** 2 / np.var(x) - 1) < 0.02
    assert band_level_dB(10.0, 1.0) == pytest.approx(20.0)


def test_attenuation_time_of_a_decaying_transient():
    """Oracle: F = F0 + A e^{-(t - t0)/tau} cos(w (t - t0)) for t >= t0: the deviation falls below
    10 % of its first peak after tau ln 10 (the envelope), to within one oscillation period."""
    fs, F0, A, tau, f = 20000.0, 54e3, 30e3, 0.02, 300.0
    t = np.arange(0, 0.5, 1 / fs)
    t0 = 0.05
    F = np.where(t >= t0, F0 + A * np.exp(-(t - t0) / tau) * np.cos(2 * math.pi * f * (t - t0)), F0)
    T = attenuation_time_s(t, F, F0)
    assert abs(T - tau * math.log(10)) < 1 / f


def test_attenuation_time_ignores_the_next_wheel():
    """Oracle: two identical decaying transients 0.2 s apart (the next wheelset over the same
    dip, felt through the rail) with a 0.2 s window: the first transient's tau ln 10 again;
    without the window the second transient keeps the force from settling until it decays."""
    fs, F0, A, tau, f = 20000.0, 54e3, 30e3, 0.02, 300.0
    t = np.arange(0, 0.5, 1 / fs)
    F = np.full_like(t, F0)
    for t0, a in ((0.05, A), (0.25, 0.5 * A)):
        F += np.where(t >= t0, a * np.exp(-(t - t0) / tau) * np.cos(2 * math.pi * f * (t - t0)), 0.0)
    assert abs(attenuation_time_s(t, F, F0, window_s=0.2) - tau * math.log(10)) < 1 / f
    assert attenuation_time_s(t, F, F0) > 0.2


def test_peak_accelerations_in_g():
    """Oracle: a sinusoidal acceleration of amplitude A m/s^2 peaks at A / g0 with the standard
    gravity g0 = 9.80665 m/s^2 (ISO 80000-3); the wheelset reading is NaN when no wheelset signal is
    given, and the frame and wheelset readings are taken from their own signals."""
    from workbench.analysis.compare import time_metrics
    t = np.linspace(0.0, 0.1, 2001)
    frame = 0.5 * np.sin(2 * math.pi * 100.0 * t)
    wheelset = 19.6133 * np.sin(2 * math.pi * 250.0 * t)     # crests on samples (every 20th)
    F = np.full_like(t, 1e5)
    m = time_metrics(t, F, np.zeros_like(t), frame, 1e5, wheelset_acc_m_per_s2=wheelset)
    assert m["peak_frame_acceleration_g"] == pytest.approx(0.5 / 9.80665, rel=1e-4)
    assert m["peak_wheelset_acceleration_g"] == pytest.approx(2.0, rel=1e-9)
    assert math.isnan(time_metrics(t, F, np.zeros_like(t), frame, 1e5)["peak_wheelset_acceleration_g"])


def test_time_metrics_leave_out_what_comes_before_the_excitation():
    """Oracle: the definitions (docs: a metric is the response to the excitation). A 40 Hz
    start-up wobble of 20 um and 2 kN that dies out before a decaying transient at t0 = 0.05 s
    (5 um, 30 kN, tau = 20 ms): with start_s = onset_s = t0 the peak wheelset displacement is the
    transient's 5 um (not the wobble's 20), and the attenuation time is tau ln 10 even though the
    wobble exceeds 2 % of the peak long before t0 (the threshold onset starts the window at the
    wobble, and a next-wheel window of 0.03 s then ends before the transient settles: NaN)."""
    from workbench.analysis.compare import time_metrics
    fs, F0, tau, f = 20000.0, 54e3, 0.02, 300.0
    t = np.arange(0, 0.3, 1 / fs)
    t0 = 0.05
    after = t >= t0
    wobble = np.where(t < 0.045, np.sin(2 * math.pi * 40.0 * t), 0.0)
    decay = np.where(after, np.exp(-(t - t0) / tau) * np.cos(2 * math.pi * f * (t - t0)), 0.0)
    F = F0 + 2e3 * wobble + 30e3 * decay
    z = 20e-6 * wobble + 5e-6 * decay
    zero = np.zeros_like(t)
    m = time_metrics(t, F, z, zero, F0, window_s=0.06, start_s=t0, onset_s=t0)
    assert m["peak_wheelset_displacement_m"] == pytest.approx(5e-6, rel=1e-3)
    assert abs(m["force_attenuation_time_s"] - tau * math.log(10)) < 1 / f
    whole = time_metrics(t, F, z, zero, F0, window_s=0.03)
    assert whole["peak_wheelset_displacement_m"] == pytest.approx(20e-6, rel=1e-3)
    assert math.isnan(whole["force_attenuation_time_s"])


def test_excitation_onset_is_when_the_defect_reaches_the_wheel(taichi_cpu, tmp_path):
    """Oracle: kinematics. A harmonic starting start_m ahead of the leading wheel reaches wheel j,
    x_j behind it, at t = (start_m + x_0 - x_j) / v; a joint's slope begins half_length_m before
    its position; a random profile and a wheel polygon act from the start (None)."""
    from helpers import configs
    from workbench.analysis.compare import excitation_onset_s
    from workbench.engine.runner import prepare, run_batch
    from workbench.schema.results import load
    from workbench.schema.store import write_result
    c = configs(rail="single", duration=0.004, start=0.2)[0]
    p = tmp_path / "r.h5"
    write_result(run_batch(prepare([c]), workers=1), p, {}, "")
    (v,) = load(p).variants
    x = np.asarray(v.model["wheel_initial_position"])
    speed = c.run.speed_m_per_s
    for j in range(4):
        assert excitation_onset_s(v, j) == pytest.approx((0.2 + x[0] - x[j]) / speed, rel=1e-12)
    v.config = {**v.config, "excitation": {**v.config["excitation"], "kind": "joint", "start_m": 2.0,
                                           "half_length_m": 0.5}}
    assert excitation_onset_s(v, 0) == pytest.approx(1.5 / speed, rel=1e-12)
    v.config["excitation"]["kind"] = "random"
    assert excitation_onset_s(v, 0) is None
    v.config["excitation"] = {**v.config["excitation"], "kind": "harmonic",
                              "wheel": {"kind": "polygon", "orders": [3], "amplitudes_m": [1e-5]}}
    assert excitation_onset_s(v, 0) is None
    # [compare] run_in_s: the analysed record starts there; one that leaves too little is refused
    from workbench.analysis.compare import compare_file
    from workbench.errors import RailbenchInputError
    from workbench.studies.sections import CompareSection
    assert CompareSection(run_in_s=0.1).run_in_s == 0.1
    rf = load(p)
    rf.compare_settings = {"run_in_s": 10.0}
    with pytest.raises(RailbenchInputError, match="compare.run_in_s"):
        compare_file(rf)
    rf.compare_settings = {"run_in_s": 0.002}
    ds = compare_file(rf)
    (v,) = rf.variants
    F = v.results["wheel_rail_force"][:, 0]
    assert ds.attrs["run_in_s"] == 0.002
    assert float(ds["metric_value"].sel(metric="peak_wheel_rail_force_N")[0]) == F[v.time_s >= 0.002].max()


def test_compare_command_prints_and_stores(taichi_cpu, tmp_path):
    runner = CliRunner()
    cfg = tmp_path / "c.toml"
    cfg.write_text(config_text(duration=0.02, start=0.3) +
                   '\n[[variants]]\nlabel = "a"\n\n[[variants]]\nlabel = "soft"\nset = { "track.pad_stiffness_N_per_m" = 3e7 }\n')
    out = tmp_path / "r.h5"
    assert runner.invoke(app, ["simulate", str(cfg), "--out", str(out), "--workers", "1", "--quiet"]).exit_code == 0
    res = runner.invoke(app, ["compare", str(out), "--baseline", "a", "--store"])
    assert res.exit_code == 0, res.output
    assert "200-1000 Hz" in res.output and "soft" in res.output
    import xarray as xr
    with h5py.File(out) as h:
        assert h["comparison/wheel_rail_force"].attrs["baseline"] == "variant 'a'"
    with xr.open_dataset(out, group="comparison/wheel_rail_force", engine="h5netcdf") as g:
        assert float(g["band_difference_dB"].sel(variant="a", band="200-1000 Hz")) == 0.0
        assert g["metric_units"].sel(metric="peak_wheel_rail_force_N").item() == "N"
        assert g["band_rms"].attrs["units"] == "N"
        from workbench.analysis.compare import compare_file
        from workbench.schema.results import load
        xr.testing.assert_identical(g.drop_attrs(), compare_file(load(out), baseline="a").drop_attrs())
    assert runner.invoke(app, ["inspect", str(out)]).exit_code == 0
    bad = runner.invoke(app, ["compare", str(out), "--baseline", "nope"])
    assert bad.exit_code == 2 and "--baseline" in bad.output


def test_boxcar_band_energy_does_not_depend_on_where_the_transient_falls():
    """Oracle: Parseval. With the rectangular window the band energy of a short transient is the
    same wherever it lies in the record (and its total equals the mean square); Hann weights an
    event near the record's end far less."""
    fs, n = 10000.0, 4000
    t = np.arange(n) / fs
    rms = {}
    for window in ("boxcar", "hann"):
        for t0 in (0.02, 0.2):
            x = np.where(t >= t0, np.exp(-(t - t0) / 0.005) * np.sin(2 * math.pi * 400 * (t - t0)), 0.0)
            f, p = psd(x, fs, window=window)
            rms[window, t0] = band_rms(f, p, 200.0, 1000.0)
            if window == "boxcar":
                assert abs(band_rms(f, p, 0.0, fs / 2) ** 2 / np.var(x) - 1) < 1e-6   # trapezoid vs sum
    assert abs(rms["boxcar", 0.02] / rms["boxcar", 0.2] - 1) < 0.01
    assert rms["hann", 0.02] / rms["hann", 0.2] < 0.5


@pytest.mark.parametrize("f0, between", [(185.06, True), (616.9, True), (586.0, False)])
def test_force_amplitude_of_a_sine_between_bins(f0, between):
    """Oracle: a sinusoid of amplitude A. Between the record's FFT bins the Hann window's
    scalloping reads it up to 15 % low (0.876 at 185.06 Hz, 0.850 at 616.9 Hz in 0.5 s at
    10 kHz: the reviewer's figures; 586 Hz falls on a bin); force_amplitude_N reads the 8x
    zero-padded spectrum, within 0.5 % of A wherever the frequency falls."""
    from types import SimpleNamespace

    from workbench.studies.paper import force_amplitude_N
    fs, T, A = 10000.0, 0.5, 1000.0
    t = np.arange(0, T, 1 / fs)
    F = 54e3 + A * np.sin(2 * math.pi * f0 * t + 0.3)
    v = SimpleNamespace(results={"wheel_rail_force": F[:, None]}, time_s=t, fs_Hz=fs)
    assert force_amplitude_N(v, f0) == pytest.approx(A, rel=5e-3)
    f, a = amplitude_spectrum(F, fs)
    raw = a[(f >= f0 * 0.95) & (f <= f0 * 1.05)].max()
    assert (raw < 0.9 * A) if between else (raw == pytest.approx(A, rel=1e-3))
