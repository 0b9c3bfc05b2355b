"""Report (HTML + PDF) and export (CSV / NPZ) of result files: the smoke study, a plain simulate
file and a receptance file. Oracles: the HDF5 arrays themselves (read with h5py, not through
workbench.schema.results), the section list of the brief, and the file formats' own markers."""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from helpers import PEAK_FORCE_CLAIM
from workbench.errors import RailbenchInputError

DATA = Path(__file__).parent / "data"
STUDY_SECTIONS = ["summary", "time-histories", "spectra", "receptance", "bands", "differences", "variants",
                  "provenance"]


@pytest.fixture(scope="module")
def smoke_h5(tmp_path_factory) -> Path:
    from workbench.studies.study import load_study
    from workbench.studies.study_run import run_study
    tmp = tmp_path_factory.mktemp("smoke")
    res = run_study(load_study(DATA / "smoke_study.toml"), tmp, workers=2)
    assert res.path == tmp / "smoke.h5" and res.path.is_file()
    return res.path


@pytest.fixture(scope="module")
def smoke_report(smoke_h5, tmp_path_factory) -> dict:
    from workbench.report.report import write_report
    out = tmp_path_factory.mktemp("report")
    return write_report(smoke_h5, out)


def _section_ids(text: str) -> list[str]:
    return re.findall(r'<section id="([^"]+)">', text)


def _pdf_pages(path: Path) -> int:
    return len(re.findall(rb"/Type\s*/Page(?![a-zA-Z])", path.read_bytes()))


def _study_rows(h5: h5py.File) -> list[tuple[str, str, int]]:
    """(label, batch, row) of every study variant, from the file's own variant table."""
    labels = [x.decode() if isinstance(x, bytes) else x for x in h5["study_variant"][()]]
    batch = [x.decode() if isinstance(x, bytes) else x for x in h5["variant_table/batch"][()]]
    rows = h5["variant_table/batch_row"][()]
    return [(lb, b, int(r)) for lb, b, r in zip(labels, batch, rows)]


# ------------------------------------------------------------------------------------------
# Report of the smoke study
# ------------------------------------------------------------------------------------------
def test_report_html_sections_and_embedded_figures(smoke_report):
    """Oracle: the brief's section order for a study with time-domain and receptance data; every
    returned figure is embedded exactly once as a base64 PNG and nothing refers outside the file."""
    html_text = smoke_report["html"].read_text(encoding="utf-8")
    assert _section_ids(html_text) == STUDY_SECTIONS
    figs = smoke_report["figures"]
    # 2 cases x (time histories, impact zoom and difference, spectra) + receptance magnitude + decay
    # rate + third-octave difference
    assert len(figs) == 9
    assert sum(p.name.startswith("zoom-difference-") for p in figs) == 2
    assert all(p.is_file() and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in figs)
    assert {p.parent.name for p in figs} == {"smoke_figures"}
    assert html_text.count('src="data:image/png;base64,') == len(figs)
    assert len(re.findall(r"<img ", html_text)) == len(figs)
    for bad in ('src="http', "src='http", 'href="http', "<link", "<script", "url("):
        assert bad not in html_text
    # the embedded images are the PNG files written beside the report
    import base64
    embedded = re.findall(r'src="data:image/png;base64,([^"]+)"', html_text)
    assert sorted(base64.b64decode(e) for e in embedded) == sorted(p.read_bytes() for p in figs)
    # tables name the models and the band units
    assert "RMS 200-1000 Hz [N]" in html_text and "RMS 0-200 Hz [m/s²]" in html_text
    assert "single, depth=0.0001" in html_text and "double, depth=0.0002" in html_text
    # no temporary files left behind (atomic writes)
    out = smoke_report["html"].parent
    assert not [p for p in out.rglob("*") if p.name.startswith(".")]


def test_report_pdf_pages(smoke_report):
    """Oracle: PDF magic bytes and one page per figure plus at least one text page."""
    pdf = smoke_report["pdf"]
    data = pdf.read_bytes()
    assert data.startswith(b"%PDF")
    assert data.rstrip().endswith(b"%%EOF")
    assert _pdf_pages(pdf) >= len(smoke_report["figures"]) + 1


