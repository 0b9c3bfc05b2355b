"""The report as data: sections of blocks (paragraphs, bullet lists, tables, preformatted text,
figures) that the HTML template and the PDF writer both lay out; number formatting shared by them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field


SECTION_TITLES = {
    "summary": "Summary",
    "paper": "The seed paper beside ours",
    "implications": "What the paper's numbers imply",
    "time-histories": "Time histories",
    "spectra": "Amplitude spectra",
    "receptance": "Track receptance",
    "bands": "Band levels and time-domain metrics",
    "differences": "Differences to the baseline",
    "variants": "Variants",
    "provenance": "Provenance",
}

OUTPUT_UNITS_HTML = {"m/s^2": "m/s²"}


@dataclass
class Para:
    text: str


@dataclass
class Bullets:
    items: list[str]


@dataclass
class Table:
    header: list[str]
    rows: list[list[str]]
    caption: str = ""


@dataclass
class Pre:
    text: str
    caption: str = ""


HTML_DPI = 110       # the size a figure takes on the HTML page [CSS px per inch of figure]
FIG_DPI = 150        # the one raster of each figure [px per inch]: PNG file, HTML image and PDF page


@dataclass
class Fig:
    name: str                      # file stem of the PNG
    figure: object                 # matplotlib.figure.Figure
    caption: str
    png: bytes = b""
    number: int = 0
    rgba: object = None            # [H, W, 4] uint8: the figure's one raster, drawn at FIG_DPI

    def html_width_px(self) -> int | None:
        """The raster's width on the HTML page [CSS px]: the figure's width at HTML_DPI (None
        before it is drawn)."""
        return None if self.rgba is None else round(self.rgba.shape[1] * HTML_DPI / FIG_DPI)


@dataclass
class Section:
    id: str
    blocks: list = field(default_factory=list)

    @property
    def title(self) -> str:
        return SECTION_TITLES[self.id]


def num(x, fmt: str = ".4g", scale: float = 1.0) -> str:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x)
    return f"{x * scale:{fmt}}" if math.isfinite(x) else "n/a"


def is_num(c: str) -> bool:
    if c in ("n/a", ""):
        return True
    try:
        float(c)
    except ValueError:
        return False
    return True


def sig(x, digits: int = 4) -> str:
    """``digits`` significant digits in fixed notation for 1e-3 <= |x| < 1e7, else scientific."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not math.isfinite(x):
        return "n/a"
    if x == 0:
        return "0"
    if 1e-3 <= abs(x) < 1e7:
        return f"{x:.{max(0, digits - 1 - math.floor(math.log10(abs(x))))}f}"
    return f"{x:.{digits - 1}e}"


def unit_html(u: str) -> str:
    return OUTPUT_UNITS_HTML.get(u, u)
