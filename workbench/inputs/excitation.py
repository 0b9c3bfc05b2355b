"""Excitations as sampled tables, the kernel's only view of them.

The kernel reads two tables per variant, both in metres, positive downward (a depression of
the running surface / a radius deficit of the wheel increases the wheel-rail gap):

* ``rail``: eta_r(x) on the rail coordinate x, uniform step ``dx_m`` from origin ``x0_m[v]``,
  zero outside the table;
* ``wheel``: eta_w,j(s) for each wheel j as a function of the distance s it has rolled, over one
  revolution (periodic, per-variant step ``wheel_ds_m[v]``): wheel out-of-roundness, flats and
  radius-change polygons integrated over the rotation angle all reduce to this for a constant
  speed.

Penetration under wheel j: delta_j = Z_wj - w_rail(x_wj) - eta_r(x_wj) - eta_w,j(s).
New excitation kinds only have to fill these tables; the kernel signature does not change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import RailbenchInputError
from .irregularity import (cosine_defect, dipped_joint, flat_deviation, level_dB_to_amplitude_m, measured_profile,
                           measured_wheel_deviation, polygon_deviation, random_profile, rolled_distance_to_angle)
from .params import ExcitationParams, RunConfig, WheelExcitationParams
from .spectra import spectrum


@dataclass(frozen=True)
class ExcitationTables:
    rail_m: np.ndarray       # [V, n_x] eta_r samples, m (positive downward)
    rail_x0_m: np.ndarray    # [V] rail coordinate of the first sample, m
    dx_m: float              # table step, m
    wheel_m: np.ndarray      # [V, 4, n_w] eta_w samples over one revolution (first = last), m
    wheel_ds_m: np.ndarray   # [V] rolled distance per wheel-table step, m


def harmonic_profile(s_m: np.ndarray, p: ExcitationParams) -> np.ndarray:
    """Cosine dip eta(s) = (a/2)(1 - cos(2 pi (s - s0)/lambda)) on s0 <= s <= s0 + n lambda."""
    u = (s_m - p.start_m) / p.wavelength_m
    inside = (u >= 0.0) & (u <= p.n_periods)
    return np.where(inside, 0.5 * p.depth_m * (1.0 - np.cos(2 * math.pi * u)), 0.0)


def random_band(p: ExcitationParams) -> tuple[float, float]:
    """Wavelength band of a random sample, checked against the spectrum's defined range."""
    sp = spectrum(p.spectrum, p.psd_file)
    lo = p.min_wavelength_m or sp.min_wavelength_m
    hi = p.max_wavelength_m or sp.max_wavelength_m
    if lo >= hi:
        raise RailbenchInputError("excitation.min_wavelength_m", lo, f"must be below max_wavelength_m = {hi:g} m")
    if not p.extrapolate:
        if lo < sp.min_wavelength_m * (1 - 1e-9):
            raise RailbenchInputError("excitation.min_wavelength_m", lo,
                                      f"allowed: >= {sp.min_wavelength_m:g} m, where {sp.name} is defined "
                                      "(set extrapolate = true to extend it)")
        if hi > sp.max_wavelength_m * (1 + 1e-9):
            raise RailbenchInputError("excitation.max_wavelength_m", hi,
                                      f"allowed: <= {sp.max_wavelength_m:g} m, where {sp.name} is defined "
                                      "(set extrapolate = true to extend it)")
    return lo, hi


def shortest_feature_m(p: ExcitationParams) -> float:
    """Shortest length the rail table must resolve (inf for smooth track)."""
    if p.kind == "harmonic":
        return p.wavelength_m
    if p.kind in ("dip", "bump"):
        return p.length_m
    if p.kind == "joint":
        return p.half_length_m
    if p.kind == "random":
        return random_band(p)[0]
    if p.kind == "measured":
        return p.band_min_wavelength_m if p.band_min_wavelength_m > 0 else 0.032
    return math.inf