def test_report_draws_each_figure_once_and_shows_that_raster_everywhere(smoke_h5, tmp_path, monkeypatch):
    """Oracle: matplotlib's own PNG writer (``Figure.savefig(format="png", dpi=FIG_DPI)``, decoded by
    PIL) for the raster of a figure drawn with constrained layout, mathtext-free non-ASCII labels
    and a log axis; and counting: every figure of the report is drawn exactly once (the PNG file,
    the HTML image and the PDF page share that one raster), its PNG file states FIG_DPI and the
    HTML shows it at HTML_DPI's size."""
    import base64
    import io

    import matplotlib.figure
    from PIL import Image

    from workbench.report import report as R
    from workbench.report.blocks import HTML_DPI

    def fig():
        f = matplotlib.figure.Figure(figsize=(6.0, 3.0), layout="constrained")
        a, b = f.subplots(1, 2)
        x = np.linspace(0.0, 1.0, 500)
        a.plot(x, np.sin(20 * x))
        a.set_title("force – ≥ µ")
        b.semilogy(x, 1 + x ** 2)
        b.set_xlabel("frequency [Hz]")
        return f
    buf = io.BytesIO()
    fig().savefig(buf, format="png", dpi=R.FIG_DPI)
    ref = np.asarray(Image.open(io.BytesIO(buf.getvalue())))
    ours = R.render_rgba(fig(), R.FIG_DPI)
    assert ours.dtype == np.uint8 and ours.shape == ref.shape == (3 * R.FIG_DPI, 6 * R.FIG_DPI, 4)
    assert np.array_equal(ours, ref)
    png = Image.open(io.BytesIO(R.png_bytes(ours, R.FIG_DPI)))
    assert np.array_equal(np.asarray(png), ours) and round(png.info["dpi"][0]) == R.FIG_DPI

    draws: dict[int, int] = {}
    built: list = []
    real_draw, real_build = matplotlib.figure.Figure.draw, R.build_sections

    def counting_draw(self, renderer):
        draws[id(self)] = draws.get(id(self), 0) + 1
        return real_draw(self, renderer)

    def keeping_build(*a, **k):
        sections = real_build(*a, **k)
        built.extend(b.figure for s in sections for b in s.blocks if isinstance(b, R.Fig))
        return sections
    monkeypatch.setattr(matplotlib.figure.Figure, "draw", counting_draw)
    monkeypatch.setattr(R, "build_sections", keeping_build)
    out = R.write_report(smoke_h5, tmp_path / "rep")
    assert len(built) == len(out["figures"]) == 9
    assert [draws.get(id(f), 0) for f in built] == [1] * len(built)
    html_text = out["html"].read_text(encoding="utf-8")
    for p in out["figures"]:
        im = Image.open(p)
        assert round(im.info["dpi"][0]) == R.FIG_DPI
        width = round(im.size[0] * HTML_DPI / R.FIG_DPI)
        data = base64.b64encode(p.read_bytes()).decode("ascii")
        assert f'src="data:image/png;base64,{data}" width="{width}"' in html_text


def test_a_report_removes_the_temporary_files_of_a_killed_report(smoke_h5, tmp_path):
    """A report killed while writing (the main job's background reports under Ctrl-C) leaves
    ``.<name>.tmp-<pid>`` files; the next report into the same folders removes those whose
    process is gone (oracle: a child process that has exited) and keeps a live process's."""
    import subprocess
    import sys

    from workbench.report.report import write_report
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    out = tmp_path / "rep"
    figs = out / "smoke_figures"
    figs.mkdir(parents=True)
    dead = [out / f".smoke.html.tmp-{child.pid}", figs / f".spectra-01.png.tmp-{child.pid}",
            figs / f".x.png.tmp-{child.pid}.png"]          # the last: workbench.report.figures.save_figure's name
    live = out / f".other.pdf.tmp-{os.getpid()}"           # a live process (this one), not its own name
    for p in dead + [live]:
        p.write_bytes(b"partial")
    write_report(smoke_h5, out)
    assert [p.exists() for p in dead] == [False] * len(dead)
    assert live.read_bytes() == b"partial"


def test_report_refuses_to_overwrite(smoke_h5, smoke_report):
    """Oracle: the brief's error (field --out, names the existing file, says --overwrite)."""
    from workbench.report.report import write_report
    out = smoke_report["html"].parent
    before = smoke_report["html"].read_bytes()
    with pytest.raises(RailbenchInputError) as exc:
        write_report(smoke_h5, out)
    assert exc.value.field == "--out"
    assert "--overwrite" in str(exc.value) and str(smoke_report["html"]) in str(exc.value)
    assert smoke_report["html"].read_bytes() == before


def test_report_summary_names_largest_difference(smoke_h5):
    """Oracle: compare_file's own Dataset: the summary bullet for the 200-1000 Hz force band names
    the variant with the largest |dB| difference and its value."""
    from workbench.analysis.compare import compare_file
    from workbench.report.content import build_sections
    from workbench.schema.results import load
    rf = load(smoke_h5)
    ds = compare_file(rf, output="wheel_rail_force")
    d = ds["band_difference_dB"].sel(band="200-1000 Hz")
    keep = [str(v) for v, b in zip(ds["variant"].values, ds["baseline"].values) if b and b != v]
    worst = max(keep, key=lambda v: abs(float(d.sel(variant=v))))
    secs = build_sections(rf)
    summary = secs[0]
    bullets = [x for b in summary.blocks if hasattr(b, "items") for x in b.items]
    want = (f"wheel_rail_force, 200-1000 Hz: largest difference {worst} vs "
            f"{ds['baseline'].sel(variant=worst).item()}: {float(d.sel(variant=worst)):+.2f} dB")
    assert any(x.startswith(want) for x in bullets), bullets


