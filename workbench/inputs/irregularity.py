"""Rail irregularity profiles: random samples from spectra, measured profiles, local defects.

All profiles are eta(s) in metres, positive downward (a depression), on the track coordinate s.

Random samples (one-sided PSD S_f [m^2/(1/m)] over the spatial-frequency band
[1/max_wavelength, 1/min_wavelength]):

* ``harmonic``: random-phase harmonic superposition, eta(s) = sum_k a_k cos(2 pi f_k s + phi_k),
  f_k the centres of log-spaced bins of width df_k, a_k = sqrt(2 S_f(f_k) df_k), phi_k ~ U(0, 2 pi);
* ``ifft``: the same on the FFT grid f_j = j / (N dx) with df = 1 / (N dx), synthesised by an inverse
  real FFT, X_j = (N / 2) a_j e^{i phi_j} (periodic with the sample length).

Both draw phases from numpy's default_rng(seed): the same seed gives the same profile.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import RailbenchInputError
from .spectra import Spectrum

LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6}


def random_profile(sp: Spectrum, s_m: np.ndarray, min_wavelength_m: float, max_wavelength_m: float,
                   seed: int, method: str = "harmonic", n_components: int = 2000) -> np.ndarray:
    """Random vertical profile on the uniform grid s_m (m) from spectrum sp (see module doc)."""
    s_m = np.asarray(s_m, dtype=float)
    rng = np.random.default_rng(seed)
    f_lo, f_hi = 1.0 / max_wavelength_m, 1.0 / min_wavelength_m
    if method == "harmonic":
        edges = np.geomspace(f_lo, f_hi, n_components + 1)
        fc = np.sqrt(edges[:-1] * edges[1:])
        df = np.diff(edges)
        amp = np.sqrt(2.0 * sp.s_f(fc) * df)
        phase = rng.uniform(0.0, 2 * math.pi, n_components)
        return harmonic_sum(s_m - s_m[0] if s_m.size else s_m, fc, amp, phase)
    if method == "ifft":
        n = len(s_m)
        dx = s_m[1] - s_m[0]
        f = np.fft.rfftfreq(n, dx)
        df = 1.0 / (n * dx)
        inside = (f >= f_lo) & (f <= f_hi)
        amp = np.zeros_like(f)
        amp[inside] = np.sqrt(2.0 * sp.s_f(f[inside]) * df)
        phase = rng.uniform(0.0, 2 * math.pi, len(f))
        X = 0.5 * n * amp * np.exp(1j * phase)
        return np.fft.irfft(X, n)
    raise RailbenchInputError("excitation.method", method, "allowed: 'harmonic', 'ifft'")


def harmonic_sum_direct(x_m: np.ndarray, f_per_m: np.ndarray, amp_m: np.ndarray, phase_rad: np.ndarray) -> np.ndarray:
    """sum_k amp_k cos(2 pi f_k x + phase_k) at every x [m], term by term (the oracle of
    :func:`harmonic_sum`; N x K cosines, 256 components at a time for bounded memory)."""
    out = np.zeros_like(x_m, dtype=float)
    for i in range(0, len(f_per_m), 256):
        sl = slice(i, i + 256)
        out += np.cos(2 * math.pi * np.outer(x_m, f_per_m[sl]) + phase_rad[sl]) @ amp_m[sl]
    return out


def harmonic_sum(x_m: np.ndarray, f_per_m: np.ndarray, amp_m: np.ndarray, phase_rad: np.ndarray) -> np.ndarray:
    """sum_k amp_k cos(2 pi f_k x_j + phase_k) on a uniform grid x_j = x_0 + j dx [m], as one
    complex matrix product. With j = J B + b (blocks of B = ceil(sqrt(N)) points),

        out[J B + b] = Re sum_k (amp_k e^{i (phase_k + 2 pi f_k (x_0 + J B dx))}) e^{i 2 pi f_k b dx},

    an [N/B, K] x [K, B] product: 2 sqrt(N) K complex exponentials instead of N K cosines. Every
    phase is computed directly from the grid position (no recurrence), so the rounding is that
    of the term-by-term sum (equal within ~1e-13 of the profile's amplitude; test). Falls back to
    :func:`harmonic_sum_direct` on a non-uniform grid."""
    x = np.asarray(x_m, dtype=float)
    n = x.size
    if n < 16:
        return harmonic_sum_direct(x, f_per_m, amp_m, phase_rad)
    dx = (x[-1] - x[0]) / (n - 1)
    if not (dx > 0 and np.allclose(np.diff(x), dx, rtol=1e-9, atol=0.0)):
        return harmonic_sum_direct(x, f_per_m, amp_m, phase_rad)
    B = int(math.ceil(math.sqrt(n)))
    nJ = -(-n // B)
    w = 2 * math.pi * np.asarray(f_per_m, dtype=float)                 # [K] rad/m
    starts = x[0] + np.arange(nJ) * (B * dx)                            # [nJ] m, block starts
    left = np.asarray(amp_m, dtype=float) * np.exp(1j * (np.outer(starts, w) + phase_rad))   # [nJ, K]
    right = np.exp(1j * np.outer(np.arange(B) * dx, w)).T               # [K, B]
    return (left @ right).real.reshape(-1)[:n]


MAX_PROFILE_BYTES = 256 * 2**20


def read_data_text(path: Path, field: str) -> str:
    """A data file's text (profile or PSD table): size-capped, UTF-8, errors naming the field."""
    try:
        size = path.stat().st_size
        if size > MAX_PROFILE_BYTES:
            raise RailbenchInputError(field, str(path), f"allowed: a CSV file of <= {MAX_PROFILE_BYTES // 2**20} MiB",
                                      f"{size / 2**20:.0f} MiB")
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RailbenchInputError(field, str(path), "must be a UTF-8 text CSV file",
                                  f"byte {exc.start} is not UTF-8") from None
    except OSError as exc:
        raise RailbenchInputError(field, str(path), "must be a readable CSV file", exc.strerror or "") from None


def _unit_of(header_col: str, path: Path, line: int, what: str) -> float:
    if "[" not in header_col or "]" not in header_col:
        raise RailbenchInputError(f"{path}:{line}", "<header not shown>",
                                  f"{what} column must give its unit in brackets, e.g. 'x [m]'")
    unit = header_col[header_col.index("[") + 1:header_col.rindex("]")].strip()
    if unit not in LENGTH_UNITS:
        raise RailbenchInputError(f"{path}:{line}", "<header not shown>", f"unknown {what} unit; allowed: m, cm, mm, um")
    return LENGTH_UNITS[unit]


# the largest |value| a measured profile may hold, m: the same ceilings as the analytic inputs'
# (excitation.depth_m <= 0.05 m; a wheel's polygon amplitudes and flat depth <= 0.01 m)
PROFILE_CAP_M = {"rail": 0.05, "wheel": 0.01}
PROFILE_CAP_WHY = {"rail": "the ceiling of excitation.depth_m",
                   "wheel": "the ceiling of a polygon amplitude or flat depth"}


def read_profile_csv(path: str | Path, kind: str = "rail") -> tuple[np.ndarray, np.ndarray]:
    """Two-column CSV with a header giving units in brackets; '#' lines are comments.

    rail:  ``position [m], irregularity [mm]`` -> positions (m, strictly increasing), values (m).
    wheel: ``angle [deg|rad], radius_deviation [mm]`` -> angles (rad), radius deviation (m)."""
    path = Path(path)
    if not path.is_file():
        raise RailbenchInputError("profile_file", str(path), "must be an existing CSV file")
    text = read_data_text(path, "profile_file")
    rows = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
            if ln.strip() and not ln.lstrip().startswith("#")]
    if not rows:
        raise RailbenchInputError(str(path), "<empty>", "needs a header line and data rows")
    hline, header = rows[0]
    cols = [c.strip() for c in header.split(",")]
    if len(cols) < 2:
        raise RailbenchInputError(f"{path}:{hline}", "<header not shown>",
                                  "header needs two columns with units, e.g. 'position [m], irregularity [mm]'")
    if kind == "wheel":
        au = cols[0][cols[0].find("[") + 1:cols[0].rfind("]")].strip() if "[" in cols[0] else ""
        if au not in ("deg", "rad"):
            raise RailbenchInputError(f"{path}:{hline}", "<header not shown>", "angle unit must be [deg] or [rad]")
        xscale = math.pi / 180.0 if au == "deg" else 1.0
    else:
        xscale = _unit_of(cols[0], path, hline, "position")
    vscale = _unit_of(cols[1], path, hline, "value")
    xs, vs = [], []
    for ln_no, ln in rows[1:]:
        parts = [p.strip() for p in ln.split(",")]
        if len(parts) < 2 or parts[1] == "":
            raise RailbenchInputError(f"{path}:{ln_no}", f"{len(parts)} column(s)", "missing column: expected 2 values")
        try:
            x, val = float(parts[0]), float(parts[1])
        except ValueError:
            raise RailbenchInputError(f"{path}:{ln_no}", "<row not shown>", "values must be numbers") from None
        if not (math.isfinite(x) and math.isfinite(val)):
            raise RailbenchInputError(f"{path}:{ln_no}", "<row not shown>", "NaN or infinite value")
        if xs and x == xs[-1]:
            raise RailbenchInputError(f"{path}:{ln_no}", x, "duplicate position")
        if xs and x < xs[-1]:
            raise RailbenchInputError(f"{path}:{ln_no}", x, "positions must increase (non-monotonic)")
        cap = PROFILE_CAP_M[kind]
        if abs(val * vscale) > cap:
            raise RailbenchInputError(f"{path}:{ln_no}", f"{val:g} {cols[1][cols[1].find('[') + 1:cols[1].rfind(']')]}",
                                      f"allowed: |value| <= {cap * 1e3:g} mm ({PROFILE_CAP_WHY[kind]})")
        xs.append(x)
        vs.append(val)
    if len(xs) < 2:
        raise RailbenchInputError(str(path), len(xs), "needs at least two data rows")
    return np.array(xs) * xscale, np.array(vs) * vscale