def auto_step_m(p: ExcitationParams) -> float:
    """Table step: 100 points per harmonic wavelength, 32 per shortest random wavelength, 1 mm cap
    (linear interpolation then errs by < 0.5 % of the shortest wave's amplitude). A requested
    ``table_step_m`` must give at least 8 points over the shortest feature."""
    if p.table_step_m > 0:
        feat = shortest_feature_m(p)
        if p.table_step_m > feat / 8:
            raise RailbenchInputError("excitation.table_step_m", p.table_step_m,
                                      f"allowed: <= {feat / 8:.4g} m (8 points over the shortest feature, {feat:g} m)")
        return p.table_step_m
    if p.kind == "harmonic":
        return min(1e-3, p.wavelength_m / 100.0)
    if p.kind in ("dip", "bump"):
        return min(1e-3, p.length_m / 100.0)
    if p.kind == "joint":
        return min(1e-3, p.half_length_m / 100.0)
    if p.kind == "random":
        return min(5e-3, random_band(p)[0] / 32.0)
    if p.kind == "measured":
        return 1e-3 if p.band_min_wavelength_m == 0 else min(1e-3, p.band_min_wavelength_m / 32.0)
    return 1e-3


def rail_extent_m(p: ExcitationParams, path_begin_m: float, path_end_m: float) -> tuple[float, float]:
    """Track-coordinate range [s_begin, s_end] where the rail table can be non-zero."""
    if p.kind == "harmonic":
        return p.start_m, p.start_m + p.n_periods * p.wavelength_m
    if p.kind in ("dip", "bump"):
        return p.start_m, p.start_m + p.length_m
    if p.kind == "joint":
        return p.start_m - p.half_length_m, p.start_m + p.half_length_m
    if p.kind in ("random", "measured"):
        return path_begin_m, path_end_m
    return 0.0, 0.0


def rail_profile(p: ExcitationParams, s: np.ndarray) -> np.ndarray:
    """eta_r(s) of one variant on the grid s (track coordinate, m)."""
    if p.kind == "harmonic":
        return harmonic_profile(s, p)
    if p.kind == "dip":
        return cosine_defect(s, p.start_m, p.length_m, p.depth_m)
    if p.kind == "bump":
        return cosine_defect(s, p.start_m, p.length_m, -p.depth_m)
    if p.kind == "joint":
        return dipped_joint(s, p.start_m, p.angle_mrad, p.half_length_m)
    if p.kind == "random":
        lo, hi = random_band(p)
        return p.amplitude_scale * random_profile(spectrum(p.spectrum, p.psd_file), s, lo, hi, p.seed,
                                                  p.method, p.n_components)
    if p.kind == "measured":
        if not p.profile_file:
            raise RailbenchInputError("excitation.profile_file", p.profile_file, "required for kind = 'measured'")
        if p.band_min_wavelength_m > 0 and p.band_max_wavelength_m > 0 and p.band_min_wavelength_m >= p.band_max_wavelength_m:
            raise RailbenchInputError("excitation.band_min_wavelength_m", p.band_min_wavelength_m,
                                      f"allowed: < band_max_wavelength_m = {p.band_max_wavelength_m:g} m")
        return p.amplitude_scale * measured_profile(p.profile_file, s, p.profile_offset_m, p.detrend,
                                                    p.band_min_wavelength_m, p.band_max_wavelength_m)
    return np.zeros_like(s)