def test_report_paper_section(smoke_h5, monkeypatch):
    """Oracle: the claims returned by workbench.studies.paper.evaluate_claims appear, escaped, in a
    'paper' section right after the summary."""
    paper = pytest.importorskip("workbench.studies.paper")
    from workbench.report.content import build_sections
    from workbench.report.html import render_html
    from workbench.schema.results import load
    claims = [{"claim": "peak force <double> vs single", "paper": "+9.0 %", "ours": "-4.1 %",
               "verdict": "disagrees", "sentence": "The paper says 9 % & we get -4.1 %."}]
    monkeypatch.setattr(paper, "evaluate_claims", lambda rf: claims)
    rf = load(smoke_h5)
    text = render_html(rf, build_sections(rf))
    assert _section_ids(text) == ["summary", "paper"] + STUDY_SECTIONS[1:]
    assert "peak force &lt;double&gt; vs single" in text and "<double>" not in text
    assert "The paper says 9 % &amp; we get -4.1 %." in text


# ------------------------------------------------------------------------------------------
# Export of the smoke study
# ------------------------------------------------------------------------------------------
def test_export_csv_matches_hdf5(smoke_h5, tmp_path):
    """Oracle: the HDF5 arrays read with h5py: time axis and wheel-1 force of every variant, exact
    after a %.17g round trip; header cells carry units in brackets; one row per time sample."""
    from workbench.schema.export import export, safe_names
    paths = export(smoke_h5, "csv", tmp_path)
    folder = tmp_path / "smoke"
    assert {p.name for p in paths} >= {"variants.csv", "receptance.csv"}
    with h5py.File(smoke_h5, "r") as h:
        rows = _study_rows(h)
        names = safe_names([lb for lb, _, _ in rows])
        for (lb, b, r), nm in zip(rows, names):
            p = folder / f"{nm}.csv"
            assert p in paths
            with open(p, newline="") as fh:
                header = next(csv.reader(fh))
            assert header[0] == "time [s]" and header[1] == "wheel_rail_force_wheel1 [N]"
            assert all(re.fullmatch(r"\S+ \[[^\]]+\]", c) for c in header), header
            assert "front_bogie_bounce_acceleration [m/s^2]" in header
            assert "car_body_pitch_displacement [rad]" in header
            assert "rail_acceleration_mid_span [m/s^2]" in header
            data = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2)
            t = h[f"batches/{b}/time"][()]
            assert data.shape == (len(t), len(header))
            np.testing.assert_array_equal(data[:, 0], t)
            np.testing.assert_array_equal(data[:, 1], h[f"batches/{b}/results/wheel_rail_force"][r, :, 0])
            j = header.index("wheelset1_bounce_displacement [m]")
            np.testing.assert_array_equal(data[:, j], h[f"batches/{b}/results/vehicle_displacement"][r, :, 6])
            j = header.index("rail_displacement_above_sleeper [m]")
            np.testing.assert_array_equal(data[:, j],
                                          h[f"batches/{b}/results/rail_displacement_at_observation"][r, :, 0, 1])
        with open(folder / "variants.csv", newline="") as fh:
            vt = list(csv.reader(fh))
        assert vt[0][:2] == ["label", "model"] and "excitation.depth_m [m]" in vt[0]
        assert [row[0] for row in vt[1:]] == [lb for lb, _, _ in rows]
        with open(folder / "receptance.csv", newline="") as fh:
            rh = next(csv.reader(fh))
        rec = np.loadtxt(folder / "receptance.csv", delimiter=",", skiprows=1)
        np.testing.assert_array_equal(rec[:, 0], h["receptance_study/frequency"][()])
        H = h["receptance_study/receptance/point_receptance"][0, 0]
        assert rh[1] == "|point receptance| single mid_span [m/N]"
        np.testing.assert_array_equal(rec[:, 1], np.abs(H))
        np.testing.assert_array_equal(rec[:, 2], np.angle(H))
    with pytest.raises(RailbenchInputError, match="--overwrite"):
        export(smoke_h5, "csv", tmp_path)
    assert export(smoke_h5, "csv", tmp_path, overwrite=True) == paths


def test_receptance_attributes_are_kept_per_curve(smoke_h5):
    """A study's receptance group names each curve once in end_ratio_json and solver_json, in the
    order of its model scale (two curves of one rail model no longer share a key), and every
    curve says which solver path computed it."""
    import json

    import h5py
    with h5py.File(smoke_h5) as h:
        g = h["receptance_study"]
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in g["model"][()]]
        ends, solvers = json.loads(g.attrs["end_ratio_json"]), json.loads(g.attrs["solver_json"])
    assert list(ends) == names and list(solvers) == names and len(names) >= 2
    assert all(0.0 <= v < 1.0 for v in ends.values())
    assert all(v.split(" ")[0] in ("sine", "blocks", "lu", "condensed", "ordered", "pivoted", "reference")
               for v in solvers.values())


