"""Physical and numerical parameters: frozen, keyword-only dataclasses in SI units.

Every field carries its unit and allowed range in ``field(metadata=...)``; the unit travels into
the HDF5 attributes. Parameter sets live in TOML files under ``data/``; variants are made with
:func:`dataclasses.replace` (see :func:`with_override`), never by mutation.

Conventions (see docs/model.md): vertical coordinates positive *downward*, x along the track in
the direction of travel, pitch angles positive nose-up (a point at longitudinal offset ``a``,
positive forward, of a body with bounce Z and pitch β moves by ``Z - a*β``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from ..errors import RailbenchInputError


# Physical ceilings of fields that state no upper bound of their own, per unit: far above any
# railway vehicle or track (the heaviest locomotive is ~2e5 kg, the stiffest rail pads ~2e9 N/m)
# but low enough that the set-up stays well conditioned in double precision (a pad of 1e30 N/m
# made the static solve fail). docs/reliability.md lists them.
UNIT_CEILINGS = {"kg": 1e7, "kg*m^2": 1e9, "N/m": 1e12, "N*s/m": 1e10, "N/m^2": 1e14, "N*s/m^2": 1e12,
                 "m": 1e5, "m/s^2": 1e3, "Hz": 1e6, "-": 1e9}


def _meta(unit: str, doc: str, *, gt: float | None = None, ge: float | None = None,
          le: float | None = None, lt: float | None = None, choices: tuple | None = None,
          item: type | None = None, item_ge: float | None = None, item_le: float | None = None) -> dict:
    ceiling = UNIT_CEILINGS.get(unit) if le is None and lt is None and not choices else None
    return {"ceiling": ceiling, "unit": unit, "doc": doc, "gt": gt, "ge": ge, "le": le, "lt": lt, "choices": choices,
            "item": item, "item_ge": item_ge, "item_le": item_le}


def f(unit: str, doc: str, default: Any = dataclasses.MISSING, *, default_factory: Any = dataclasses.MISSING,
      **limits) -> Any:
    """A dataclass field with unit, description and allowed range (``item``: the element type of a
    list, a dataclass for a list of tables; ``choices`` of a list apply to each element)."""
    if default_factory is not dataclasses.MISSING:
        return field(default_factory=default_factory, metadata=_meta(unit, doc, **limits))
    if default is dataclasses.MISSING:
        return field(metadata=_meta(unit, doc, **limits))
    return field(default=default, metadata=_meta(unit, doc, **limits))


def allowed_text(meta: dict) -> str:
    if meta.get("choices"):
        return "allowed: one of " + ", ".join(repr(c) for c in meta["choices"])
    parts = []
    if meta.get("gt") is not None:
        parts.append(f"> {meta['gt']:g}")
    if meta.get("ge") is not None:
        parts.append(f">= {meta['ge']:g}")
    if meta.get("lt") is not None:
        parts.append(f"< {meta['lt']:g}")
    if meta.get("le") is not None:
        parts.append(f"<= {meta['le']:g}")
    unit = meta.get("unit", "")
    rng = " and ".join(parts) if parts else "any value"
    return f"allowed: {rng}" + (f" [{unit}]" if unit and unit != "-" else "")


# --------------------------------------------------------------------------------------------
# Vehicle (seed Table 1 as printed: full-vehicle masses and inertias, per-side springs/dampers)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class VehicleParams:
    """10-DOF vertical vehicle. Masses are for the *whole* vehicle (seed Table 1); suspension
    values are *per side* (primary: per axle box, secondary: per bogie side). The model puts one
    rail under half the vehicle: it uses half of every mass and inertia with the per-side
    springs and dampers, which is exact for a laterally symmetric vehicle on symmetric track."""

    car_body_mass_kg: float = f("kg", "car body mass M_c, whole vehicle", gt=0)
    car_body_pitch_inertia_kg_m2: float = f("kg*m^2", "car body pitch inertia J_c, whole vehicle", gt=0)
    bogie_mass_kg: float = f("kg", "bogie frame mass M_t, one bogie", gt=0)
    bogie_pitch_inertia_kg_m2: float = f("kg*m^2", "bogie pitch inertia J_t, one bogie", gt=0)
    wheelset_mass_kg: float = f("kg", "wheelset mass M_w, one wheelset", gt=0)
    primary_stiffness_N_per_m: float = f("N/m", "primary vertical stiffness K_pz per axle box", gt=0)
    primary_damping_N_s_per_m: float = f("N*s/m", "primary vertical damping C_pz per axle box", ge=0)
    secondary_stiffness_N_per_m: float = f("N/m", "secondary vertical stiffness K_sz per bogie side", gt=0)
    secondary_damping_N_s_per_m: float = f("N*s/m", "secondary vertical damping C_sz per bogie side", ge=0)
    bogie_semi_spacing_m: float = f("m", "half distance between bogie centres l_c", gt=0)
    wheelset_semi_spacing_m: float = f("m", "half wheelbase of a bogie l_t", gt=0)
    gravity_m_per_s2: float = f("m/s^2", "gravitational acceleration", 9.81, gt=0)


# --------------------------------------------------------------------------------------------
# Track supports (Zhai's discrete three-layer support, per rail seat)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class TrackParams:
    """Discrete supports at spacing l_s, values per rail seat (one rail).

    Layers: 3 = pad - sleeper - ballast block - subgrade (Zhai), with shear coupling between
    neighbouring ballast blocks; 2 = pad - sleeper - ballast spring to rigid ground (ballast
    mass, shear and subgrade unused); 1 = pad to rigid ground (sleeper fixed)."""

    sleeper_spacing_m: float = f("m", "sleeper (support) spacing l_s", gt=0.1, le=2.0)
    support_layers: int = f("-", "number of support layers", 3, choices=(1, 2, 3))
    pad_stiffness_N_per_m: float = f("N/m", "rail pad vertical stiffness k_p", gt=0)
    pad_damping_N_s_per_m: float = f("N*s/m", "rail pad vertical damping c_p", ge=0)
    sleeper_mass_kg: float = f("kg", "sleeper mass per rail seat (half sleeper) M_s", gt=0)
    ballast_mass_kg: float = f("kg", "vibrating ballast mass per rail seat M_b", gt=0)
    ballast_stiffness_N_per_m: float = f("N/m", "ballast vertical stiffness K_b", gt=0)
    ballast_damping_N_s_per_m: float = f("N*s/m", "ballast vertical damping C_b", ge=0)
    ballast_shear_stiffness_N_per_m: float = f("N/m", "shear stiffness between adjacent ballast blocks K_w", ge=0)
    ballast_shear_damping_N_s_per_m: float = f("N*s/m", "shear damping between adjacent ballast blocks C_w", ge=0)
    subgrade_stiffness_N_per_m: float = f("N/m", "subgrade stiffness K_f", gt=0)
    subgrade_damping_N_s_per_m: float = f("N*s/m", "subgrade damping C_f", ge=0)


# --------------------------------------------------------------------------------------------
# Rail
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class BeamSection:
    """One Timoshenko beam layer (whole rail, rail head or rail foot)."""

    youngs_modulus_Pa: float = f("Pa", "Young's modulus E", gt=1e9, lt=1e13)
    poisson_ratio: float = f("-", "Poisson's ratio nu (gives G = E / (2 (1 + nu)))", 0.3, ge=0.0, lt=0.5)
    density_kg_per_m3: float = f("kg/m^3", "material density rho (mass per length is m = rho*A)", gt=100, lt=1e5)
    area_m2: float = f("m^2", "cross-section area A", gt=0, lt=1.0)
    second_moment_m4: float = f("m^4", "second moment of area about the horizontal axis I", gt=0, lt=1.0)
    shear_coefficient: float = f("-", "Timoshenko shear coefficient kappa", gt=0, le=1.0)

    @property
    def shear_modulus_Pa(self) -> float:
        return self.youngs_modulus_Pa / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def mass_per_length_kg_per_m(self) -> float:
        return self.density_kg_per_m3 * self.area_m2

    @property
    def bending_stiffness_N_m2(self) -> float:
        return self.youngs_modulus_Pa * self.second_moment_m4

    @property
    def shear_stiffness_N(self) -> float:
        return self.shear_coefficient * self.shear_modulus_Pa * self.area_m2

    @property
    def rotary_inertia_kg_m(self) -> float:
        return self.density_kg_per_m3 * self.second_moment_m4


@dataclass(frozen=True, kw_only=True)
class WebParams:
    """Elastic web joining rail head and rail foot (double Timoshenko beam).

    ``continuous``: a distributed layer, force per length k_web (w_h - w_f) + c_web (w_h' - w_f')
    (double-beam literature). ``discrete``: the seed's eq. 15 read literally, springs between head
    and foot only at the sleepers, each carrying the web of one bay: k = k_web * l_s."""

    kind: str = f("-", "web model", "continuous", choices=("continuous", "discrete"))
    stiffness_N_per_m2: float = f("N/m^2", "web stiffness per metre of rail k_web", gt=0)
    damping_N_s_per_m2: float = f("N*s/m^2", "web damping per metre of rail c_web", ge=0)


MODEL_NAMES = ("modal-timoshenko", "modal-double-timoshenko", "fe-timoshenko", "fe-double-timoshenko", "fe-euler")
SINGLE_MODELS = ("modal-timoshenko", "fe-timoshenko", "fe-euler")


@dataclass(frozen=True, kw_only=True)
class RailParams:
    """Rail model. Single beam: ``section``. Double beam: ``head`` (wheels act on it) and ``foot``
    (pads act on it) joined by ``web``. The rail is simply supported at x = 0 and x = L."""

    model: str = f("-", "rail model name", choices=MODEL_NAMES)
    section: BeamSection | None = None
    head: BeamSection | None = None
    foot: BeamSection | None = None
    web: WebParams | None = None
    modal_damping_ratio: float = f("-", "viscous damping ratio of each bending mode", 0.0, ge=0.0, lt=1.0)
    cutoff_frequency_Hz: float = f("Hz", "keep modes whose flexural frequency is below this", 3000.0, gt=10.0, le=50000.0)
    n_modes: int = f("-", "number of modes per beam layer (0 = chosen from cutoff and length)", 0, ge=0, le=20000)
    length_m: float = f("m", "rail length L (0 = chosen from the run distance)", 0.0, ge=0.0, le=20000.0)
    end_margin_m: float = f("m", "rail beyond the wheels at both ends when L is chosen (>= 3 m keeps the wheels "
                            "off the pinned rail ends)", 10.0, ge=3.0, le=1000.0)
    elements_per_bay: int = f("-", "FE rails: node intervals per sleeper bay (even; 'spectral4': a multiple of 8, "
                              "one order-4 element per 4 intervals)", 8, ge=2, le=64)
    fe_element: str = f("-", "FE Timoshenko rails: 'iie' (two-node element with interdependent interpolation) or "
                        "'spectral4' (order-4 spectral element on Gauss-Lobatto-Legendre nodes, diagonal mass; "
                        "converges much faster in dynamics, docs/model.md)", "spectral4", choices=("iie", "spectral4"))
    rotation_condensation_factor: float = f(
        "-", "modes whose rotation (second-spectrum) frequency exceeds this times the cutoff "
        "have their rotary inertia dropped (rotation statically condensed)", 4.0, gt=1.0)

    @property
    def layers(self) -> tuple[BeamSection, ...]:
        if self.model in SINGLE_MODELS:
            return (self.section,)
        return (self.head, self.foot)

    @property
    def n_layers(self) -> int:
        return 1 if self.model in SINGLE_MODELS else 2

    @property
    def is_fe(self) -> bool:
        return self.model.startswith("fe-")


@dataclass(frozen=True, kw_only=True)
class ContactParams:
    """Hertz wheel-rail contact F = (delta / G)^1.5 for delta > 0 (Zhai's form)."""

    tread: str = f("-", "tread profile for the contact constant", "worn", choices=("worn", "conical"))
    wheel_radius_m: float = f("m", "nominal rolling radius R", 0.43, gt=0.1, lt=1.0)
    contact_constant_m_per_N2_3: float = f(
        "m/N^(2/3)", "Hertz constant G (0 = from tread and radius)", 0.0, ge=0.0, lt=1e-6)
    residual_flexibility: bool = f(
        "-", "add the quasi-static compliance of the truncated rail modes in series with Hertz", True)

    @property
    def G_m_per_N2_3(self) -> float:
        """G = 3.86 R^-0.115 1e-8 (worn) or 4.57 R^-0.149 1e-8 (conical), R in m [Zhai]."""
        if self.contact_constant_m_per_N2_3 > 0.0:
            return self.contact_constant_m_per_N2_3
        R = self.wheel_radius_m
        if self.tread == "worn":
            return 3.86 * R ** -0.115 * 1e-8
        return 4.57 * R ** -0.149 * 1e-8


RAIL_EXCITATIONS = ("smooth", "harmonic", "dip", "bump", "joint", "random", "measured")
SPECTRA = ("china-tbt3352", "german-low", "german-high", "fra-1", "fra-2", "fra-3", "fra-4", "fra-5", "fra-6",
           "table")


@dataclass(frozen=True, kw_only=True)
class WheelExcitationParams:
    """Wheel out-of-roundness, a function of the wheel rotation angle beta (radius deficit
    dr(beta) > 0 lowers the wheel centre). ``polygon``: dr = sum_n A_n sin(n beta + beta0_n);
    ``flat``: a wheel flat (new chord or rounded haversine) centred at beta = 0; ``measured``:
    radius deviation vs angle from a CSV. ``[excitation.wheel]`` applies to the wheels listed in
    ``wheels`` (1 = leading), each rotated by its ``wheel_phase_rad`` at t = 0;
    ``[excitation.wheel_1]`` .. ``[excitation.wheel_4]`` give one wheel its own definition. ``method``: ``equivalent`` (beta = s / R,
    the deviation as an equivalent irregularity under that wheel) or ``radius`` (rolling on the
    instantaneous radius, beta advanced by omega dt with omega = v / r(beta), seed eq. 20)."""

    kind: str = f("-", "wheel excitation kind", "none", choices=("none", "polygon", "flat", "measured"))
    wheels: list[int] = f("-", "wheels carrying the defect (1..4)", (1, 2, 3, 4), item=int, item_ge=1, item_le=4)
    method: str = f("-", "how the deviation enters the contact", "equivalent", choices=("equivalent", "radius"))
    orders: list[int] = f("-", "polygon orders n", (), item=int, item_ge=1, item_le=200)
    amplitudes_m: list[float] = f("m", "polygon amplitudes A_n (one per order)", (), item=float, item_ge=0.0, item_le=0.01)
    levels_dB: list[float] = f("dB re 1 um", "polygon roughness levels (replace amplitudes_m when given)", (), item=float, item_ge=-60.0, item_le=80.0)
    phases_rad: list[float] = f("rad", "polygon phases beta0_n (default 0)", (), item=float)
    wheel_phase_rad: list[float] = f("rad", "rotation angle of each wheel at t = 0 (4 values)", (0.0, 0.0, 0.0, 0.0), item=float)
    flat_length_m: float = f("m", "wheel flat length", 0.05, gt=0.0, le=0.3)
    flat_depth_m: float = f("m", "wheel flat depth (0 = from length and radius)", 0.0, ge=0.0, le=0.01)
    flat_shape: str = f("-", "wheel flat shape", "new", choices=("new", "rounded"))
    profile_file: str = f("-", "CSV of radius deviation vs angle ('angle [deg], radius_deviation [mm]')", "")
    table_points: int = f("-", "samples per wheel revolution", 4096, ge=64, le=1000000)


@dataclass(frozen=True, kw_only=True)
class ExcitationParams:
    """Vertical irregularity input on the rail, eta(s) positive downward (a depression), s the
    track coordinate measured from the leading wheel's start position.

    ``smooth``: none. ``harmonic``: eta = (depth/2)(1 - cos(2 pi (s - start)/wavelength)) on
    start <= s <= start + n wavelength. ``dip`` / ``bump``: one such cosine of ``length_m``,
    depth / height ``depth_m``. ``joint``: dipped joint at ``start_m``, total angle ``angle_mrad``,
    slopes ``half_length_m`` long. ``random``: a seeded sample of ``spectrum`` between
    ``min_wavelength_m`` and ``max_wavelength_m``. ``measured``: ``profile_file`` resampled,
    optionally detrended and band-passed. Wheel out-of-roundness in ``[excitation.wheel]``."""

    kind: str = f("-", "rail excitation kind", "smooth", choices=RAIL_EXCITATIONS)
    wavelength_m: float = f("m", "harmonic wavelength", 0.1, gt=1e-3, le=100.0)
    depth_m: float = f("m", "harmonic / dip depth, bump height (peak to trough)", 0.2e-3, ge=0.0, le=0.05)
    start_m: float = f("m", "start of the harmonic, dip or bump (joint position) ahead of the leading wheel", 1.0, ge=0.0)
    n_periods: int = f("-", "number of harmonic periods", 1, ge=1, le=100000)
    length_m: float = f("m", "length of a dip or bump", 1.0, gt=1e-3, le=100.0)
    angle_mrad: float = f("mrad", "total angle of a dipped joint", 10.0, ge=0.0, le=100.0)
    half_length_m: float = f("m", "length of each slope of a dipped joint", 0.5, gt=1e-3, le=20.0)
    spectrum: str = f("-", "irregularity spectrum for kind = random", "china-tbt3352", choices=SPECTRA)
    psd_file: str = f("-", "PSD table (CSV) for spectrum = table", "")
    min_wavelength_m: float = f("m", "shortest wavelength of the random sample (0 = spectrum's own)", 0.0, ge=0.0, le=1000.0)
    max_wavelength_m: float = f("m", "longest wavelength of the random sample (0 = spectrum's own)", 0.0, ge=0.0, le=10000.0)
    extrapolate: bool = f("-", "allow wavelengths outside the spectrum's defined range", False)
    method: str = f("-", "random sample synthesis", "harmonic", choices=("harmonic", "ifft"))
    n_components: int = f("-", "harmonics of the superposition method", 2000, ge=10, le=200000)
    amplitude_scale: float = f("-", "factor on the random or measured profile", 1.0, ge=0.0, le=100.0)
    profile_file: str = f("-", "measured profile CSV ('position [m], irregularity [mm]')", "")
    profile_offset_m: float = f("m", "track coordinate of the file's first position", -30.0)
    detrend: bool = f("-", "remove a linear trend from the measured profile", False)
    band_min_wavelength_m: float = f("m", "band-pass of the measured profile: shortest wavelength (0 = none)", 0.0, ge=0.0)
    band_max_wavelength_m: float = f("m", "band-pass of the measured profile: longest wavelength (0 = none)", 0.0, ge=0.0)
    table_step_m: float = f("m", "spatial step of the irregularity table (0 = automatic)", 0.0, ge=0.0, le=0.1)
    seed: int = f("-", "random seed (stored with the result)", 0, ge=0, le=2**63 - 1)
    wheel: WheelExcitationParams = dataclasses.field(default_factory=WheelExcitationParams)
    # per-wheel definitions: when their kind is not 'none' they replace [excitation.wheel] for that wheel
    wheel_1: WheelExcitationParams = dataclasses.field(default_factory=WheelExcitationParams)
    wheel_2: WheelExcitationParams = dataclasses.field(default_factory=WheelExcitationParams)
    wheel_3: WheelExcitationParams = dataclasses.field(default_factory=WheelExcitationParams)
    wheel_4: WheelExcitationParams = dataclasses.field(default_factory=WheelExcitationParams)

    def wheel_definition(self, j: int) -> WheelExcitationParams | None:
        """The out-of-roundness of wheel j (1..4): its own [excitation.wheel_j] if given, else the
        common [excitation.wheel] when it lists j, else None (a round wheel)."""
        own = getattr(self, f"wheel_{j}")
        if own.kind != "none":
            return own
        if self.wheel.kind != "none" and j in self.wheel.wheels:
            return self.wheel
        return None


@dataclass(frozen=True, kw_only=True)
class RunParams:
    """Time integration and output."""

    speed_m_per_s: float = f("m/s", "vehicle speed", ge=0.0, le=200.0)
    duration_s: float = f("s", "simulated time", gt=0.0, le=100.0)
    time_step_s: float = f("s", "integration step (0 = automatic: 80 % of the stability limit)", 0.0, ge=0.0, le=1e-2)
    output_rate_Hz: float = f("Hz", "output sample rate (rounded so that it divides 1/time step)", 10000.0, gt=0.0)
    output_filter: str = f("-", "output samples: 'mean' = centred box average over each output interval (anti-alias: "
                           "zeros at every multiple of the output rate), 'sample' = instantaneous values", "mean",
                           choices=("mean", "sample"))
    alpha: float = f("-", "Zhai integration parameter psi (alpha)", 0.5, gt=0.0, le=1.0)
    beta: float = f("-", "Zhai integration parameter phi (beta)", 0.5, gt=0.0, le=1.0)
    stability_safety: float = f("-", "largest allowed share of the stability limit", 0.95, gt=0.0, le=1.0)
    observation_position_m: float = f(
        "m", "track coordinate of the observation bay (from the leading wheel start; "
        "negative = middle of the leading wheel's path)", -1.0)
    chunk_steps: int = f("-", "time steps per kernel launch", 2000, ge=1)


@dataclass(frozen=True, kw_only=True)
class RunConfig:
    """Everything one variant needs."""

    label: str
    vehicle: VehicleParams
    track: TrackParams
    rail: RailParams
    contact: ContactParams
    excitation: ExcitationParams
    run: RunParams


# --------------------------------------------------------------------------------------------
# Validation and construction from plain dictionaries (TOML)
# --------------------------------------------------------------------------------------------
def check_value(path: str, value: Any, fld: dataclasses.Field) -> Any:
    """Coerce and range-check one value; raise RailbenchInputError naming path, value and range."""
    meta = fld.metadata
    typ = fld.type if isinstance(fld.type, str) else getattr(fld.type, "__name__", str(fld.type))
    if typ.endswith(" | None"):                      # optional: absent in the file, else checked as the type
        if value is None:
            return None
        typ = typ[:-len(" | None")]
    if typ.startswith("dict"):
        if not isinstance(value, dict):
            raise RailbenchInputError(path, value, "must be a table")
        return value
    if typ.startswith("list[") and meta.get("item") is str:
        if not isinstance(value, (list, tuple)) or not all(isinstance(x, str) for x in value):
            raise RailbenchInputError(path, value, "must be a list of strings"
                                      + ("; " + allowed_text(meta) if meta.get("choices") else ""))
        for x in value:
            if meta.get("choices") and x not in meta["choices"]:
                raise RailbenchInputError(path, x, allowed_text(meta))
        return tuple(value)
    if typ.startswith("list["):
        if not isinstance(value, (list, tuple)):
            raise RailbenchInputError(path, value, "must be a list")
        item = meta.get("item")
        out = []
        for i, x in enumerate(value):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise RailbenchInputError(f"{path}[{i}]", x, f"must be {'an integer' if item is int else 'a number'}")
            if isinstance(x, float) and not math.isfinite(x):
                raise RailbenchInputError(f"{path}[{i}]", x, "must be finite")
            if item is int and isinstance(x, float) and x != int(x):
                raise RailbenchInputError(f"{path}[{i}]", x, "must be an integer")
            x = item(x)
            lo, hi = meta.get("item_ge"), meta.get("item_le")
            if (lo is not None and x < lo) or (hi is not None and x > hi):
                rng = " .. ".join("-inf" if a is None and j == 0 else "inf" if a is None else f"{a:g}"
                                  for j, a in enumerate((lo, hi)))
                raise RailbenchInputError(f"{path}[{i}]", x, f"allowed: {rng} [{meta.get('unit', '-')}]")
            out.append(x)
        return tuple(out)
    if typ in ("float", "int") and meta.get("ceiling") is not None:
        meta = {**meta, "le": meta["ceiling"]}             # numbers: the unit's physical ceiling
    if typ in ("float",):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise RailbenchInputError(path, value, "must be a number; " + allowed_text(meta), "not numeric")
        value = float(value)
        if not math.isfinite(value):
            raise RailbenchInputError(path, value, allowed_text(meta), "not finite")
    elif typ == "int":
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or (isinstance(value, float) and (not math.isfinite(value) or value != int(value)))):
            raise RailbenchInputError(path, value, "must be an integer; " + allowed_text(meta))
        value = int(value)
    elif typ == "bool":
        if not isinstance(value, bool):
            raise RailbenchInputError(path, value, "must be true or false")
    elif typ == "str":
        if not isinstance(value, str):
            raise RailbenchInputError(path, value, "must be a string; " + allowed_text(meta))
    if meta.get("choices") and value not in meta["choices"]:
        raise RailbenchInputError(path, value, allowed_text(meta))
    for key, ok in (("gt", lambda a, b: a > b), ("ge", lambda a, b: a >= b),
                    ("lt", lambda a, b: a < b), ("le", lambda a, b: a <= b)):
        lim = meta.get(key)
        if lim is not None and not ok(value, lim):
            raise RailbenchInputError(path, value, allowed_text(meta))
    return value