def wheel_deviation_function(w: WheelExcitationParams, radius_m: float):
    """dr(beta) for one wheel defect (radius deficit, m)."""
    if w.kind == "polygon":
        if not w.orders:
            raise RailbenchInputError("excitation.wheel.orders", list(w.orders), "at least one polygon order is required")
        amps = level_dB_to_amplitude_m(w.levels_dB) if w.levels_dB else np.array(w.amplitudes_m)
        if len(amps) != len(w.orders):
            field = "levels_dB" if w.levels_dB else "amplitudes_m"
            raise RailbenchInputError(f"excitation.wheel.{field}", list(amps),
                                      f"needs one value per order ({len(w.orders)} orders)")
        phases = w.phases_rad or (0.0,) * len(w.orders)
        if len(phases) != len(w.orders):
            raise RailbenchInputError("excitation.wheel.phases_rad", list(phases), "needs one phase per order")
        return lambda b: polygon_deviation(b, w.orders, amps, phases)
    if w.kind == "flat":
        if w.flat_length_m >= 2 * radius_m:
            raise RailbenchInputError("excitation.wheel.flat_length_m", w.flat_length_m,
                                      f"allowed: < 2 R = {2 * radius_m:g} m (a chord of the wheel)")
        if w.flat_shape == "new" and w.flat_depth_m > 0:
            implied = radius_m - math.sqrt(radius_m**2 - 0.25 * w.flat_length_m**2)
            raise RailbenchInputError("excitation.wheel.flat_depth_m", w.flat_depth_m,
                                      "allowed: 0 for a new flat, whose depth follows from its length "
                                      f"(here {implied:.4g} m)")
        if w.flat_depth_m >= radius_m:
            raise RailbenchInputError("excitation.wheel.flat_depth_m", w.flat_depth_m, f"allowed: < R = {radius_m:g} m")
        return lambda b: flat_deviation(b, radius_m, w.flat_length_m, w.flat_depth_m, w.flat_shape)
    if w.kind == "measured":
        if not w.profile_file:
            raise RailbenchInputError("excitation.wheel.profile_file", w.profile_file, "required for kind = 'measured'")
        return lambda b: measured_wheel_deviation(w.profile_file, b)
    return lambda b: np.zeros_like(np.asarray(b, dtype=float))


def wheel_tables(w: WheelExcitationParams | ExcitationParams, radius_m: float, n: int) -> tuple[np.ndarray, float]:
    """[4, n] eta_w over one revolution of rolled distance and the step ds (m). Accepts one wheel
    definition (applied to its ``wheels``) or a whole ExcitationParams (per-wheel definitions).
    The step is the same for every wheel: with the radius method the rolled circumference
    int r dbeta equals 2 pi R for zero-mean deviations (polygons); a flat shortens it by
    < 1e-5 relative, absorbed in the table's period."""
    if isinstance(w, WheelExcitationParams):
        defs = {j: (w if (w.kind != "none" and j in w.wheels) else None) for j in (1, 2, 3, 4)}
    else:
        defs = {j: w.wheel_definition(j) for j in (1, 2, 3, 4)}
    out = np.zeros((4, n))
    ds = 2 * math.pi * radius_m / (n - 1)
    for j, d in defs.items():
        if d is None:
            continue
        if len(d.wheel_phase_rad) != 4:
            raise RailbenchInputError("excitation.wheel.wheel_phase_rad", list(d.wheel_phase_rad),
                                      "needs 4 values (one per wheel)")
        base = wheel_deviation_function(d, radius_m)
        phase = d.wheel_phase_rad[j - 1]
        dev = (lambda f_, ph: (lambda b: f_(b + ph)))(base, phase)     # this wheel's own rotation
        if d.kind == "polygon" and d.table_points < 8 * max(d.orders):
            raise RailbenchInputError("excitation.wheel.table_points", d.table_points,
                                      f"allowed: >= {8 * max(d.orders)} (8 samples per wave of order {max(d.orders)})")
        if d.kind == "flat" and 2 * math.pi * radius_m / d.table_points > d.flat_length_m / 16:
            raise RailbenchInputError("excitation.wheel.table_points", d.table_points,
                                      f"allowed: >= {math.ceil(16 * 2 * math.pi * radius_m / d.flat_length_m)} "
                                      "(16 samples over the flat)")
        beta, _ = rolled_distance_to_angle(dev, radius_m, d.method, n)
        out[j - 1] = dev(beta)
    out[:, -1] = out[:, 0]    # exactly periodic
    return out, ds