def measured_profile(path: str | Path, s_m: np.ndarray, offset_m: float = 0.0, detrend: bool = False,
                     min_wavelength_m: float = 0.0, max_wavelength_m: float = 0.0) -> np.ndarray:
    """Resample a measured profile onto the uniform grid s_m (the file's position p maps to
    s = p - p_first - offset... see docs): linear interpolation, optional linear detrend and an
    ideal FFT band-pass between the wavelengths (0 = no limit)."""
    x, v = read_profile_csv(path, "rail")
    s_m = np.asarray(s_m, dtype=float)
    pos = x - x[0] + offset_m
    need_lo, need_hi = s_m[0], s_m[-1]
    if pos[0] > need_lo + 1e-9 or pos[-1] < need_hi - 1e-9:
        raise RailbenchInputError("excitation.profile_file", str(path),
                                  f"too short for the run: covers {pos[-1] - pos[0]:.2f} m of track, the wheels need "
                                  f"s = {need_lo:.2f} .. {need_hi:.2f} m (from the file's first position + offset)")
    out = np.interp(s_m, pos, v)
    if detrend:
        coef = np.polyfit(s_m, out, 1)
        out = out - np.polyval(coef, s_m)
    if min_wavelength_m > 0 or max_wavelength_m > 0:
        n = len(out)
        dx = s_m[1] - s_m[0]
        X = np.fft.rfft(out)
        f = np.fft.rfftfreq(n, dx)
        keep = np.ones_like(f, dtype=bool)
        if min_wavelength_m > 0:
            keep &= f <= 1.0 / min_wavelength_m
        if max_wavelength_m > 0:
            keep &= f >= 1.0 / max_wavelength_m
        out = np.fft.irfft(X * keep, n)
    return out