def test_export_npz_round_trip(smoke_h5, tmp_path):
    """Oracle: the HDF5 arrays read with h5py, bit-for-bit, and their units attributes."""
    from workbench.schema.export import export, safe_names
    (p,) = export(smoke_h5, "npz", tmp_path)
    assert p == tmp_path / "smoke.npz"
    z = np.load(p, allow_pickle=False)
    units = json.loads(str(z["units"]))
    with h5py.File(smoke_h5, "r") as h:
        rows = _study_rows(h)
        for (lb, b, r), nm in zip(rows, safe_names([x for x, _, _ in rows])):
            np.testing.assert_array_equal(z[f"{nm}/time_s"], h[f"batches/{b}/time"][()])
            assert str(z[f"{nm}/label"]) == lb
            for k in h[f"batches/{b}/results"]:
                ds = h[f"batches/{b}/results/{k}"]
                np.testing.assert_array_equal(z[f"{nm}/{k}"], ds[r])
                u = ds.attrs["units"]
                assert units[f"{nm}/{k}"] == (u.decode() if isinstance(u, bytes) else u)
        np.testing.assert_array_equal(z["receptance/point_receptance"],
                                      h["receptance_study/receptance/point_receptance"][()])
        np.testing.assert_array_equal(z["variants/excitation.depth_m"], h["variant_table/excitation.depth_m"][()])
    assert units["receptance/point_receptance"] == "m/N" and units["variants/excitation.depth_m"] == "m"


def test_export_mat_and_netcdf_round_trip(smoke_h5, tmp_path):
    """Oracle: the HDF5 arrays read with h5py, bit for bit: MAT (scipy.io.loadmat) holds each
    variant's results as a struct and the units as JSON; the netCDF copy (xarray) holds every
    group with named dimensions and units, complex receptances as _real / _imag."""
    import scipy.io
    import xarray as xr

    from workbench.schema.export import _mat_key, export, safe_names
    (m,) = export(smoke_h5, "mat", tmp_path)
    assert m == tmp_path / "smoke.mat"
    z = scipy.io.loadmat(m, simplify_cells=True)
    units = json.loads(z["units"])
    with h5py.File(smoke_h5, "r") as h:
        rows = _study_rows(h)
        for (lb, b, r), nm in zip(rows, safe_names([x for x, _, _ in rows])):
            st = z[_mat_key(nm)]
            np.testing.assert_array_equal(st["time_s"], h[f"batches/{b}/time"][()])
            np.testing.assert_array_equal(st["wheel_rail_force"], h[f"batches/{b}/results/wheel_rail_force"][r])
            assert units[f"{nm}/wheel_rail_force"] == "N"
        np.testing.assert_array_equal(z["receptance"]["point_receptance"],
                                      h["receptance_study/receptance/point_receptance"][()])
        (nc,) = export(smoke_h5, "netcdf", tmp_path)
        assert nc == tmp_path / "smoke.nc"
        tree = xr.open_datatree(nc, engine="h5netcdf")
        try:
            b = sorted(h["batches"])[0]
            f = tree[f"batches/{b}/results/wheel_rail_force"]
            np.testing.assert_array_equal(f.values, h[f"batches/{b}/results/wheel_rail_force"][()])
            assert f.dims == ("variant", "time", "wheel") and f.attrs["units"] == "N"
            pr = h["receptance_study/receptance/point_receptance"][()]
            np.testing.assert_array_equal(tree["receptance_study/receptance/point_receptance_real"].values, pr.real)
            np.testing.assert_array_equal(tree["receptance_study/receptance/point_receptance_imag"].values, pr.imag)
        finally:
            tree.close()


def test_export_bad_format(smoke_h5, tmp_path):
    """Oracle: the brief's message (field --format, allowed values); nothing is written."""
    from workbench.schema.export import export
    with pytest.raises(RailbenchInputError) as exc:
        export(smoke_h5, "xlsx", tmp_path)
    assert exc.value.field == "--format"
    assert str(exc.value) == "--format = 'xlsx': allowed: one of 'csv', 'npz', 'mat', 'netcdf'"
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------------------------------
# Plain simulate file and receptance file
# ------------------------------------------------------------------------------------------
SIM_VARIANTS = """
[[variants]]
label = "deep"

[[variants]]
label = "shallow"
set = { "excitation.depth_m" = 0.1e-3 }
"""


