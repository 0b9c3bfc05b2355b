"""The self-contained HTML page: sections rendered by the Jinja2 template report.html.j2 (figures
as base64 PNG, inline CSS, autoescaped)."""

from __future__ import annotations

import base64


from .blocks import Bullets, Fig, Para, Pre, Section, Table, is_num


CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto; max-width: 1200px;
       padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; border-bottom: 2px solid #444; padding-bottom: .2em; }
h2 { font-size: 1.3em; border-bottom: 1px solid #bbb; margin-top: 2em; }
nav a { margin-right: 1em; }
table { border-collapse: collapse; margin: .8em 0 1.6em; font-size: .86em; }
.tablewrap { max-width: 100%; overflow-x: auto; }      /* wide tables scroll in their own box */
caption { caption-side: top; text-align: left; font-style: italic; padding-bottom: .3em; color: #444; }
th, td { border: 1px solid #ccc; padding: .25em .6em; text-align: right; }
th { background: #eef1f5; }
td.text, th.text { text-align: left; }
tr:nth-child(even) td { background: #fafafa; }
figure { margin: 1em 0 2em; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: .9em; color: #444; }
pre { background: #f5f5f5; border: 1px solid #ddd; padding: .8em; overflow-x: auto; font-size: .85em; }
.meta { color: #555; font-size: .9em; }
"""


def _template_block(b) -> dict:
    """A block as the template's plain data (workbench/report/templates/report.html.j2)."""
    if isinstance(b, Para):
        return {"kind": "para", "text": b.text}
    if isinstance(b, Bullets):
        return {"kind": "bullets", "entries": list(b.items)}
    if isinstance(b, Table):
        numeric = [all(is_num(str(r[j])) for r in b.rows) for j in range(len(b.header))]
        return {"kind": "table", "caption": b.caption, "header": list(b.header),
                "rows": [[str(c) for c in r] for r in b.rows], "text_columns": [not n for n in numeric]}
    if isinstance(b, Pre):
        return {"kind": "pre", "text": b.text, "caption": b.caption}
    if isinstance(b, Fig):
        return {"kind": "figure", "name": b.name, "caption": b.caption, "number": b.number,
                "width": b.html_width_px(), "data": base64.b64encode(b.png).decode("ascii")}
    raise TypeError(type(b))


def render_html(rf, sections: list[Section]) -> str:
    """The report page: the sections' blocks laid out by the Jinja2 template
    workbench/report/templates/report.html.j2 (autoescaped)."""
    import jinja2
    env = jinja2.Environment(loader=jinja2.PackageLoader("workbench.report", "templates"),
                             autoescape=True, undefined=jinja2.StrictUndefined, keep_trailing_newline=True)
    page = env.get_template("report.html.j2").render(
        title=rf.title, file_name=rf.path.name, css=CSS,
        sections=[{"id": s.id, "title": s.title, "blocks": [_template_block(b) for b in s.blocks]} for s in sections])
    return page