def cosine_defect(s_m: np.ndarray, start_m: float, length_m: float, depth_m: float) -> np.ndarray:
    """Local dip (depth > 0) or bump (depth < 0): eta = (d/2)(1 - cos(2 pi (s - s0) / l)) on
    s0 <= s <= s0 + l: smooth (C^1) at both ends, depth d at the centre."""
    u = (np.asarray(s_m) - start_m) / length_m
    return np.where((u >= 0) & (u <= 1), 0.5 * depth_m * (1 - np.cos(2 * math.pi * u)), 0.0)


def dipped_joint(s_m: np.ndarray, joint_m: float, angle_mrad: float, half_length_m: float) -> np.ndarray:
    """Dipped rail joint: two straight slopes of alpha/2 each meeting at the joint with total
    angle alpha; eta = (alpha/2)(l - |s - s_j|) for |s - s_j| <= l (depth alpha l / 2 at the joint)."""
    a = angle_mrad * 1e-3
    d = np.abs(np.asarray(s_m) - joint_m)
    return np.where(d <= half_length_m, 0.5 * a * (half_length_m - d), 0.0)


# ------------------------------------------------------------------------------------------
# Wheels: radius deviation dr(beta) (positive = radius deficit, wheel centre drops)
# ------------------------------------------------------------------------------------------
def level_dB_to_amplitude_m(level_dB: np.ndarray) -> np.ndarray:
    """Roughness level L = 10 log10(r_rms^2 / r0^2), r0 = 1 um; a sinusoid of amplitude A has
    r_rms = A / sqrt(2), so A = sqrt(2) 1e-6 10^(L/20) m."""
    return math.sqrt(2.0) * 1e-6 * 10.0 ** (np.asarray(level_dB, dtype=float) / 20.0)