def test_report_and_export_of_simulate_file(taichi_cpu, tmp_path):
    """Oracle: a `railbench simulate` file has no receptance, so the section list is the study's
    without it; time axis in the CSV equals the file's /time."""
    from typer.testing import CliRunner

    from helpers import config_text
    from workbench.cli import app
    from workbench.schema.export import export
    from workbench.report.report import write_report
    cfg = tmp_path / "sim.toml"
    cfg.write_text(config_text(duration=0.02, start=0.3, extra=SIM_VARIANTS))
    h5p = tmp_path / "sim.h5"
    r = CliRunner().invoke(app, ["simulate", str(cfg), "--out", str(h5p), "--workers", "1", "--quiet"])
    assert r.exit_code == 0, r.output
    paths = write_report(h5p, tmp_path / "report")
    text = paths["html"].read_text(encoding="utf-8")
    assert _section_ids(text) == [s for s in STUDY_SECTIONS if s != "receptance"]
    # time histories, impact zoom and difference, spectra, third-octave difference
    assert len(paths["figures"]) == 4
    assert text.count("data:image/png;base64,") == 4
    assert "variant &#39;deep&#39;" in text          # the baseline: first variant (escaped)
    assert _pdf_pages(paths["pdf"]) >= 4
    files = export(h5p, "csv", tmp_path / "csv")
    assert sorted(p.name for p in files) == ["deep.csv", "shallow.csv", "variants.csv"]
    data = np.loadtxt(tmp_path / "csv" / "sim" / "shallow.csv", delimiter=",", skiprows=1)
    with h5py.File(h5p, "r") as h:
        np.testing.assert_array_equal(data[:, 0], h["time"][()])
        np.testing.assert_array_equal(data[:, 1], h["results/wheel_rail_force"][1, :, 0])


def test_report_of_receptance_file(tmp_path):
    """Oracle: a receptance file has no time-domain data: only summary, receptance, variants and
    provenance; the resonance table holds the file's detected peaks."""
    from typer.testing import CliRunner

    from workbench.cli import app
    from workbench.report.report import write_report
    h5p = tmp_path / "rec.h5"
    cfg = DATA.parent.parent / "data" / "configs" / "seed_harmonic_double.toml"
    r = CliRunner().invoke(app, ["receptance", str(cfg), "--out", str(h5p),
                                 "--fmin", "100", "--fmax", "1500", "--df", "20", "--bays", "30",
                                 "--models", "modal-timoshenko,modal-double-timoshenko"])
    assert r.exit_code == 0, r.output
    paths = write_report(h5p, tmp_path / "report")
    text = paths["html"].read_text(encoding="utf-8")
    assert _section_ids(text) == ["summary", "receptance", "variants", "provenance"]
    assert len(paths["figures"]) == 2 and text.count("data:image/png;base64,") == 2
    with h5py.File(h5p, "r") as h:
        for f in h["resonances/pinned_pinned_peak_Hz"][()]:
            assert f"{f:.1f}" in text
    shutil.rmtree(tmp_path / "report")


RENDER_CHECK = """<script>
window.addEventListener('load', () => {
  const de = document.documentElement, vw = de.clientWidth, bad = [];
  Array.from(document.images).forEach((im, i) => {
    if (!im.complete || im.naturalWidth === 0) bad.push('figure ' + i + ' did not load');
    if (im.getBoundingClientRect().right > vw + 1) bad.push('figure ' + i + ' is cut at the page edge');
  });
  document.querySelectorAll('table').forEach((t, i) => {
    const box = t.parentElement.getBoundingClientRect();
    if (box.right > vw + 1) bad.push('table ' + i + ' runs off the page');
  });
  if (de.scrollWidth > vw + 1) bad.push('the page scrolls sideways: ' + de.scrollWidth + ' > ' + vw);
  const out = document.createElement('pre');
  out.id = 'render-check';
  out.textContent = 'RENDER ' + JSON.stringify({images: document.images.length,
    sections: document.querySelectorAll('section').length, bad: bad});
  document.body.appendChild(out);
});
</script>"""


def test_report_renders_in_headless_chromium(smoke_report, tmp_path):
    """Oracle: the browser's own layout (headless Chromium at a 1000 px wide window, narrower than
    the page's max width): every embedded figure decodes (naturalWidth > 0), no figure or table
    runs off the page and the page never scrolls sideways (wide tables scroll inside their own
    box), and every section is there. Skips where no Chromium is installed
    (Debian: apt-get install chromium)."""
    import json
    import shutil
    import subprocess
    exe = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome") if shutil.which(n)), None)
    if exe is None:
        pytest.skip("no headless Chromium installed")
    page = tmp_path / "page.html"
    page.write_text(smoke_report["html"].read_text().replace("</body>", RENDER_CHECK + "</body>"))
    r = subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu", "--window-size=1000,1400",
                        "--virtual-time-budget=10000", "--dump-dom", page.as_uri()],
                       capture_output=True, text=True, timeout=180)
    m = re.search(r"RENDER (\{.*?\})</pre>", r.stdout)
    assert m, (r.returncode, r.stderr[-2000:])
    res = json.loads(m.group(1).replace("&quot;", '"'))
    n_png = len(smoke_report["figures"])
    assert res["images"] == n_png and res["sections"] == len(_section_ids(smoke_report["html"].read_text()))
    assert res["bad"] == [], res["bad"]


