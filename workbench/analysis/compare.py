"""Model comparison: spectra, band levels and time-domain metrics (pure functions on arrays).

Definitions (all inputs SI, signals sampled uniformly at fs [Hz]):

* amplitude spectrum: single-sided FFT magnitude of the Hann-windowed, mean-removed signal,
  scaled so that a sinusoid of amplitude A shows a peak of A (divide by sum(window) / 2);
* PSD: Welch, Hann window (or rectangular, ``[compare] window = "boxcar"``, for transient studies),
  50 % overlap, one-sided, density scaling [unit^2/Hz]; one segment = the whole record;
* band RMS over [f1, f2): sqrt of the PSD integrated over the band (trapezoid on the Welch grid);
  band level: 20 log10(band RMS / reference) dB;
* named bands: 0-200 Hz and 200-1000 Hz (the seed's), third octaves (NaN where a band is narrower
  than two PSD bins: too short a record to resolve it), and a pinned-pinned band pp (1 +- 0.1)
  around the pinned-pinned frequency of *each variant's own* track (the receptance peak detected
  for its rail model where the file holds receptances, else the closed-form estimate): the
  pinned-pinned difference compares each model's response around its own resonance;
* difference to a baseline: level difference [dB] and relative RMS difference [%];
* attenuation time of the force after a local excitation: from the largest peak of |F - F_ref|
  (F_ref the static wheel load) until |F - F_ref| stays below 10 % of that peak, both searched
  between the moment the excitation reaches the wheel (:func:`excitation_onset_s`) and the moment
  the next wheel reaches the same rail position (its passage comes back through the rail and
  bogie); NaN if it does not settle;
* time-domain peaks (force, wheelset displacement from its static value, accelerations) from that
  same onset, and after the study's run-in (``[compare] run_in_s``, which also starts the spectra):
  the start-up transient from the standing to the moving equilibrium is not a response to the
  excitation.
"""

from __future__ import annotations


import math

import numpy as np
from scipy.signal import welch

# Raised whenever a metric's definition changes (what is measured, over which part of the record),
# so that fit documents made with the old definition are not reused (workbench.studies.fit.spec_hash).
# 2: time-domain metrics from the excitation's arrival and the study's run-in (2026-12-19).
METRICS_VERSION = 2

G_M_PER_S2 = 9.80665   # standard acceleration of gravity (ISO 80000-3), the "g" of accelerations in g