def polygon_deviation(beta: np.ndarray, orders, amplitudes_m, phases_rad) -> np.ndarray:
    """dr(beta) = sum_n A_n sin(n beta + beta0_n) [m] (seed eq. 20)."""
    beta = np.asarray(beta, dtype=float)
    out = np.zeros_like(beta)
    for n, A, b0 in zip(orders, amplitudes_m, phases_rad):
        out += A * np.sin(n * beta + b0)
    return out


def flat_deviation(beta: np.ndarray, radius_m: float, length_m: float, depth_m: float, shape: str) -> np.ndarray:
    """Wheel flat centred at beta = 0 (radius deficit, m).

    new: a chord of length l; deficit R - (R - d) / cos(phi) for |phi| <= phi0, with
    d = R - sqrt(R^2 - l^2 / 4) the chord's sagitta (used when depth_m = 0) and
    cos(phi0) = (R - d) / R. rounded (haversine): (d/2)(1 + cos(2 pi s / l)) for |s| <= l/2 along
    the circumference s = R phi, with d = l^2 / (16 R) when depth_m = 0 (a worn flat of the same
    length is half as deep as the chord)."""
    phi = np.angle(np.exp(1j * np.asarray(beta, dtype=float)))      # wrap to (-pi, pi]
    R = radius_m
    if shape == "new":
        d = depth_m if depth_m > 0 else R - math.sqrt(R * R - 0.25 * length_m**2)
        phi0 = math.acos((R - d) / R)
        return np.where(np.abs(phi) <= phi0, R - (R - d) / np.cos(np.clip(phi, -phi0, phi0)), 0.0)
    if shape == "rounded":
        d = depth_m if depth_m > 0 else length_m**2 / (16.0 * R)
        s = R * phi
        return np.where(np.abs(s) <= 0.5 * length_m, 0.5 * d * (1 + np.cos(2 * math.pi * s / length_m)), 0.0)
    raise RailbenchInputError("excitation.wheel.flat_shape", shape, "allowed: 'new', 'rounded'")


def measured_wheel_deviation(path: str | Path, beta: np.ndarray) -> np.ndarray:
    """Periodic linear interpolation of a measured radius deviation (angles must span < 2 pi)."""
    ang, dev = read_profile_csv(path, "wheel")
    if ang[-1] - ang[0] >= 2 * math.pi:
        raise RailbenchInputError("excitation.wheel.profile_file", str(path), "angles must span less than one revolution")
    return np.interp(np.mod(np.asarray(beta), 2 * math.pi), ang, dev, period=2 * math.pi)


def rolled_distance_to_angle(deviation, radius_m: float, method: str, n: int) -> tuple[np.ndarray, float]:
    """Wheel rotation angle at n uniformly spaced rolled distances s_j = j ds over one revolution.

    equivalent: beta = s / R (the deviation laid on the rail as an equivalent irregularity).
    radius: rolling without slip on the instantaneous radius r(beta) = R - dr(beta), i.e. the seed's
    beta(t) = beta(t - dt) + omega dt with omega = v / r(beta); then ds = r(beta) dbeta and one
    revolution rolls s(2 pi) = int_0^2pi r dbeta. Returns (beta_j, ds)."""
    if method == "equivalent":
        period = 2 * math.pi * radius_m
        s = np.arange(n) * period / (n - 1)
        return s / radius_m, period / (n - 1)
    if method != "radius":
        raise RailbenchInputError("excitation.wheel.method", method, "allowed: 'equivalent', 'radius'")
    fine = np.linspace(0.0, 2 * math.pi, 16 * n + 1)
    r = radius_m - deviation(fine)
    s_of_beta = np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * np.diff(fine))])
    period = s_of_beta[-1]
    s = np.arange(n) * period / (n - 1)
    return np.interp(s, s_of_beta, fine), period / (n - 1)