def _joint_doc(study_names, size, residuals):
    from workbench.studies.fit_run import FORMAT
    targets = [{"claim": f"{s}: claim {i}", "unit": "%", "goal": 9.0, "goal_text": "+9 %", "ours": 9.0 + r,
                "residual": r} for i, (s, r) in enumerate(zip(study_names, residuals))]
    return {"format": FORMAT, "study": "joint-" + "+".join(dict.fromkeys(study_names)), "size": size,
            "hash": "0" * 64, "targets": [], "scans": [], "sensitivity": [], "conflicts": [],
            "fit": {"targets": targets, "generations": 3, "n_evaluations": 36, "misfit": 0.25,
                    "best": {"track.pad_stiffness_N_per_m": 1.42e8},
                    "plausibility": [{"quantity": "track.pad_stiffness_N_per_m", "model": "all", "value": 1.42e8,
                                      "unit": "N/m", "lower": 5e7, "upper": 1e9, "verdict": "inside"}]}}


def test_study_report_shows_the_joint_fits_its_study_is_in(tmp_path):
    """Oracle: the joint fit documents written beside the result file, by their names and their
    study lists (workbench.studies.fit_run.joint_docs_beside). The report of study ``rec`` shows
    the joint fit of rec + other (its section "implications", both studies' claims and residuals,
    the best-fit value), not a joint fit without ``rec``, not one of the other size, and none when
    the caller passes ``joint_fits=[]`` (as ``railbench paper`` does when the document is stale)."""
    import json

    from typer.testing import CliRunner

    from workbench.cli import app
    from workbench.report.report import write_report
    h5p = tmp_path / "rec.h5"
    cfg = DATA.parent.parent / "data" / "configs" / "seed_harmonic_double.toml"
    r = CliRunner().invoke(app, ["receptance", str(cfg), "--out", str(h5p), "--fmin", "100", "--fmax", "1500",
                                 "--df", "50", "--bays", "30", "--models", "modal-timoshenko"])
    assert r.exit_code == 0, r.output
    (tmp_path / "joint-rec+other.fit.json").write_text(json.dumps(_joint_doc(["rec", "other"], "full", [0.31, -1.7])))
    (tmp_path / "joint-x+other.fit.json").write_text(json.dumps(_joint_doc(["x", "other"], "full", [0.77, 0.5])))
    (tmp_path / "joint-rec+x.quick.fit.json").write_text(json.dumps(_joint_doc(["rec", "x"], "quick", [0.93, 0.5])))
    text = write_report(h5p, tmp_path / "report")["html"].read_text(encoding="utf-8")
    assert _section_ids(text) == ["summary", "implications", "receptance", "variants", "provenance"]
    assert "this study and of other together" in text and "railbench fit rec other)" in text
    assert "+0.31" in text and "-1.70" in text and "1.42e+08" in text
    assert "does not meet all 2 claims" in text                  # |-1.7| > 1: the second claim disagrees
    assert "+0.77" not in text and "+0.93" not in text            # not rec's, not this size's
    text = write_report(h5p, tmp_path / "report2", joint_fits=[])["html"].read_text(encoding="utf-8")
    assert "implications" not in _section_ids(text)


PAPER_TINY = '''[size.quick]
"run.duration_s" = 0.015
[compare]
baseline = "single"
window = "boxcar"
[receptance]
fmin_Hz = 100.0
fmax_Hz = 1500.0
df_Hz = 50.0
bays = 20
''' + PEAK_FORCE_CLAIM + '''[fit]
sensitivity_points = 2
popsize = 2
maxiter = 1
[[fit.parameters]]
path = "track.pad_stiffness_N_per_m"
lower = 5.0e7
upper = 5.0e8
scale = "log"
unit = "N/m"
[[fit.targets]]
claim = "Peak force"
'''


