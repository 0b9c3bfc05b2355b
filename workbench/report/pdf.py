"""The PDF: A4 portrait text pages drawn with matplotlib (wrapped titles, full tables), then every
figure on an A4 landscape page with its wrapped caption."""

from __future__ import annotations

import textwrap
from pathlib import Path


from .blocks import Bullets, Fig, Para, Pre, Section, Table, is_num


PAGE_W, PAGE_H = 8.27, 11.69       # A4 portrait [in]

MARGIN = 0.6                       # [in]


class _PdfText:
    def __init__(self, pdf):
        self.pdf = pdf
        self.fig = None
        self.y = 0.0
        self.pages = 0

    def _page(self):
        from matplotlib.figure import Figure
        self.fig = Figure(figsize=(PAGE_W, PAGE_H))
        self.y = PAGE_H - MARGIN

    def flush(self):
        if self.fig is not None:
            self.pdf.savefig(self.fig)
            self.pages += 1
            self.fig = None

    def line(self, text: str, size: float = 9.0, weight: str = "normal", family: str = "sans-serif",
             indent: float = 0.0, color: str = "black", style: str = "normal"):
        h = size * 1.45 / 72.0
        if self.fig is None or self.y - h < MARGIN:
            self.flush()
            self._page()
        self.fig.text((MARGIN + indent) / PAGE_W, self.y / PAGE_H, text, fontsize=size, fontweight=weight,
                      family=family, va="top", ha="left", color=color, style=style, parse_math=False)
        self.y -= h

    def gap(self, inches: float = 0.08):
        self.y -= inches

    def wrapped(self, text: str, size: float = 9.0, indent: float = 0.0, first: str = "", **kw):
        width = PAGE_W - 2 * MARGIN - indent
        chars = max(20, int(width * 72 / (size * (0.6 if kw.get("family") == "monospace" else 0.56))))
        lines = textwrap.wrap(text, chars - len(first), subsequent_indent=" " * len(first)) or [""]
        for i, ln in enumerate(lines):
            self.line((first if i == 0 else "") + ln, size=size, indent=indent, **kw)

    def table(self, t: Table, size: float = 6.5):
        if t.caption:
            self.wrapped(t.caption, size=8, style="italic", color="0.25")
        chars = int((PAGE_W - 2 * MARGIN) * 72 / (size * 0.6))
        maxw = max(12, chars // min(3, len(t.header)) - 2)
        cells = [[str(c) for c in r] for r in [t.header] + t.rows]
        cells = [[c if len(c) <= maxw else c[:maxw - 1] + "~" for c in r] for r in cells]
        widths = [max(len(r[j]) for r in cells) for j in range(len(t.header))]
        numeric = [all(is_num(r[j]) for r in t.rows) for j in range(len(t.header))]
        # split wide tables into column chunks, repeating the first column
        chunks, cur, used = [], [0], widths[0]
        for j in range(1, len(widths)):
            if used + 2 + widths[j] > chars and len(cur) > 1:
                chunks.append(cur)
                cur, used = [0], widths[0]
            cur.append(j)
            used += 2 + widths[j]
        chunks.append(cur)
        for cols in chunks:
            for i, r in enumerate(cells):
                txt = "  ".join(r[j].rjust(widths[j]) if numeric[j] else r[j].ljust(widths[j]) for j in cols).rstrip()
                self.line(txt, size=size, family="monospace", weight="bold" if i == 0 else "normal")
                if i == 0:
                    self.line("-" * min(chars, len(txt)), size=size, family="monospace")
            self.gap()


def _figure_page(pdf, b: Fig) -> None:
    """One figure on an A4 landscape page (every page of the PDF is A4): the figure's raster (drawn
    once for the report at workbench.report.blocks.FIG_DPI), scaled to fit inside the margins with its
    aspect kept, its number and caption wrapped below."""
    from matplotlib.figure import Figure
    img = b.rgba
    W, H = PAGE_H, PAGE_W                          # landscape
    cap = textwrap.wrap(f"Figure {b.number}: {b.caption}", 150)
    cap_h = (len(cap) * 9 * 1.4 / 72.0) + 0.15
    box_w, box_h = W - 2 * MARGIN, H - 2 * MARGIN - cap_h
    scale = min(box_w / img.shape[1], box_h / img.shape[0])
    w, h = img.shape[1] * scale, img.shape[0] * scale
    page = Figure(figsize=(W, H))
    ax = page.add_axes(((W - w) / 2 / W, (H - MARGIN - h) / H, w / W, h / H))
    ax.imshow(img, interpolation="antialiased")
    ax.set_axis_off()
    y = (H - MARGIN - h - 0.12) / H
    for ln in cap:
        page.text(MARGIN / W, y, ln, fontsize=9, va="top", color="0.2", parse_math=False)
        y -= 9 * 1.4 / 72.0 / H
    pdf.savefig(page)


def write_pdf(rf, sections: list[Section], path: Path) -> int:
    """Write the PDF; returns its page count."""
    from matplotlib.backends.backend_pdf import PdfPages
    with PdfPages(path, metadata={"Title": f"{rf.title}: railbench report", "Creator": "railbench"}) as pdf:
        w = _PdfText(pdf)
        w.line(rf.title, size=15, weight="bold")
        w.wrapped(f"railbench model-comparison report of {rf.path.name}, written from the HDF5 file alone.",
                  size=9, color="0.3")
        w.gap(0.15)
        figs = 0
        for s in sections:
            w.gap(0.1)
            w.line(s.title, size=12, weight="bold")
            w.gap(0.04)
            section_figs = [b for b in s.blocks if isinstance(b, Fig)]
            for b in s.blocks:
                if isinstance(b, Para):
                    w.wrapped(b.text)
                    w.gap(0.05)
                elif isinstance(b, Bullets):
                    for x in b.items:
                        w.wrapped(x, first="- ")
                    w.gap(0.05)
                elif isinstance(b, Table):
                    w.table(b)
                elif isinstance(b, Pre):
                    if b.caption:
                        w.wrapped(b.caption, size=8, style="italic", color="0.25")
                    for ln in b.text.splitlines():
                        w.wrapped(ln.replace("\t", "    "), size=7, family="monospace")
                    w.gap()
            if section_figs:
                w.wrapped("Figures of this section, on the pages that follow:", size=8, color="0.25")
                for b in section_figs:
                    w.wrapped(f"Figure {b.number}: {b.caption}", size=8, first="- ", color="0.25")
                w.flush()
                for b in section_figs:
                    _figure_page(pdf, b)
                    figs += 1
        w.flush()
        return w.pages + figs