def amplitude_spectrum(x: np.ndarray, fs: float, oversample: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Hann-corrected single-sided amplitude spectrum (a sinusoid on a bin centre peaks at its
    amplitude). ``oversample`` > 1 zero-pads to that many times the record: the spectrum of the
    same window on a finer grid, so that a peak between bins is not read up to 15 % low (the Hann
    window's scalloping loss at half a bin)."""
    x = np.asarray(x, dtype=float)
    w = np.hanning(len(x))
    n = len(x) * max(1, int(oversample))
    X = np.fft.rfft((x - x.mean()) * w, n=n)
    return np.fft.rfftfreq(n, 1.0 / fs), np.abs(X) / (w.sum() / 2.0)


def psd(x: np.ndarray, fs: float, segment_s: float | None = None, window: str = "hann") -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD [unit^2/Hz]; ``window`` 'hann' (stationary signals) or 'boxcar' (transients: every
    instant of the record weighs the same, so an event's energy does not depend on where it falls)."""
    x = np.asarray(x, dtype=float)
    n = len(x) if segment_s is None else min(len(x), max(16, int(segment_s * fs)))
    return welch(x - x.mean(), fs=fs, window=window, nperseg=n, noverlap=n // 2, scaling="density")


def band_rms(f: np.ndarray, p: np.ndarray, f1: float, f2: float) -> float:
    """sqrt(int_f1^f2 PSD df) with the PSD linearly interpolated at the band edges."""
    if f2 <= f1:
        raise ValueError("band must have f2 > f1")
    inner = (f > f1) & (f < f2)
    ff = np.concatenate([[f1], f[inner], [f2]])
    pp = np.interp(ff, f, p)
    return float(math.sqrt(max(np.trapezoid(pp, ff), 0.0)))


def band_level_dB(rms, reference):
    """20 log10(rms / reference) [dB] (scalars or arrays; rms floored at 1e-300)."""
    return 20.0 * np.log10(np.maximum(rms, 1e-300) / reference)


def named_bands(pinned_pinned_Hz: float | None = None, fmax: float = 1000.0) -> dict[str, tuple[float, float]]:
    bands = {"0-200 Hz": (0.0, 200.0), "200-1000 Hz": (200.0, 1000.0)}
    if pinned_pinned_Hz and pinned_pinned_Hz > 0:
        bands["pinned-pinned"] = (0.9 * pinned_pinned_Hz, 1.1 * pinned_pinned_Hz)
    return bands


def attenuation_time_s(t: np.ndarray, F: np.ndarray, F_ref: float, threshold: float = 0.1,
                       onset_fraction: float = 0.02, window_s: float | None = None,
                       onset_s: float | None = None) -> float:
    """See module docstring: onset = ``onset_s`` (when the excitation reaches the wheel, known for
    a local rail excitation), else the first sample where |F - F_ref| exceeds ``onset_fraction``
    of its maximum (which sleeper-passing ripple of ~2 % can trigger at once); the reference peak is the largest |F - F_ref| within ``window_s`` after the onset
    (default: to the end of the record); the attenuation time runs from that peak until
    |F - F_ref| stays below ``threshold`` x peak up to the end of the window. ``window_s`` keeps
    the next wheel's passage over the same excitation out (its force reaches this wheel through
    the rail and bogie). NaN when the force never deviates or does not settle within the window."""
    dev = np.abs(np.asarray(F) - F_ref)
    peak_all = dev.max()
    if peak_all <= 0:
        return float("nan")
    onset = int(np.searchsorted(t, onset_s)) if onset_s is not None else int(np.argmax(dev > onset_fraction * peak_all))
    if onset >= len(dev) - 1:
        return float("nan")
    end = len(dev)
    if window_s is not None and window_s > 0:
        end = min(end, int(np.searchsorted(t, t[onset] + window_s)))
    seg = dev[onset:end]
    i_peak = onset + int(np.argmax(seg))
    peak = dev[i_peak]
    above = np.nonzero(dev[i_peak:end] >= threshold * peak)[0]
    last = i_peak + int(above[-1])
    if last >= end - 1:
        return float("nan")
    return float(t[last + 1] - t[i_peak])


def time_metrics(t: np.ndarray, force_N: np.ndarray, wheelset_m: np.ndarray, frame_acc_m_per_s2: np.ndarray,
                 static_force_N: float, window_s: float | None = None,
                 wheelset_acc_m_per_s2: np.ndarray | None = None, start_s: float = 0.0,
                 onset_s: float | None = None) -> dict[str, float]:
    """Peak wheel-rail force [N], peak wheelset displacement from its initial (static) value [m],
    peak bogie-frame acceleration [g], force attenuation time [s] (within ``window_s``) and peak
    wheelset (axle-box) acceleration [g] (NaN without ``wheelset_acc_m_per_s2``): the second
    reading of what a paper calls "frame acceleration". The peaks are taken from ``start_s`` on
    (the run-in and, for a local rail excitation, the time before it reaches the wheel are left
    out: the start-up transient from the standing to the moving equilibrium is not the response
    to the excitation); the attenuation starts at ``onset_s`` where the excitation's arrival is known."""
    i0 = min(int(np.searchsorted(t, start_s)), len(t) - 1)
    wa = np.nan if wheelset_acc_m_per_s2 is None else float(np.max(np.abs(wheelset_acc_m_per_s2[i0:])) / G_M_PER_S2)
    return {
        "peak_wheel_rail_force_N": float(np.max(force_N[i0:])),
        "peak_wheelset_displacement_m": float(np.max(np.abs(wheelset_m[i0:] - wheelset_m[0]))),
        "peak_frame_acceleration_g": float(np.max(np.abs(frame_acc_m_per_s2[i0:])) / G_M_PER_S2),
        "force_attenuation_time_s": attenuation_time_s(t[i0:], force_N[i0:], static_force_N, window_s=window_s,
                                                       onset_s=onset_s),
        "peak_wheelset_acceleration_g": wa,
    }


LOCAL_RAIL_EXCITATIONS = ("harmonic", "dip", "bump", "joint")


def excitation_onset_s(v, wheel: int) -> float | None:
    """When a local rail excitation (harmonic, dip, bump, joint: it starts at ``start_m`` ahead of
    the leading wheel, workbench.inputs.excitation.rail_extent_m) reaches ``wheel`` [s]; None for
    distributed or no rail excitation, a wheel with its own irregularity, or a standing vehicle."""
    from ..inputs.excitation import rail_extent_m
    from ..inputs.params import ExcitationParams, build
    exc = v.config.get("excitation", {}) if isinstance(v.config, dict) else {}
    if exc.get("kind", "smooth") not in LOCAL_RAIL_EXCITATIONS:
        return None
    own = [exc.get(k, {}).get("kind", "none") for k in ("wheel", f"wheel_{wheel + 1}") if isinstance(exc.get(k), dict)]
    if any(kd not in ("none", "") for kd in own):
        return None
    speed = float(v.model["speed"])
    if speed <= 0:
        return None
    s_begin, _ = rail_extent_m(build(ExcitationParams, exc, "excitation"), 0.0, 0.0)
    x = np.asarray(v.model["wheel_initial_position"], dtype=float)
    return max(0.0, float((s_begin - (x[wheel] - x[0])) / speed))


def next_wheel_delay_s(v, wheel: int) -> float | None:
    """Time until the wheel behind ``wheel`` reaches the same rail position (None for the last
    wheel or a standing vehicle): the attenuation window of a local rail excitation."""
    if wheel >= 3:
        return None
    x = np.asarray(v.model["wheel_initial_position"], dtype=float)
    speed = float(v.model["speed"])
    if speed <= 0:
        return None
    return float(abs(x[wheel] - x[wheel + 1]) / speed)


# Outputs that can be compared: name -> (description, how to pick the signal of one variant)
SIGNALS = {
    "wheel_rail_force": "wheel-rail force of the chosen wheel [N]",
    "rail_displacement_under_wheel": "rail (head) displacement under the chosen wheel [m]",
    "rail_acceleration_under_wheel": "rail (head) acceleration under the chosen wheel [m/s^2]",
    "head_foot_relative_displacement_under_wheel": "head minus foot under the chosen wheel [m]",
    "wheelset_acceleration": "acceleration of the chosen wheelset [m/s^2]",
    "frame_acceleration": "front bogie frame bounce acceleration [m/s^2]",
    "rail_acceleration_at_observation": "rail (head) acceleration at the mid-span observation point [m/s^2]",
    "rail_displacement_at_observation": "rail (head) displacement at the mid-span observation point [m]",
    "pad_force_at_observation_sleepers": "rail pad force at the first observation sleeper [N]",
}
# Level references (ISO 1683 where it has one): dB re 1 N, 1e-12 m, 1e-6 m/s^2
LEVEL_REFERENCE = {"N": 1.0, "m": 1e-12, "m/s^2": 1e-6}


def signal(v, output: str, wheel: int = 0) -> tuple[np.ndarray, str]:
    """One variant's time signal for ``output`` (see SIGNALS) and its unit."""
    R = v.results
    if output in ("wheel_rail_force", "rail_displacement_under_wheel", "rail_acceleration_under_wheel",
                  "head_foot_relative_displacement_under_wheel"):
        return R[output][:, wheel], v.units[output]
    if output == "wheelset_acceleration":
        return R["vehicle_acceleration"][:, 6 + wheel], "m/s^2"
    if output == "frame_acceleration":
        return R["vehicle_acceleration"][:, 2], "m/s^2"
    if output in ("rail_acceleration_at_observation", "rail_displacement_at_observation"):
        return R[output][:, 0, 0], v.units[output]
    if output == "pad_force_at_observation_sleepers":
        return R[output][:, 0], "N"
    raise KeyError(output)


def resolve_baseline(rf, baseline: str | None) -> tuple[str, list[int | None]]:
    """Baseline partner index per variant. ``baseline``: a model (level of the study's model axis,
    or a rail.model name) -> each variant is compared with the variant of that model in the same
    case (same levels of every other axis); or a variant label -> every variant against that one."""
    from ..errors import RailbenchInputError
    vs = rf.variants
    labels = [v.label for v in vs]
    ma = rf.model_axis
    models = list(dict.fromkeys(v.group_label(ma) for v in vs))
    if baseline is None:
        baseline = rf.compare_settings.get("baseline") or (models[0] if ma else labels[0])
    if baseline in models and (ma or baseline not in labels):
        partners = []
        for v in vs:
            cand = [j for j, w in enumerate(vs) if w.group_label(ma) == baseline and w.case(ma) == v.case(ma)]
            partners.append(cand[0] if cand else None)
        return f"model {baseline!r}", partners
    if baseline in labels:
        return f"variant {baseline!r}", [labels.index(baseline)] * len(vs)
    raise RailbenchInputError("--baseline", baseline, "allowed: a model (" + ", ".join(models) + ") or a variant ("
                              + ", ".join(labels) + ")")


TIME_METRICS = {"peak_wheel_rail_force_N": "N", "peak_wheelset_displacement_m": "m",
                "peak_frame_acceleration_g": "g", "force_attenuation_time_s": "s",
                "peak_wheelset_acceleration_g": "g"}   # name: unit


def claim_metrics(extra_bands=()) -> list[str]:
    """Metric names a [[paper.claims]] entry or a fit target may use: the time-domain metrics,
    ``rms <band>`` of the named bands and of the study's own ``extra_bands``, and
    ``force_amplitude_N`` (workbench.studies.paper.force_amplitude_N)."""
    return list(TIME_METRICS) + [f"rms {b}" for b in [*named_bands(1.0), *extra_bands]] + ["force_amplitude_N"]


def metric_unit(metric: str) -> str:
    """SI unit of a claim metric (band RMS and spectral amplitude of the wheel-rail force: N)."""
    if metric.startswith("rms ") or metric == "force_amplitude_N":
        return "N"
    return TIME_METRICS.get(metric, "-")


def percent_change(value: float, baseline: float) -> float:
    """100 (value / baseline - 1) [%]; NaN where the baseline is zero or not finite."""
    return 100.0 * (value / baseline - 1.0) if baseline and math.isfinite(baseline) else float("nan")


def compare_file(rf, output: str = "wheel_rail_force", baseline: str | None = None, wheel: int | None = None,
                 bands: dict | None = None, third_octave_Hz: tuple[float, float] | None = None):
    """The comparison of a result file (workbench.schema.results.load) as an ``xarray.Dataset``: per
    variant the time-domain metrics of the chosen wheel, RMS and level of ``output`` in the named
    bands (0-200 Hz, 200-1000 Hz, the pinned-pinned band of that variant's track, plus ``bands``)
    and in third octaves, and the differences to its baseline partner in dB and %.

    * ``metric_value`` [variant, metric] (unit per metric: coordinate ``metric_units``),
      ``metric_change_percent`` [variant, metric] against the baseline partner;
    * ``band_rms`` [variant, band] (unit: ``attrs["units"]``), ``band_difference_dB``,
      ``band_change_percent``;
    * ``third_octave_level_dB`` [variant, third_octave] (dB re ``attrs["level_reference"]``;
      coordinate: nominal ISO 266 centre frequency, exact centre and edges beside it) and
      ``third_octave_difference_dB``;
    * ``pinned_pinned_Hz`` [variant]; coordinates ``model`` and ``baseline`` (the partner's
      label, "" where none) over ``variant``.

    NaN where a quantity is undefined (no partner, band above Nyquist, too short a record)."""
    import xarray as xr

    from ..errors import RailbenchInputError
    from .receptance import third_octave_bands
    if wheel is None:
        wheel = int(rf.compare_settings.get("wheel", 1)) - 1
    if output not in SIGNALS:
        raise RailbenchInputError("--output", output, "allowed: one of " + ", ".join(SIGNALS))
    if not 0 <= wheel <= 3:
        raise RailbenchInputError("--wheel", wheel + 1, "allowed: 1 <= wheel <= 4")
    if not rf.variants:
        raise RailbenchInputError("FILE", str(rf.path), "holds no time-domain results to compare")
    cs = rf.compare_settings
    extra = dict(bands if bands is not None else cs.get("bands", {}))
    lo, hi = third_octave_Hz or tuple(cs.get("third_octave_Hz", (20.0, 2000.0)))
    desc, partners = resolve_baseline(rf, baseline)
    window = cs.get("window", "hann")
    run_in = float(cs.get("run_in_s", 0.0))          # the analysed record starts here (every quantity)
    ma = rf.model_axis
    fs_min = min(v.fs_Hz for v in rf.variants)
    tob = third_octave_bands(lo, min(hi, 0.5 * fs_min))
    unit = signal(rf.variants[0], output, wheel)[1]
    ref = LEVEL_REFERENCE.get(unit, 1.0)
    band_names = list(dict.fromkeys(k for v in rf.variants for k in {**named_bands(v.pinned_pinned_Hz), **extra}))
    nv, nb = len(rf.variants), len(band_names)
    metric = np.full((nv, len(TIME_METRICS)), np.nan)
    rms = np.full((nv, nb), np.nan)
    levels3 = np.full((nv, len(tob)), np.nan)
    pp = np.full(nv, np.nan)
    for i, v in enumerate(rf.variants):
        x, _ = signal(v, output, wheel)
        fs = v.fs_Hz
        i_run = int(np.searchsorted(v.time_s, run_in))
        if len(x) - i_run < 16:
            raise RailbenchInputError("compare.run_in_s", run_in, f"allowed: a run-in that leaves at least 16 "
                                      f"samples of the {v.time_s[-1]:g} s record of variant {v.label!r}")
        f, p = psd(x[i_run:], fs, window=window)
        F = v.results["wheel_rail_force"][:, wheel]
        onset = excitation_onset_s(v, wheel)
        tm = time_metrics(v.time_s, F, v.results["vehicle_displacement"][:, 6 + wheel],
                          v.results["vehicle_acceleration"][:, 2], float(v.model["static_wheel_load"][wheel]),
                          window_s=next_wheel_delay_s(v, wheel),
                          wheelset_acc_m_per_s2=v.results["vehicle_acceleration"][:, 6 + wheel],
                          start_s=max(run_in, onset or 0.0), onset_s=None if onset is None else max(run_in, onset))
        metric[i] = [tm[k] for k in TIME_METRICS]
        pp[i] = np.nan if v.pinned_pinned_Hz is None else v.pinned_pinned_Hz
        edges = {**named_bands(v.pinned_pinned_Hz), **extra}
        for j, name in enumerate(band_names):
            if name in edges and edges[name][0] < fs / 2:
                rms[i, j] = band_rms(f, p, edges[name][0], min(edges[name][1], fs / 2))
        df = f[1] - f[0]                  # bands narrower than two PSD bins are not resolved: NaN
        levels3[i] = [band_level_dB(band_rms(f, p, b[0], b[2]), ref) if b[2] - b[0] >= 2 * df else np.nan
                      for b in tob]
    with np.errstate(divide="ignore", invalid="ignore"):
        idx = np.array([j if j is not None else -1 for j in partners])
        has = idx >= 0

        def partner(a):
            out = np.full_like(a, np.nan)
            out[has] = a[idx[has]]
            return out

        bm, br = partner(metric), partner(rms)
        ok_m = np.isfinite(bm) & (bm != 0)
        change_m = np.where(ok_m, 100.0 * (metric / np.where(ok_m, bm, 1.0) - 1.0), np.nan)
        ok_b = np.isfinite(br) & (br > 0)
        diff_b = np.where(ok_b, band_level_dB(rms, np.where(ok_b, br, 1.0)), np.nan)
        change_b = np.where(ok_b, 100.0 * (rms / np.where(ok_b, br, 1.0) - 1.0), np.nan)
        diff3 = levels3 - partner(levels3)
    labels = [v.label for v in rf.variants]
    nominal = nominal_third_octave_Hz(tob[:, 1])
    lvl_unit = f"dB re {ref:g} {unit}"
    return xr.Dataset(
        {"metric_value": (("variant", "metric"), metric,
                          {"units": "per metric: see the metric_units coordinate",
                           "long_name": "time-domain metric of the compared wheel"}),
         "metric_change_percent": (("variant", "metric"), change_m,
                                   {"units": "%", "long_name": "relative difference to the baseline partner"}),
         "band_rms": (("variant", "band"), rms, {"units": unit, "long_name": f"RMS of {output} in the band"}),
         "band_difference_dB": (("variant", "band"), diff_b,
                                {"units": "dB", "long_name": "20 log10 of the band RMS ratio to the baseline partner"}),
         "band_change_percent": (("variant", "band"), change_b,
                                 {"units": "%", "long_name": "relative band RMS difference to the baseline partner"}),
         "third_octave_level_dB": (("variant", "third_octave"), levels3,
                                   {"units": lvl_unit, "long_name": f"third-octave band level of {output}"}),
         "third_octave_difference_dB": (("variant", "third_octave"), diff3,
                                        {"units": "dB", "long_name": "third-octave level minus the baseline partner's"}),
         "pinned_pinned_Hz": (("variant",), pp, {"units": "Hz", "long_name": "pinned-pinned frequency of the "
                                                 "variant's rail (its pp band: (1 +- 0.1) times this)"})},
        coords={"variant": ("variant", labels, {"units": "-"}),
                "metric": ("metric", list(TIME_METRICS), {"units": "-"}),
                "metric_units": ("metric", list(TIME_METRICS.values()), {"units": "-"}),
                "band": ("band", band_names, {"units": "-"}),
                "third_octave": ("third_octave", nominal,
                                 {"units": "Hz", "long_name": "nominal ISO 266 centre frequency"}),
                "third_octave_centre_Hz": ("third_octave", tob[:, 1], {"units": "Hz", "long_name": "exact centre"}),
                "third_octave_lower_Hz": ("third_octave", tob[:, 0], {"units": "Hz"}),
                "third_octave_upper_Hz": ("third_octave", tob[:, 2], {"units": "Hz"}),
                "model": ("variant", [v.group_label(ma) for v in rf.variants], {"units": "-"}),
                "baseline": ("variant", [labels[j] if j is not None else "" for j in partners], {"units": "-"})},
        attrs={"output": output, "units": unit, "wheel": wheel + 1, "baseline": desc, "psd_window": window,
               "run_in_s": run_in,
               "model_axis": ma or "", "level_reference": ref, "level_reference_unit": unit})


# ISO 266:1997 preferred (nominal) centre frequencies of the third-octave bands, one decade (R10 series)
ISO_266_R10 = (1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0)


def nominal_third_octave_Hz(exact_Hz) -> np.ndarray:
    """Nominal ISO 266 centre frequency [Hz] of third-octave bands given their exact (base-10,
    10^(n/10)) centres: the R10 preferred number of the same band (e.g. 31.62 -> 31.5,
    1995 -> 2000)."""
    exact = np.asarray(exact_Hz, dtype=float)
    n = np.round(10.0 * np.log10(exact)).astype(int)          # band index, 10^(n/10)
    return np.array([ISO_266_R10[k % 10] * 10.0 ** (k // 10) for k in n])


def compared(ds, variant: str) -> bool:
    """Whether ``variant`` of a comparison Dataset has a baseline partner other than itself."""
    b = str(ds["baseline"].sel(variant=variant).item())
    return bool(b) and b != variant


def claim_value(ds, variant: str, metric: str) -> float:
    """The value of a metric as study files name it (``[[paper.claims]] metric``): a time-domain
    metric (``TIME_METRICS``) or ``"rms <band>"`` (a band of ``band_rms``)."""
    if metric in TIME_METRICS:
        return float(ds["metric_value"].sel(variant=variant, metric=metric))
    if metric.startswith("rms ") and metric[4:] in list(ds["band"].values):
        return float(ds["band_rms"].sel(variant=variant, band=metric[4:]))
    raise KeyError(metric)


# Display units of the printed comparison (values stay SI in files and in the API's Dataset)
DISPLAY = {"peak_wheel_rail_force_N": ("peak force", "kN", 1e-3),
           "peak_wheelset_displacement_m": ("peak wheelset displ.", "mm", 1e3),
           "peak_frame_acceleration_g": ("peak frame accel.", "g", 1.0),
           "force_attenuation_time_s": ("force attenuation", "ms", 1e3),
           "peak_wheelset_acceleration_g": ("peak wheelset accel.", "g", 1.0),
           "pinned_pinned_Hz": ("pinned-pinned", "Hz", 1.0)}
BAND_DISPLAY = {"N": ("kN", 1e-3), "m": ("µm", 1e6), "m/s^2": ("m/s²", 1.0), "m/s²": ("m/s²", 1.0)}


def rich_tables(ds) -> list:
    """The comparison Dataset (``compare_file``) as two rich Tables for the terminal, one row per
    variant: the time-domain metrics in engineering units (kN, mm, g, ms) and the band RMS with the
    differences to the baseline in dB; the unit is in every header."""
    from rich.markup import escape
    from rich.table import Table
    bu, bs = BAND_DISPLAY.get(ds.attrs["units"], (ds.attrs["units"], 1.0))
    labels = [str(x) for x in ds["variant"].values]

    def make(title, cols):
        t = Table(title=escape(title), title_justify="left", header_style="bold")
        t.add_column("variant", overflow="fold")
        for head, *_ in cols:
            t.add_column(escape(head), justify="right", no_wrap=True)     # "[kN]" is not markup
        for i, lb in enumerate(labels):
            cells = [escape(lb)]
            for _, values, scale, fmt in cols:
                x = float(values[i])
                cells.append(fmt.format(x * scale) if np.isfinite(x) else "–")
            t.add_row(*cells)
        return t

    metrics = [(f"{DISPLAY[m][0]} [{DISPLAY[m][1]}]", ds["metric_value"].sel(metric=m).values, DISPLAY[m][2], "{:.4g}")
               for m in ds["metric"].values if m in DISPLAY]
    metrics.append((f"{DISPLAY['pinned_pinned_Hz'][0]} [Hz]", ds["pinned_pinned_Hz"].values, 1.0, "{:.4g}"))
    bands = [str(b) for b in ds["band"].values]
    band_cols = [(f"RMS {b} [{bu}]", ds["band_rms"].sel(band=b).values, bs, "{:.4g}") for b in bands]
    band_cols += [(f"Δ {b} [dB]", ds["band_difference_dB"].sel(band=b).values, 1.0, "{:+.2f}") for b in bands]
    head = f"{ds.attrs['output']}, wheel {ds.attrs['wheel']}, against {ds.attrs['baseline']}"
    return [make(f"{head}: time-domain metrics", metrics), make(f"{head}: bands", band_cols)]