def build_tables(variants: list[RunConfig], lead_wheel_x0_m: np.ndarray, path_begin_m: float,
                 path_end_m: float) -> ExcitationTables:
    """Sample every variant's excitation. The rail table shares the finest requested step; a
    random or measured profile covers the wheels' whole path [path_begin, path_end] (track
    coordinate), local defects only their own extent."""
    V = len(variants)
    exc = [c.excitation for c in variants]
    dx = min(auto_step_m(p) for p in exc)
    extents = [rail_extent_m(p, path_begin_m, path_end_m) for p in exc]
    n_x = max(2, max(int(math.ceil((e1 - e0) / dx)) + 3 for e0, e1 in extents))
    rail = np.zeros((V, n_x))
    x0 = np.zeros(V)
    done: dict[tuple, int] = {}                # the same excitation on the same grid: sampled once
    for v, (p, (e0, e1)) in enumerate(zip(exc, extents)):
        s0 = e0 - dx  # one zero sample before a local defect
        x0[v] = lead_wheel_x0_m[v] + s0
        key = (repr(p), s0)
        if key in done:                        # a fit's members share their excitation
            rail[v] = rail[done[key]]
            continue
        done[key] = v
        rail[v] = rail_profile(p, s0 + dx * np.arange(n_x))
    n_w = 2
    for p in exc:
        for j in (1, 2, 3, 4):
            d = p.wheel_definition(j)
            if d is not None:
                n_w = max(n_w, d.table_points + 1)
    wheel = np.zeros((V, 4, n_w))
    ds = np.zeros(V)
    for v, c in enumerate(variants):
        wheel[v], ds[v] = wheel_tables(c.excitation, c.contact.wheel_radius_m, n_w)
    return ExcitationTables(rail_m=rail, rail_x0_m=x0, dx_m=dx, wheel_m=wheel, wheel_ds_m=ds)


def rail_irregularity_at(tables: ExcitationTables, v: int, x_m: np.ndarray) -> np.ndarray:
    """Linear interpolation exactly as the kernel does it (zero outside the table)."""
    u = (np.asarray(x_m) - tables.rail_x0_m[v]) / tables.dx_m
    n = tables.rail_m.shape[1]
    i = np.floor(u).astype(int)
    inside = (u >= 0) & (i < n - 1)
    i = np.clip(i, 0, n - 2)
    fr = u - i
    val = tables.rail_m[v, i] * (1 - fr) + tables.rail_m[v, i + 1] * fr
    return np.where(inside, val, 0.0)


def wheel_irregularity_at(tables: ExcitationTables, v: int, s_m: float) -> np.ndarray:
    """[4] eta_w at rolled distance s, periodic linear interpolation as the kernel does it."""
    n = tables.wheel_m.shape[2]
    period_steps = n - 1
    u = s_m / tables.wheel_ds_m[v]
    u = u - math.floor(u / period_steps) * period_steps
    i = min(int(math.floor(u)), n - 2)
    fr = u - i
    return tables.wheel_m[v, :, i] * (1 - fr) + tables.wheel_m[v, :, i + 1] * fr


def resolve_paths(doc: dict, base: Path, repo_root: Path) -> None:
    """Make excitation file names absolute (relative to the config file, then the repository)."""
    exc = doc.get("excitation", {})
    if not isinstance(exc, dict):
        return                          # base_config names it: "excitation must be a table"
    items = [(exc, "psd_file", "excitation.psd_file"), (exc, "profile_file", "excitation.profile_file")]
    for key in ("wheel", "wheel_1", "wheel_2", "wheel_3", "wheel_4"):
        if isinstance(exc.get(key), dict):
            items.append((exc[key], "profile_file", f"excitation.{key}.profile_file"))
    for table, key, name in items:
        val = table.get(key)
        if isinstance(val, str) and val:
            from .resources import shipped
            for cand in (base / val, shipped(val), repo_root / val, Path(val)):
                if cand is not None and cand.is_file():
                    table[key] = str(cand.resolve())
                    break
            else:
                raise RailbenchInputError(name, val, "must name an existing file", f"looked in {base} and {repo_root}")
