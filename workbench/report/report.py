"""Model-comparison report from a result file alone: a self-contained HTML page (figures embedded
as base64 PNG, inline CSS, no external resources) and a PDF with the same content.

The report reads the HDF5 file only through ``workbench.schema.results.load`` and computes every table
with ``workbench.analysis.compare.compare_file``; nothing else is needed to rebuild it. Sections, in order
(``<section id=...>``; a section without data is left out, except summary, variants and
provenance)::

    summary, paper, time-histories, spectra, receptance, bands, differences, variants, provenance"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path


from ..errors import RailbenchInputError
from .blocks import FIG_DPI, Fig
from .content import build_sections
from .html import render_html
from .pdf import write_pdf


def render_rgba(figure, dpi: float):
    """The figure drawn by Agg at ``dpi`` (its layout engine run in this draw): [H, W, 4] uint8 RGBA,
    the pixels ``figure.savefig(format="png", dpi=dpi)`` writes."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    canvas = FigureCanvasAgg(figure)
    figure.set_dpi(dpi)
    canvas.draw()
    return np.array(canvas.buffer_rgba(), copy=True)


def png_bytes(rgba, dpi: float) -> bytes:
    """PNG file of an [H, W, 4] uint8 raster with its resolution (``dpi``) in the pHYs chunk."""
    from PIL import Image
    buf = io.BytesIO()
    Image.fromarray(rgba, "RGBA").save(buf, format="png", dpi=(dpi, dpi))
    return buf.getvalue()


def write_report(h5_path: str | Path, out_dir: str | Path, overwrite: bool = False,
                 joint_fits: Sequence[str | Path] | None = None) -> dict:
    """Write ``<out_dir>/<stem>.html``, ``<out_dir>/<stem>.pdf`` and the figures as PNG under
    ``<out_dir>/<stem>_figures/``; returns {"html": Path, "pdf": Path, "figures": [Path, ...]}.
    Refuses to replace existing outputs unless ``overwrite``; every file is written under a
    temporary name in its folder and renamed. The section "What the paper's numbers imply" reads
    the study's own fit document beside the HDF5 file and the joint fit documents ``joint_fits``
    that include the study (None: those beside the file, workbench.studies.fit_run.joint_docs_beside),
    and the ``--plausible`` variant of each where one lies beside it (``<name>.plausible.fit.json``)."""
    from ..schema.results import load
    from ..schema.files import check_writable_folder, is_temp_name, remove_stale_temps, staged_files, temp_name
    h5_path = Path(h5_path)
    out_dir = Path(out_dir)
    stem = h5_path.stem
    html_path, pdf_path = out_dir / f"{stem}.html", out_dir / f"{stem}.pdf"
    fig_dir = out_dir / f"{stem}_figures"
    if out_dir.exists() and not out_dir.is_dir():
        raise RailbenchInputError("--out", str(out_dir), "must be a folder")
    for p in (html_path, pdf_path):
        if p.is_dir():
            raise RailbenchInputError("--out", str(p), "is a folder; cannot write the report there")
        if p.exists() and not overwrite:
            raise RailbenchInputError("--out", str(p), "file exists; pass --overwrite to replace it")
    if fig_dir.exists() and not fig_dir.is_dir():
        raise RailbenchInputError("--out", str(fig_dir), "must be a folder")
    if fig_dir.is_dir() and any(not is_temp_name(p) for p in fig_dir.glob("*.png")) and not overwrite:
        raise RailbenchInputError("--out", str(fig_dir), "file exists; pass --overwrite to replace it")
    check_writable_folder(out_dir, "--out", out_dir)              # before reading or drawing anything
    if fig_dir.is_dir():
        check_writable_folder(fig_dir, "--out", fig_dir)
    remove_stale_temps(out_dir)                                   # of a report killed while writing
    remove_stale_temps(fig_dir)
    rf = load(h5_path)                                            # the one checker, then the data
    from ..studies.fit_run import joint_docs_beside, joint_studies_of, load_fit_doc, plausible_path
    study = stem.removesuffix(".quick")
    joint_paths = [Path(p) for p in (joint_docs_beside(h5_path) if joint_fits is None else joint_fits)]
    joints = [d for d in (load_fit_doc(p) for p in joint_paths) if d and d.get("fit") and study in joint_studies_of(d)]
    own = h5_path.parent / f"{stem}.fit.json"
    plaus_paths = [plausible_path(own)] + sorted({*joint_docs_beside(h5_path, plausible=True),
                                                  *(plausible_path(p) for p in joint_paths)})
    plausible = [d for d in (load_fit_doc(p) for p in plaus_paths)
                 if d and (not d.get("study", "").startswith("joint-") or (d.get("fit") and study in joint_studies_of(d)))]
    sections = build_sections(rf, load_fit_doc(own), joints, study, plausible)
    figs = [b for s in sections for b in s.blocks if isinstance(b, Fig)]
    for i, f in enumerate(figs):             # each figure drawn once (Agg), its raster used three times
        f.number = i + 1
        f.rgba = render_rgba(f.figure, FIG_DPI)
        f.png = png_bytes(f.rgba, FIG_DPI)
        f.figure = None                          # drawn: the raster is all the HTML and the PDF need
    fig_paths = []
    with staged_files("--out", out_dir) as written:    # all renamed together, data on disk first
        out_dir.mkdir(parents=True, exist_ok=True)
        fig_dir.mkdir(exist_ok=True)
        for f in figs:
            p = fig_dir / f"{f.name}.png"
            t = temp_name(p)
            written.append((t, p))
            t.write_bytes(f.png)
            fig_paths.append(p)
        t = temp_name(html_path)
        written.append((t, html_path))
        t.write_text(render_html(rf, sections), encoding="utf-8")
        t = temp_name(pdf_path)
        written.append((t, pdf_path))
        write_pdf(rf, sections, t)
    keep = set(fig_paths)
    for old in fig_dir.glob("*.png"):            # stale figures of an earlier report (overwrite only)
        if old not in keep and not is_temp_name(old):          # not another process's temporary
            old.unlink()
    return {"html": html_path, "pdf": pdf_path, "figures": fig_paths}
