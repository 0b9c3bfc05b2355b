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
  between the moment the excitation is first felt and the moment the next wheel reaches the same
  rail position (its passage comes back through the rail and bogie); NaN if it does not settle.
"""

from __future__ import annotations

import sys
import types

import math

import numpy as np
from scipy.signal import welch

G_M_PER_S2 = 9.80665   # standard acceleration of gravity (ISO 80000-3), the "g" of accelerations in g


def amplitude_spectrum(x: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(x, dtype=float)
    w = np.hanning(len(x))
    X = np.fft.rfft((x - x.mean()) * w)
    return np.fft.rfftfreq(len(x), 1.0 / fs), np.abs(X) / (w.sum() / 2.0)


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


def band_level_dB(rms: float, reference: float) -> float:
    return 20.0 * math.log10(max(rms, 1e-300) / reference)


def named_bands(pinned_pinned_Hz: float | None = None, fmax: float = 1000.0) -> dict[str, tuple[float, float]]:
    bands = {"0-200 Hz": (0.0, 200.0), "200-1000 Hz": (200.0, 1000.0)}
    if pinned_pinned_Hz and pinned_pinned_Hz > 0:
        bands["pinned-pinned"] = (0.9 * pinned_pinned_Hz, 1.1 * pinned_pinned_Hz)
    return bands


def attenuation_time_s(t: np.ndarray, F: np.ndarray, F_ref: float, threshold: float = 0.1,
                       onset_fraction: float = 0.02, window_s: float | None = None) -> float:
    """See module docstring: onset = first sample where |F - F_ref| exceeds ``onset_fraction`` of
    its maximum; the reference peak is the largest |F - F_ref| within ``window_s`` after the onset
    (default: to the end of the record); the attenuation time runs from that peak until
    |F - F_ref| stays below ``threshold`` x peak up to the end of the window. ``window_s`` keeps
    the next wheel's passage over the same excitation out (its force reaches this wheel through
    the rail and bogie). NaN when the force never deviates or does not settle within the window."""
    dev = np.abs(np.asarray(F) - F_ref)
    peak_all = dev.max()
    if peak_all <= 0:
        return float("nan")
    onset = int(np.argmax(dev > onset_fraction * peak_all))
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
                 static_force_N: float, window_s: float | None = None) -> dict[str, float]:
    """Peak wheel-rail force [N], peak wheelset displacement from its initial (static) value [m],
    peak bogie-frame acceleration [g], force attenuation time [s] (within ``window_s``)."""
    return {
        "peak_wheel_rail_force_N": float(np.max(force_N)),
        "peak_wheelset_displacement_m": float(np.max(np.abs(wheelset_m - wheelset_m[0]))),
        "peak_frame_acceleration_g": float(np.max(np.abs(frame_acc_m_per_s2)) / G_M_PER_S2),
        "force_attenuation_time_s": attenuation_time_s(t, force_N, static_force_N, window_s=window_s),
    }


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
    from .errors import RailbenchInputError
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


def compare_file(rf, output: str = "wheel_rail_force", baseline: str | None = None, wheel: int | None = None,
                 bands: dict | None = None, third_octave_Hz: tuple[float, float] | None = None) -> dict:
    """Comparison table of a result file (workbench.results.load): per variant the time-domain
    metrics of the chosen wheel, RMS and level of ``output`` in the named bands (0-200 Hz,
    200-1000 Hz, the pinned-pinned band of that variant's track, plus ``bands``) and in third
    octaves, and the differences to its baseline partner in dB and %."""
    from .errors import RailbenchInputError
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
    bands = dict(bands if bands is not None else cs.get("bands", {}))
    lo, hi = third_octave_Hz or tuple(cs.get("third_octave_Hz", (20.0, 2000.0)))
    desc, partners = resolve_baseline(rf, baseline)
    window = cs.get("window", "hann")
    ma = rf.model_axis
    rows, levels3 = [], []
    fs_min = min(v.fs_Hz for v in rf.variants)
    tob = third_octave_bands(lo, min(hi, 0.5 * fs_min))
    unit = signal(rf.variants[0], output, wheel)[1]
    ref = LEVEL_REFERENCE.get(unit, 1.0)
    for v in rf.variants:
        t = v.time_s
        x, _ = signal(v, output, wheel)
        fs = v.fs_Hz
        f, p = psd(x, fs, window=window)
        row = {"variant": v.label, "model": v.group_label(ma)}
        F = v.results["wheel_rail_force"][:, wheel]
        row.update(time_metrics(t, F, v.results["vehicle_displacement"][:, 6 + wheel],
                                v.results["vehicle_acceleration"][:, 2], float(v.model["static_wheel_load"][wheel]),
                                window_s=next_wheel_delay_s(v, wheel)))
        row["pinned_pinned_Hz"] = v.pinned_pinned_Hz
        for name, (f1, f2) in {**named_bands(v.pinned_pinned_Hz), **bands}.items():
            row[f"rms {name}"] = band_rms(f, p, f1, min(f2, fs / 2)) if f1 < fs / 2 else float("nan")
        rows.append(row)
        df = f[1] - f[0]                  # bands narrower than two PSD bins are not resolved: NaN
        levels3.append([band_level_dB(band_rms(f, p, b[0], b[2]), ref) if b[2] - b[0] >= 2 * df else float("nan")
                        for b in tob])
    levels3 = np.array(levels3)
    diff3 = np.full_like(levels3, np.nan)
    metric_keys = ["peak_wheel_rail_force_N", "peak_wheelset_displacement_m", "peak_frame_acceleration_g",
                   "force_attenuation_time_s"]
    for i, (row, j) in enumerate(zip(rows, partners)):
        row["baseline"] = rows[j]["variant"] if j is not None else ""
        for key in [k for k in list(row) if k.startswith("rms ")]:
            b = rows[j][key] if j is not None else float("nan")
            ok = j is not None and b > 0 and np.isfinite(b)
            row[key.replace("rms ", "dB ")] = band_level_dB(row[key], b) if ok else float("nan")
            row[key.replace("rms ", "% ")] = 100.0 * (row[key] / b - 1) if ok else float("nan")
        for key in metric_keys:
            b = rows[j][key] if j is not None else float("nan")
            row[f"% {key}"] = 100.0 * (row[key] / b - 1) if j is not None and b and np.isfinite(b) else float("nan")
        if j is not None:
            diff3[i] = levels3[i] - levels3[j]
    return {"output": output, "units": unit, "baseline": desc, "wheel": wheel + 1, "model_axis": ma or "",
            "psd_window": window,
            "rows": rows, "third_octave": {"lower_Hz": tob[:, 0], "centre_Hz": tob[:, 1], "upper_Hz": tob[:, 2],
                                           "level_dB": levels3, "difference_dB": diff3, "reference": ref,
                                           "reference_unit": unit},
            "level_reference": ref}


# Display units of the printed comparison (values stay SI in files and in the API's Dataset)
DISPLAY = {"peak_wheel_rail_force_N": ("peak force", "kN", 1e-3),
           "peak_wheelset_displacement_m": ("peak wheelset displ.", "mm", 1e3),
           "peak_frame_acceleration_g": ("peak frame accel.", "g", 1.0),
           "force_attenuation_time_s": ("force attenuation", "ms", 1e3),
           "pinned_pinned_Hz": ("pinned-pinned", "Hz", 1.0)}
BAND_DISPLAY = {"N": ("kN", 1e-3), "m": ("µm", 1e6), "m/s^2": ("m/s²", 1.0), "m/s²": ("m/s²", 1.0)}


def rich_tables(table: dict) -> list:
    """The comparison as two rich Tables for the terminal, one row per variant: the time-domain
    metrics in engineering units (kN, mm, g, ms) and the band RMS with the differences to the
    baseline in dB; the unit is in every header."""
    from rich.markup import escape
    from rich.table import Table
    rows = table["rows"]
    bu, bs = BAND_DISPLAY.get(table["units"], (table["units"], 1.0))

    def make(title, cols):
        t = Table(title=escape(title), title_justify="left", header_style="bold")
        t.add_column("variant", overflow="fold")
        for head, *_ in cols:
            t.add_column(escape(head), justify="right", no_wrap=True)     # "[kN]" is not markup
        for r in rows:
            cells = [escape(str(r["variant"]))]
            for _, key, scale, fmt in cols:
                x = r.get(key, float("nan"))
                ok = isinstance(x, (int, float)) and np.isfinite(x)
                cells.append(fmt.format(x * scale) if ok else "–")
            t.add_row(*cells)
        return t

    metrics = [(f"{name} [{unit}]", key, scale, "{:.4g}") for key, (name, unit, scale) in DISPLAY.items()
               if key in rows[0]]
    band_cols = []
    for key in [k for k in rows[0] if k.startswith("rms ")]:
        band_cols.append((f"RMS {key[4:]} [{bu}]", key, bs, "{:.4g}"))
    for key in [k for k in rows[0] if k.startswith("dB ")]:
        band_cols.append((f"Δ {key[3:]} [dB]", key, 1.0, "{:+.2f}"))
    head = f"{table['output']}, wheel {table['wheel']}, against {table['baseline']}"
    return [make(f"{head}: time-domain metrics", metrics), make(f"{head}: bands", band_cols)]


class _CallableModule(types.ModuleType):
    """``workbench.compare(...)`` is the Python API call (workbench.api.compare), and
    ``workbench.compare`` is also this module once imported: calling the module calls the API."""

    def __call__(self, *args, **kwargs):
        from .api import compare as api_call
        return api_call(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