def test_railbench_paper_writes_every_report_in_parallel_with_its_joint_fit_and_the_index(taichi_cpu, tmp_path,
                                                                                         monkeypatch):
    """The main job's own path, on two tiny studies in place of the paper's (PAPER_STUDIES and
    JOINT_PAPER_STUDIES patched): each study runs, its fit's sensitivity table is written, the
    reports are drawn in spawned processes, and a joint fit document of the two studies made with
    today's specification (oracle: fit.spec_hash of fit.joint_spec, as the index's rule) appears in
    both reports and on the index page; one with another hash in neither. A second run without
    --overwrite refuses (the index exists). With --plausible every study's fit and the joint one
    inside the cited ranges are run (tiny optimiser) and shown in both reports and the index."""
    import json

    from typer.testing import CliRunner

    import workbench.cli as cli_mod
    import workbench.studies.fit_run as fit_run
    from helpers import tiny_study_head
    from workbench.studies import fit as F
    from workbench.studies.study import load_study
    paths = []
    for name in ("tiny-a", "tiny-b"):
        p = tmp_path / f"{name}.toml"
        p.write_text(tiny_study_head(name) + PAPER_TINY)
        paths.append(str(p))
    monkeypatch.setattr(cli_mod, "PAPER_STUDIES", tuple(paths))
    monkeypatch.setattr(fit_run, "JOINT_PAPER_STUDIES", tuple(paths))
    out = tmp_path / "out"
    out.mkdir()
    studies = [load_study(p, "quick") for p in paths]
    spec, models = F.joint_spec([(st.name, st.fit, F.study_models(st)) for st in studies])
    fit = {"targets": [{"claim": t.name, "unit": t.unit, "goal": t.goal, "goal_text": t.goal_text, "ours": 8.5,
                        "residual": -0.17} for t in spec.targets], "generations": 2, "n_evaluations": 12,
           "misfit": 0.0578, "best": {"track.pad_stiffness_N_per_m": 1.29e8},
           "plausibility": [{"quantity": "track.pad_stiffness_N_per_m", "model": "all", "value": 1.29e8,
                             "unit": "N/m", "lower": 5e7, "upper": 5e8, "verdict": "inside"}]}
    doc = {"format": fit_run.FORMAT, "study": "joint-tiny-a+tiny-b", "size": "quick", "hash": F.spec_hash(spec, models),
           "targets": [t.summary() for t in spec.targets], "scans": [], "sensitivity": [], "fit": fit, "conflicts": []}
    jp = fit_run.joint_fit_path(studies, out)
    jp.write_text(json.dumps(doc))
    r = CliRunner().invoke(cli_mod.app, ["paper", "--out", str(out), "--quiet", "--workers", "2"])
    assert r.exit_code == 0, r.output
    took = re.search(r"done in (\d+) s: studies (\d+) s, fits (\d+) s, reports after the last fit (\d+) s", r.output)
    assert took is not None, r.output                   # where the main job's time went
    assert int(took[1]) + 2 >= int(took[2]) + int(took[3]) + int(took[4])      # parts of the whole (rounded)
    index = (out / "report" / "index-quick.html").read_text(encoding="utf-8")
    assert "joint fit: tiny-a + tiny-b" in index
    for name, other in (("tiny-a", "tiny-b"), ("tiny-b", "tiny-a")):
        assert (out / f"{name}.quick.fit.json").is_file()                     # the quick size: its sensitivity
        html = (out / "report" / f"{name}.quick.html").read_text(encoding="utf-8")
        assert f'href="{name}.quick.html"' in index
        assert "implications" in _section_ids(html)
        assert f"this study and of {other} together" in html and "-0.17" in html
        assert (out / "report" / f"{name}.quick.pdf").stat().st_size > 0
    r = CliRunner().invoke(cli_mod.app, ["paper", "--out", str(out), "--quiet"])
    assert r.exit_code != 0 and "pass --overwrite" in r.output
    jp.write_text(json.dumps({**doc, "hash": "0" * 64}))                       # stale: shown nowhere
    r = CliRunner().invoke(cli_mod.app, ["paper", "--out", str(out), "--quiet", "--overwrite"])
    assert r.exit_code == 0, r.output
    assert "joint fit: tiny-a + tiny-b" not in (out / "report" / "index-quick.html").read_text(encoding="utf-8")
    assert "together" not in (out / "report" / "tiny-a.quick.html").read_text(encoding="utf-8")
    # --plausible: each study's fit and the joint one inside the cited ranges, shown in both reports and the index
    r = CliRunner().invoke(cli_mod.app, ["paper", "--out", str(out), "--quiet", "--overwrite", "--plausible"])
    assert r.exit_code == 0, r.output
    for p in [out / "tiny-a.quick.plausible.fit.json", out / "tiny-b.quick.plausible.fit.json", fit_run.plausible_path(jp)]:
        assert json.loads(p.read_text())["fit"] is not None, p
    index = (out / "report" / "index-quick.html").read_text(encoding="utf-8")
    assert index.count(", inside the plausible ranges (railbench fit --plausible)") == 3     # two studies, the joint fit
    assert "joint fit: tiny-a + tiny-b, inside the plausible" in index
    html = (out / "report" / "tiny-a.quick.html").read_text(encoding="utf-8")
    assert "Inside the cited plausible ranges (tiny-a," in html
    assert "Inside the cited plausible ranges (joint fit tiny-a+tiny-b," in html