SECTION_TYPES = {
    "vehicle": VehicleParams, "track": TrackParams, "rail": RailParams,
    "contact": ContactParams, "excitation": ExcitationParams, "run": RunParams,
}
NESTED_TYPES = {("rail", "section"): BeamSection, ("rail", "head"): BeamSection,
                ("rail", "foot"): BeamSection, ("rail", "web"): WebParams,
                ("excitation", "wheel"): WheelExcitationParams,
                **{("excitation", f"wheel_{j}"): WheelExcitationParams for j in (1, 2, 3, 4)}}


def build(cls: type, data: dict, path: str) -> Any:
    """Build a frozen dataclass from a dict, checking names, types and ranges."""
    if not isinstance(data, dict):
        raise RailbenchInputError(path, data, "must be a table")
    fields = {fl.name: fl for fl in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        import difflib
        name = unknown[0]
        close = difflib.get_close_matches(name, list(fields), n=1)
        hint = f"did you mean {close[0]!r}?" if close else ""
        raise RailbenchInputError(f"{path}.{name}", data[name],
                                  "unknown field; allowed fields: " + ", ".join(sorted(fields)), hint)
    kwargs = {}
    for name, fl in fields.items():
        item = fl.metadata.get("item")
        if dataclasses.is_dataclass(item) and name in data:          # a list of tables
            rows = data[name]
            if not isinstance(rows, list):
                raise RailbenchInputError(f"{path}.{name}", rows, f"must be an array of tables [[{path}.{name}]]")
            kwargs[name] = tuple(build(item, r, f"{path}.{name}[{i}]") for i, r in enumerate(rows))
            continue
        sub = NESTED_TYPES.get((path.split(".")[-1], name))
        if sub is not None:
            if name in data:
                kwargs[name] = build(sub, data[name], f"{path}.{name}")
            continue
        if name not in data:
            if fl.default is dataclasses.MISSING and fl.default_factory is dataclasses.MISSING:
                raise RailbenchInputError(f"{path}.{name}", None,
                                          "missing required field; " + allowed_text(fl.metadata))
            continue
        kwargs[name] = check_value(f"{path}.{name}", data[name], fl)
    obj = cls(**kwargs)
    if cls is RailParams:
        _check_rail(obj, path)
    return obj


def _check_rail(rail: RailParams, path: str) -> None:
    if rail.model in SINGLE_MODELS:
        if rail.section is None:
            raise RailbenchInputError(f"{path}.section", None,
                                      f"missing section: model {rail.model!r} needs [rail.section]")
    else:
        for part in ("head", "foot", "web"):
            if getattr(rail, part) is None:
                raise RailbenchInputError(f"{path}.{part}", None,
                                          f"missing section: model {rail.model!r} needs [rail.{part}]")
    # every rail, modal ones too: `railbench receptance` builds FE rails (single and double) from the fields
    if rail.elements_per_bay % 2:
        raise RailbenchInputError(f"{path}.elements_per_bay", rail.elements_per_bay,
                                  "allowed: an even number (sleepers sit at bay centres, which must be nodes)")
    if rail.fe_element == "spectral4" and rail.model != "fe-euler":
        # also for modal rails: `railbench receptance` builds FE Timoshenko rails from their fields
        if rail.elements_per_bay % 8:
            raise RailbenchInputError(f"{path}.elements_per_bay", rail.elements_per_bay,
                                      "allowed with fe_element = 'spectral4': a multiple of 8 (an even number of "
                                      "order-4 elements per bay, so that the sleeper at the bay centre is a node; "
                                      "fe_element = 'iie' takes any even number)")


def to_dict(obj: Any) -> Any:
    """Dataclass -> plain dict (None entries dropped), suitable for TOML/JSON."""
    if dataclasses.is_dataclass(obj):
        out = {}
        for fl in dataclasses.fields(obj):
            val = getattr(obj, fl.name)
            if val is None:
                continue
            out[fl.name] = to_dict(val)
        return out
    if isinstance(obj, (list, tuple)) and any(dataclasses.is_dataclass(x) for x in obj):
        return [to_dict(x) for x in obj]
    return obj


def field_unit(obj: Any, dotted: str) -> str:
    """Unit of a dotted field path inside a RunConfig (e.g. 'track.pad_stiffness_N_per_m')."""
    parts = dotted.split(".")
    cur = obj
    for p in parts[:-1]:
        cur = getattr(cur, p)
    for fl in dataclasses.fields(cur):
        if fl.name == parts[-1]:
            return fl.metadata.get("unit", "-") if fl.metadata else "-"
    return "-"


def with_override(cfg: RunConfig, dotted: str, value: Any) -> RunConfig:
    """A new RunConfig with one field replaced (checked like TOML input)."""
    parts = dotted.split(".")
    if parts[0] not in SECTION_TYPES:
        raise RailbenchInputError(dotted, value, "unknown section; allowed: " + ", ".join(SECTION_TYPES))

    def rec(obj: Any, names: list[str], prefix: str) -> Any:
        fields = {fl.name: fl for fl in dataclasses.fields(obj)}
        name = names[0]
        if name not in fields:
            raise RailbenchInputError(f"{prefix}.{name}", value,
                                      "unknown field; allowed fields: " + ", ".join(sorted(fields)))
        if len(names) == 1:
            if dataclasses.is_dataclass(getattr(obj, name)) or (prefix.endswith("rail") and name in ("section", "head", "foot", "web")) \
                    or (prefix.endswith("excitation") and name.startswith("wheel")):
                raise RailbenchInputError(f"{prefix}.{name}", value, "is a table; override one of its fields")
            return dataclasses.replace(obj, **{name: check_value(f"{prefix}.{name}", value, fields[name])})
        child = getattr(obj, name)
        if child is None:
            raise RailbenchInputError(f"{prefix}.{name}", None, "missing section for this rail model")
        return dataclasses.replace(obj, **{name: rec(child, names[1:], f"{prefix}.{name}")})

    if len(parts) < 2:
        raise RailbenchInputError(dotted, value, "override path must be section.field")
    new_section = rec(getattr(cfg, parts[0]), parts[1:], parts[0])
    new = dataclasses.replace(cfg, **{parts[0]: new_section})
    if parts[0] == "rail":
        _check_rail(new.rail, "rail")
    return new
