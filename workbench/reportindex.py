"""Index page of the main job: one line per study report, and every paper claim beside ours
(read from the study files, like the reports)."""

from __future__ import annotations

import html
import os
from pathlib import Path

from .paper import evaluate_claims
from .results import load

CSS = """body{font-family:system-ui,sans-serif;max-width:70em;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:.3em .6em;text-align:left}
th{background:#eee}.agrees{color:#176017}.disagrees{color:#a01010}"""


def write_index(path: Path, reports: list[tuple[str, Path, dict]]) -> Path:
    """``reports``: (study name, study file, write_report's result) per study."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>railbench: seed paper studies</title>"
             f"<style>{CSS}</style></head><body><h1>railbench: the seed paper's studies</h1>",
             "<p>Each study was run by <code>railbench paper</code>; every number below is read back from the "
             "study's HDF5 file. The paper's figures are the seed paper's (labelled), ours are computed.</p>",
             "<table><tr><th>study</th><th>report</th><th>result file</th><th>variants</th></tr>"]
    claims_html = []
    for name, h5, rep in reports:
        rf = load(h5)
        rel_html = os.path.relpath(rep["html"], path.parent)
        rel_pdf = os.path.relpath(rep["pdf"], path.parent)
        n = len(rf.variants) if rf.variants else len(rf.receptance.labels if rf.receptance else [])
        parts.append(f"<tr><td>{html.escape(rf.title)}</td><td><a href='{html.escape(rel_html)}'>HTML</a> · "
                     f"<a href='{html.escape(rel_pdf)}'>PDF</a></td><td><code>{html.escape(str(h5))}</code></td>"
                     f"<td>{n}</td></tr>")
        for c in evaluate_claims(rf):
            claims_html.append(f"<tr><td>{html.escape(name)}</td><td>{html.escape(c['claim'])}</td>"
                               f"<td>{html.escape(c['paper'])}</td><td>{html.escape(c['ours'])}</td>"
                               f"<td class='{html.escape(c['verdict'])}'>{html.escape(c['verdict'])}</td></tr>")
    parts.append("</table>")
    from .fit_run import load_fit_doc, summary_sentences
    fits = [(name, d) for name, h5, _ in reports if (d := load_fit_doc(Path(h5).parent / f"{Path(h5).stem}.fit.json"))]
    if fits:
        parts.append("<h2>What the paper's numbers imply</h2><p>Which track and web, inside ranges cited from the "
                     "literature, would reproduce the paper's claims (railbench fit; details in each study's report, "
                     "section of the same name).</p>")
        for name, d in fits:
            parts.append(f"<h3>{html.escape(name)}</h3><ul>" + "".join(f"<li>{html.escape(x)}</li>"
                                                                        for x in summary_sentences(d)) + "</ul>")
    if claims_html:
        parts.append("<h2>The paper's reported figures beside ours</h2><table><tr><th>study</th><th>claim</th>"
                     "<th>paper (seed)</th><th>ours</th><th>verdict</th></tr>" + "".join(claims_html) + "</table>")
    parts.append("</body></html>")
    from .store import durable_replace
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text("\n".join(parts))
        durable_replace(tmp, path)              # fsync the file, rename, fsync the folder
    finally:
        if tmp.exists():
            tmp.unlink()
    return path