def test_export_keeps_every_variant_and_leaves_no_stale_files(taichi_cpu, tmp_path):
    """Oracle: the file's variant labels. Labels that differ only in characters MATLAB does not
    allow ('pads+', 'pads-') become two structs (pads_, pads__2; the `names` map says which), not
    one; a CSV export of another file of the same name into the same folder is refused without
    --overwrite and, with it, leaves only the new file's CSVs (the old variant's is removed, a
    file the export did not write is kept)."""
    import scipy.io
    from typer.testing import CliRunner

    from helpers import config_text
    from workbench.cli import app
    from workbench.schema.export import export
    two = ('\n[[variants]]\nlabel = "pads+"\nset = { "track.pad_stiffness_N_per_m" = 8e7 }\n'
           '\n[[variants]]\nlabel = "pads-"\nset = { "track.pad_stiffness_N_per_m" = 4e7 }\n')
    cli = CliRunner()
    cfg = tmp_path / "sim.toml"
    cfg.write_text(config_text(duration=0.01, start=0.3, extra=two))
    h5p = tmp_path / "a" / "sim.h5"
    r = cli.invoke(app, ["simulate", str(cfg), "--out", str(h5p), "--workers", "1", "--quiet"])
    assert r.exit_code == 0, r.output
    (m,) = export(h5p, "mat", tmp_path / "mat")
    z = scipy.io.loadmat(m, simplify_cells=True)
    assert str(z["pads_"]["label"]) == "pads+" and str(z["pads__2"]["label"]) == "pads-"
    with h5py.File(h5p, "r") as h:
        np.testing.assert_array_equal(z["pads__2"]["wheel_rail_force"], h["results/wheel_rail_force"][1])
    assert json.loads(z["names"])["pads-/wheel_rail_force"] == "pads__2.wheel_rail_force"
    export(h5p, "csv", tmp_path / "csv")
    keep = tmp_path / "csv" / "sim" / "notes.txt"
    keep.write_text("mine")
    cfg.write_text(config_text(duration=0.01, start=0.3, extra=two.replace("pads+", "stiff")))
    h5b = tmp_path / "b" / "sim.h5"
    r = cli.invoke(app, ["simulate", str(cfg), "--out", str(h5b), "--workers", "1", "--quiet"])
    assert r.exit_code == 0, r.output
    with pytest.raises(RailbenchInputError, match="pass --overwrite"):
        export(h5b, "csv", tmp_path / "csv")
    export(h5b, "csv", tmp_path / "csv", overwrite=True)
    left = sorted(p.name for p in (tmp_path / "csv" / "sim").iterdir() if not p.name.startswith("."))
    assert left == ["notes.txt", "pads-.csv", "stiff.csv", "variants.csv"]


def test_railbench_paper_full_draws_reports_before_the_joint_fit_where_they_do_not_show_it(taichi_cpu, tmp_path,
                                                                                          monkeypatch):
    """``railbench paper --full`` on three tiny studies, two of them in the joint fit: the third
    study's report is handed to the background workers before the joint fit exists (oracle: the
    joint fit document's file at the moment of each submit), the joint studies' reports after it;
    the joint fit appears in their reports and not in the third's; every report and the index are
    written."""
    import contextlib

    from typer.testing import CliRunner

    import workbench.cli as cli_mod
    import workbench.engine.executor as executor
    import workbench.studies.fit_run as fit_run
    from helpers import tiny_study_head
    from workbench.studies.study import load_study
    paths = []
    for name in ("tiny-a", "tiny-b", "tiny-c"):
        p = tmp_path / f"{name}.toml"
        p.write_text(tiny_study_head(name) + PAPER_TINY)
        paths.append(str(p))
    monkeypatch.setattr(cli_mod, "PAPER_STUDIES", tuple(paths))
    monkeypatch.setattr(fit_run, "JOINT_PAPER_STUDIES", tuple(paths[:2]))
    out = tmp_path / "out"
    joint_doc = fit_run.joint_fit_path([load_study(p, "full") for p in paths[:2]], out)
    seen: list[tuple[str, bool]] = []
    real = executor.background_tasks

    @contextlib.contextmanager
    def watched(workers=0):
        with real(workers) as submit:
            def spy(task):
                seen.append((task.name, joint_doc.is_file()))
                submit(task)
            spy.wait = submit.wait
            yield spy
    monkeypatch.setattr(executor, "background_tasks", watched)
    r = CliRunner().invoke(cli_mod.app, ["paper", "--out", str(out), "--quiet", "--full"])
    assert r.exit_code == 0, r.output
    assert seen == [(f"report of {paths[2]}", False), (f"report of {paths[0]}", True), (f"report of {paths[1]}", True)]
    assert "joint fits" in r.output.split("done in", 1)[1]
    for name, shown in (("tiny-a", True), ("tiny-b", True), ("tiny-c", False)):
        html = (out / "report" / f"{name}.html").read_text(encoding="utf-8")
        assert ("this study and of" in html) == shown, name
        assert (out / "report" / f"{name}.pdf").stat().st_size > 0
    assert (out / "report" / "index.html").is_file()
