"""The [compare], [receptance] and [paper] tables of a study file as frozen dataclasses, checked
by the same validator as the physical parameters (workbench.inputs.params.build: names, types,
units, ranges and choices; unknown keys refused with a "did you mean"). Checks that need the
rest of the study (a baseline that must be a level of the model axis, a claim's metric, model and
case levels) stay in workbench.studies.study."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..analysis.compare import SIGNALS
from ..analysis.receptance import RECEPTANCE_MODELS, check_grid
from ..errors import RailbenchInputError
from ..inputs.params import build, f


@dataclass(frozen=True, kw_only=True)
class CompareSection:
    """How the study's variants are compared (workbench.analysis.compare.compare_file)."""

    baseline: str | None = f("-", "level of the model axis (or a variant label) the others are compared "
                             "against; absent: the first", None)
    model_axis: str = f("-", "study axis whose levels are the rail models compared", "rail")
    outputs: list[str] = f("-", "outputs compared in bands and third octaves", (), item=str, choices=tuple(SIGNALS))
    bands: dict = f("Hz", "extra named bands: name = [f1_Hz, f2_Hz], 0 <= f1 < f2", default_factory=dict)
    third_octave_Hz: list[float] = f("Hz", "[f_lo, f_hi] of the third-octave tables, 0 < f_lo < f_hi",
                                     (20.0, 2000.0), item=float, item_ge=0.0)
    wheel: int = f("1", "wheel whose signals are compared (1 = leading)", 1, ge=1, le=4)
    window: str = f("-", "spectral window", "hann", choices=("hann", "boxcar"))
    run_in_s: float = f("s", "the analysed record starts here: spectra, bands and time-domain metrics leave "
                        "out the start-up transient from the standing to the moving equilibrium", 0.0, ge=0.0, le=100.0)

    def __post_init__(self) -> None:
        tob = self.third_octave_Hz
        if len(tob) != 2 or not 0 < tob[0] < tob[1]:
            raise RailbenchInputError("compare.third_octave_Hz", list(tob),
                                      "must be [f_lo_Hz, f_hi_Hz] with 0 < f_lo < f_hi")
        for name, edges in self.bands.items():
            if (not isinstance(edges, list) or len(edges) != 2
                    or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                               for x in edges) or not 0 <= edges[0] < edges[1]):
                raise RailbenchInputError(f"compare.bands.{name}", edges, "must be [f1_Hz, f2_Hz] with 0 <= f1 < f2")


@dataclass(frozen=True, kw_only=True)
class ReceptanceSection:
    """The receptance of every rail level of the study (workbench.analysis.receptance)."""

    fmin_Hz: float = f("Hz", "lowest frequency", 20.0)
    fmax_Hz: float = f("Hz", "highest frequency", 2000.0)
    df_Hz: float = f("Hz", "step of the linear grid (unused with points_per_decade)", 5.0)
    points_per_decade: int = f("1", "points per decade of a log-spaced grid (0: the linear grid)", 0, ge=0)
    bays: int = f("1", "sleeper bays of the finite track", 60)
    models: list[str] = f("-", "rail models beside the study's own (e.g. 'reference')", (), item=str,
                          choices=RECEPTANCE_MODELS)

    def __post_init__(self) -> None:
        check_grid(self.fmin_Hz, self.fmax_Hz, self.df_Hz, self.bays,
                   ("receptance.fmin_Hz", "receptance.fmax_Hz", "receptance.df_Hz", "receptance.bays",
                    "receptance.points_per_decade"), self.points_per_decade)


@dataclass(frozen=True, kw_only=True)
class Claim:
    """One of the seed paper's reported figures ([[paper.claims]]), set beside ours in the report."""

    claim: str = f("-", "the paper's statement (text)")
    metric: str = f("-", "claim metric (workbench.analysis.compare.claim_metrics)")
    model: str | None = f("-", "level of the model axis the claim is about", None)
    baseline: str | None = f("-", "level it is compared against (kind = 'change')", None)
    case: dict = f("-", "levels of the other axes: axis = level", default_factory=dict)
    kind: str = f("-", "'change': percent change against the baseline; 'value': the value itself", "change",
                  choices=("change", "value"))
    paper: float | None = f("-", "the paper's number (percent for a change, the metric's unit for a value)", None)
    expect: str | None = f("-", "expected direction", None, choices=("increase", "decrease", "close"))
    tolerance: float | None = f("-", "agreement tolerance (percentage points or relative)", None, ge=0)
    min_effect: float | None = f("-", "smallest change that counts as an effect [%]", None, ge=0)
    frequency_Hz: float | None = f("Hz", "frequency of metric force_amplitude_N", None, gt=0)
    unit: str | None = f("-", "unit of the paper's value", None)
    reason: str | None = f("-", "why ours may differ", None)
    paper_text: str | None = f("-", "the paper's wording of the figure", None)


@dataclass(frozen=True, kw_only=True)
class PaperSection:
    """The seed paper's reported figures."""

    note: str = f("-", "note shown above the claims table", "")
    claims: tuple = f("-", "the claims", (), item=Claim)


def build_section(cls: type, doc: Any, where: str):
    """A section dataclass from its TOML table (None: the defaults)."""
    return build(cls, {} if doc is None else doc, where)
