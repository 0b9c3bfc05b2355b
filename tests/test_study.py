"""Study layer: expansion, input hashes, batching, resumable restart after a killed run, dask
LocalCluster = spawned workers bit for bit, changed studies never mix, and the CLI end to end
(run -> compare -> report -> export).

Oracles: the study file itself (product of the axis levels, the values it sets), an uninterrupted
run (the resumed and the dask results must equal it exactly), and the HDF5 arrays read directly
with h5py."""

from __future__ import annotations

import csv
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from workbench.cli import app
from workbench.errors import RailbenchInputError
from workbench.studies.study import batches, load_study, variant_columns
from workbench.studies.study_run import part_path, parts_dir, run_study

DATA = Path(__file__).parent / "data"
SMOKE = DATA / "smoke_study.toml"
VOLATILE = {"created_utc", "wall_time_s", "workers", "setup_time_s", "DIMENSION_LIST", "REFERENCE_LIST"}


def _write_study(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


def _smoke_text(**replace) -> str:
    text = SMOKE.read_text()
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    return text


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The smoke study run once, uninterrupted, with two spawned workers."""
    out = tmp_path_factory.mktemp("ref")
    res = run_study(load_study(SMOKE), out, workers=2)
    assert sorted(res.computed) == sorted(b.name for b in batches(load_study(SMOKE))) + ["receptance"]
    return res.path


def _datasets(path: Path) -> dict:
    out = {}
    with h5py.File(path, "r") as h:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[()]
            for k, v in obj.attrs.items():
                if k not in VOLATILE:
                    out[f"{name}@{k}"] = v
        h.visititems(visit)
        for k, v in h.attrs.items():
            if k not in VOLATILE:
                out[f"@{k}"] = v
    return out


def _assert_same_file(a: Path, b: Path) -> None:
    A, B = _datasets(a), _datasets(b)
    assert set(A) == set(B)
    for k in A:
        x, y = np.asarray(A[k]), np.asarray(B[k])
        if x.dtype.kind in "fc":
            assert np.array_equal(x, y, equal_nan=True), k
        else:
            assert np.array_equal(x, y), k


# ------------------------------------------------------------------------------------------
# Expansion and hashes
# ------------------------------------------------------------------------------------------
def test_expansion_batches_and_variant_columns():
    """Oracle: the study file. Variants = product of the axis levels (2 x 2), in file order;
    batches group by rail model; the variant columns carry exactly the values the axes set,
    with the units of the parameter fields."""
    s = load_study(SMOKE)
    assert [v.label for v in s.variants] == ["single, depth=0.0001", "single, depth=0.0002",
                                             "double, depth=0.0001", "double, depth=0.0002"]
    assert [v.config.excitation.depth_m for v in s.variants] == [1e-4, 2e-4, 1e-4, 2e-4]
    assert [v.config.rail.model for v in s.variants] == ["modal-timoshenko"] * 2 + ["modal-double-timoshenko"] * 2
    assert all(v.config.run.duration_s == 0.035 for v in s.variants)          # [set]
    bl = batches(s)
    assert [[v.label for v in b.variants] for b in bl] == [[v.label for v in s.variants[:2]],
                                                           [v.label for v in s.variants[2:]]]
    cols = variant_columns(s)
    assert cols["excitation.depth_m"] == ([1e-4, 2e-4, 1e-4, 2e-4], "m")
    assert cols["rail.file"][0][0] == "data/rail/seed_table2_single.toml"
    assert cols["levels/rail"][0] == ["single", "single", "double", "double"]
    q = load_study(SMOKE, "quick")
    assert all(v.config.run.duration_s == 0.025 for v in q.variants)          # [size.quick]
    assert q.result_name() == "smoke.quick"


def test_hash_follows_the_full_input_only(tmp_path):
    """A variant's hash changes exactly when its resolved input changes: a parameter that only
    the single rail uses changes the single variants' hashes (and their batch key), not the
    double ones'; renaming a level changes no hash."""
    s0 = load_study(SMOKE)
    p1 = _write_study(tmp_path, "s1", _smoke_text(**{
        'single = { "rail.file" = "data/rail/seed_table2_single.toml" }':
        'single = { "rail.file" = "data/rail/seed_table2_single.toml", "rail.modal_damping_ratio" = 0.01 }'}))
    s1 = load_study(p1)
    assert [a.hash != b.hash for a, b in zip(s0.variants, s1.variants)] == [True, True, False, False]
    assert [a.key != b.key for a, b in zip(batches(s0), batches(s1))] == [True, False]
    p2 = _write_study(tmp_path, "s2", _smoke_text(**{"single = {": "beam = {", 'baseline = "single"': 'baseline = "beam"'}))
    assert [v.hash for v in load_study(p2).variants] == [v.hash for v in s0.variants]


@pytest.mark.parametrize("old,new,field", [
    ("[compare]", "[bogus]", "bogus"),
    ('path = "excitation.depth_m"', 'path = "excitation.dpth_m"', "excitation.dpth_m"),
    ('path = "excitation.depth_m"', 'path = "nosuch.depth_m"', "axes.depth.nosuch.depth_m"),
    ('baseline = "single"', 'baseline = "triple"', "compare.baseline"),
    ('[size.quick]', '[size.quick]\nlevels = { rail = ["quad"] }', "size.quick.levels.rail"),
    ('outputs = ["wheel_rail_force"', 'outputs = ["wheel_force"', "compare.outputs"),
    ("values = [0.1e-3, 0.2e-3]", "values = [0.1e-3, 0.2]", "excitation.depth_m"),
    ("batch_size = 8", "batch_size = 0", "study.batch_size"),
    ("third_octave_Hz = [20.0, 2000.0]", "third_octave_Hz = [2000.0, 20.0]", "compare.third_octave_Hz"),
    ("bays = 40", 'bays = "x"', "receptance.bays"),
    ("[receptance]", '[[paper.claims]]\nclaim = "c"\nmetric = "peak_force"\nmodel = "double"\nbaseline = "single"\n\n'
     "[receptance]", "paper.claims[0].metric"),
    ("[receptance]", '[[paper.claims]]\nclaim = "c"\nmetric = "peak_wheel_rail_force_N"\nmodel = "dbl"\n'
     'baseline = "single"\n\n[receptance]', "paper.claims[0].model"),
    ("[receptance]", '[[paper.claims]]\nclaim = "c"\nmetric = "peak_wheel_rail_force_N"\nmodel = "double"\n'
     'baseline = "single"\ncase = { depth = "0.3" }\n\n[receptance]', "paper.claims[0].case.depth"),
    ('[compare]', '[compare]\nbands = 5', "compare.bands"),
    ('[compare]', '[compare]\nwheel = 5', "compare.wheel"),
    ('[compare]', '[compare]\nwindow = "hamming"', "compare.window"),
    ('[compare]', '[compare]\nbasline = "single"', "compare.basline"),
    ("[receptance]", '[receptance]\nmodels = ["fe-triple"]', "receptance.models"),
    ("[receptance]", '[receptance]\npoints_per_decade = -3', "receptance.points_per_decade"),
    ("[receptance]", '[[paper.claims]]\nclaim = "c"\nmetric = "peak_wheel_rail_force_N"\nmodel = "double"\n'
     'baseline = "single"\nkind = "ratio"\n\n[receptance]', "paper.claims[0].kind"),
    ("[receptance]", '[[paper.claims]]\nmetric = "peak_wheel_rail_force_N"\nmodel = "double"\n'
     'baseline = "single"\n\n[receptance]', "paper.claims[0].claim"),
])
def test_bad_study_input_names_the_field(tmp_path, old, new, field):
    """Bad input: a RailbenchInputError that names the field (and the allowed range). The [compare],
    [receptance] and [paper] tables are frozen dataclasses (workbench.studies.sections) checked by the
    parameters' validator (workbench.inputs.params.build): unknown keys, types, ranges and choices."""
    p = _write_study(tmp_path, "bad", _smoke_text(**{old: new}))
    with pytest.raises(RailbenchInputError) as exc:
        load_study(p)
    assert field in str(exc.value)
    assert "allowed" in str(exc.value) or "must" in str(exc.value)


# ------------------------------------------------------------------------------------------
# Resumable, schedulers, changed studies
# ------------------------------------------------------------------------------------------
def test_killed_run_resumes_with_only_the_missing_batches(tmp_path, reference):
    """Kill a running study (SIGKILL to the parent alone) once its first batch is stored: its
    worker processes exit on their own (none keeps computing unstored work); the restart computes
    only the missing batches, and every variant's results equal the
    uninterrupted run's (per-variant inputs, dt and rail length are the same in both)."""
    p = _write_study(tmp_path, "smoke", _smoke_text(**{"batch_size = 8": "batch_size = 1"}))
    s = load_study(p)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "workbench.cli", "study", "run", str(p), "--out", str(out), "--workers", "1",
           "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    first = part_path(s, out, batches(s)[0])
    from workbench.studies.study_run import _seal_path, _sealed
    while not _seal_path(first).is_file() and time.time() - t0 < 240 and proc.poll() is None:
        time.sleep(0.1)             # a part is finished once sealed (its checksum written after it)
    psutil = pytest.importorskip("psutil")
    children = psutil.Process(proc.pid).children(recursive=True)
    assert children, "the study runs its batches in worker processes"
    os.kill(proc.pid, signal.SIGKILL)                # the parent only: its workers must follow
    proc.wait()
    gone, alive = psutil.wait_procs(children, timeout=15)
    for p_ in alive:
        p_.kill()
    assert not alive, f"workers outlived the killed parent: {alive}"
    assert _sealed(first), "the first batch never finished"
    assert not (out / "smoke.h5").exists()
    n_done = sum(_sealed(part_path(s, out, b)) for b in batches(s))   # an unsealed part is recomputed
    assert 1 <= n_done < 4
    res = run_study(s, out, workers=2)
    assert not list(parts_dir(s, out).glob(".*.tmp-*"))         # a killed write's temp file is cleared
    assert len(res.reused) == n_done and len([c for c in res.computed if c != "receptance"]) == 4 - n_done
    with h5py.File(res.path) as a, h5py.File(reference) as b:
        def by_label(h):
            labels = [x.decode() for x in h["study_variant"][()]]
            bt = [x.decode() for x in h["variant_table/batch"][()]]
            rows = h["variant_table/batch_row"][()]
            return {lb: h[f"batches/{g}/results/wheel_rail_force"][int(r)] for lb, g, r in zip(labels, bt, rows)}
        fa, fb = by_label(a), by_label(b)
        assert set(fa) == set(fb)
        for lb in fa:
            np.testing.assert_array_equal(fa[lb], fb[lb])


def test_dask_local_cluster_gives_the_identical_file(tmp_path, reference):
    """Oracle: the spawned-worker run. The same batches on a dask LocalCluster (loopback) give
    a file whose every dataset and attribute is equal, apart from timestamps and wall times."""
    pytest.importorskip("distributed")
    res = run_study(load_study(SMOKE), tmp_path, workers=2, scheduler="local")
    _assert_same_file(res.path, reference)


def test_changed_study_is_refused_then_recomputes_only_changed_batches(tmp_path, reference):
    """A result of an older version of the study is never overwritten silently, and a changed
    study never reuses a batch whose inputs changed (it recomputes exactly those)."""
    import shutil
    out = tmp_path / "out"
    shutil.copytree(reference.parent, out)
    assert run_study(load_study(SMOKE), out).computed == []                  # up to date: nothing to do
    p = _write_study(tmp_path, "smoke", _smoke_text(**{
        'single = { "rail.file" = "data/rail/seed_table2_single.toml" }':
        'single = { "rail.file" = "data/rail/seed_table2_single.toml", "rail.modal_damping_ratio" = 0.01 }'}))
    s = load_study(p)
    with pytest.raises(RailbenchInputError, match="--overwrite"):
        run_study(s, out)
    res = run_study(s, out, overwrite=True)
    b0, b1 = batches(s)
    assert b0.name in res.computed and b1.name not in res.computed and res.reused == [b1.name]
    with h5py.File(res.path) as h, h5py.File(reference) as r:
        assert not np.array_equal(h[f"batches/{b0.name}/results/wheel_rail_force"][()],
                                  r[f"batches/{batches(load_study(SMOKE))[0].name}/results/wheel_rail_force"][()])


# ------------------------------------------------------------------------------------------
# CLI end to end
# ------------------------------------------------------------------------------------------
def test_cli_study_end_to_end(tmp_path):
    """run -> (restart: nothing to do) -> compare -> report -> export through the CLI; the HTML has
    every section and one embedded image per figure; the CSV's force column is the HDF5's."""
    runner = CliRunner()
    out = tmp_path / "results"
    r = runner.invoke(app, ["study", "run", str(SMOKE), "--out", str(out), "--workers", "2", "--quiet"])
    assert r.exit_code == 0, r.output
    h5 = out / "smoke.h5"
    assert runner.invoke(app, ["inspect", str(h5)]).exit_code == 0
    r = runner.invoke(app, ["study", "run", str(SMOKE), "--out", str(out), "--quiet"])
    assert r.exit_code == 0 and "up to date" in r.output
    r = runner.invoke(app, ["compare", str(h5), "--baseline", "single", "--store"])
    assert r.exit_code == 0, r.output
    assert "double, depth=0.0002" in r.output and "200-1000 Hz" in r.output
    with h5py.File(h5) as h:
        g = h["comparison/wheel_rail_force"]
        assert g.attrs["baseline"] == "model 'single'"
        assert list(g["baseline"].asstr()[()]) == ["single, depth=0.0001", "single, depth=0.0002"] * 2
        assert g["third_octave_difference_dB"].shape[0] == 4
    r = runner.invoke(app, ["compare", str(h5), "--baseline", "quad"])
    assert r.exit_code == 2 and "--baseline" in r.output
    r = runner.invoke(app, ["report", str(h5), "--out", str(tmp_path / "rep")])
    assert r.exit_code == 0, r.output
    html = (tmp_path / "rep" / "smoke.html").read_text()
    ids = re.findall(r'<section id="([^"]+)">', html)
    assert ids == ["summary", "time-histories", "spectra", "receptance", "bands", "differences", "variants",
                   "provenance"]
    n_png = len(list((tmp_path / "rep" / "smoke_figures").glob("*.png")))
    assert n_png >= 5 and html.count("data:image/png;base64,") == n_png
    assert (tmp_path / "rep" / "smoke.pdf").read_bytes()[:4] == b"%PDF"
    assert runner.invoke(app, ["report", str(h5), "--out", str(tmp_path / "rep")]).exit_code == 2   # no overwrite
    r = runner.invoke(app, ["export", str(h5), "--format", "csv", "--out", str(tmp_path / "csv")])
    assert r.exit_code == 0, r.output
    files = sorted((tmp_path / "csv").rglob("*.csv"))
    assert len(files) >= 5
    f = next(p for p in files if p.name.startswith("double") and "0.0002" in p.name)
    with open(f) as fh:
        rows = list(csv.reader(fh))
    assert rows[0][0] == "time [s]" and all("[" in c for c in rows[0])
    with h5py.File(h5) as h:
        force = h["batches"][sorted(h["batches"])[1]]["results/wheel_rail_force"][1, :, 0]
    col = rows[0].index("wheel_rail_force_wheel1 [N]")
    np.testing.assert_array_equal(np.array([float(x[col]) for x in rows[1:]]), force)
    r = runner.invoke(app, ["export", str(h5), "--format", "npz", "--out", str(tmp_path / "npz")])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["export", str(h5), "--format", "xls", "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "--format" in r.output


def test_study_and_comparison_files_open_in_xarray(reference, tmp_path):
    """Issue 12: a study file, and the same with /comparison stored, open with
    xarray.open_datatree(engine="h5netcdf") with named dimensions and units everywhere (the
    excitation tables' sample axes had no scale after the study's copy: 'mixing of labeled and
    unlabeled dimensions')."""
    import shutil

    from helpers import assert_netcdf_readable
    assert_netcdf_readable(reference)
    copy = tmp_path / "c.h5"
    shutil.copyfile(reference, copy)
    r = CliRunner().invoke(app, ["compare", str(copy), "--store"])
    assert r.exit_code == 0, r.output
    assert_netcdf_readable(copy)
    import workbench
    with workbench.open(copy) as tree:
        assert tree["comparison"].children and "batches" in tree.children
    with pytest.raises(RailbenchInputError):
        workbench.open(tmp_path / "missing.h5")


def test_cli_study_list_and_show():
    """The shipped studies are listed and expand; show prints the variant table with units and a cost."""
    runner = CliRunner()
    r = runner.invoke(app, ["study", "list"])
    assert r.exit_code == 0
    for name in ("paper-harmonic", "paper-polygon", "paper-random", "receptance-models"):
        assert name in r.output
    assert "INVALID" not in r.output
    r = runner.invoke(app, ["study", "show", "paper-polygon"])
    assert r.exit_code == 0, r.output
    assert "excitation.wheel.orders [-]" in r.output and "double, order=19" in r.output
    assert "estimated cost" in r.output
    # the sleeper-passing note: v / l_s = (300 / 3.6) / 0.6 = 138.9 Hz; half the 3 kHz cutoff holds
    # floor(1500 / 138.9) = 10 harmonics (the polygon study also compares up to 5 kHz)
    assert "sleeper passing v/l_s = 138.9 Hz, harmonics resolved within ~10 % up to n = 10" in r.output
    r = runner.invoke(app, ["study", "show", "no-such-study"])
    assert r.exit_code == 2 and "STUDY" in r.output


def test_paper_claims_are_computed_not_written(reference):
    """Oracle: the peak forces read straight from the HDF5 file. A 'change' claim is the percent
    change of the model against its baseline partner in the same case, averaged over cases; the
    verdict follows the tolerance; a 'value' claim is the metric itself."""
    from workbench.studies.paper import evaluate_claims
    from workbench.schema.results import load
    rf = load(reference)
    with h5py.File(reference) as h:
        labels = [x.decode() for x in h["study_variant"][()]]
        bt = [x.decode() for x in h["variant_table/batch"][()]]
        rows = h["variant_table/batch_row"][()]
        peak = {lb: h[f"batches/{g}/results/wheel_rail_force"][int(r), :, 0].max()
                for lb, g, r in zip(labels, bt, rows)}
    changes = [100 * (peak[f"double, depth={d}"] / peak[f"single, depth={d}"] - 1) for d in ("0.0001", "0.0002")]
    rf.paper = {"note": "NOTE", "claims": [
        {"claim": "c1", "metric": "peak_wheel_rail_force_N", "kind": "change", "model": "double",
         "baseline": "single", "paper": float(np.mean(changes)) + 1.0, "tolerance": 2.0},
        {"claim": "c2", "metric": "peak_wheel_rail_force_N", "kind": "change", "model": "double",
         "baseline": "single", "case": {"depth": "0.0002"}, "paper": changes[1] + 5.0, "tolerance": 2.0},
        {"claim": "c3", "metric": "peak_wheel_rail_force_N", "kind": "value", "model": "single",
         "case": {"depth": "0.0001"}, "paper": 1.0, "tolerance": 0.1},
        {"claim": "c4", "metric": "peak_wheel_rail_force_N", "kind": "change", "model": "double",
         "baseline": "single", "expect": "decrease" if changes[1] < 0 else "increase", "case": {"depth": "0.0002"}},
    ]}
    c1, c2, c3, c4 = evaluate_claims(rf)
    assert c1["verdict"] == "agrees" and f"{np.mean(changes):+.1f} %" in c1["ours"] and "over 2 cases" in c1["ours"]
    assert c2["verdict"] == "disagrees" and c2["ours"] == f"{changes[1]:+.1f} %" and "NOTE" in c2["sentence"]
    assert c3["verdict"] == "disagrees" and c3["ours"] == f"{peak['single, depth=0.0001'] / 1e3:.3g} kN"
    assert c4["verdict"] == "agrees"


def test_single_batch_is_split_over_spare_workers_with_identical_results(tmp_path, reference):
    """One batch and two workers: its variants are spread over two spawned processes; the
    results equal the reference run's, where the batch ran in one process."""
    text = _smoke_text(**{'single = { "rail.file" = "data/rail/seed_table2_single.toml" }\n': "",
                          'baseline = "single"': 'baseline = "double"'})
    res = run_study(load_study(_write_study(tmp_path, "one", text)), tmp_path / "out", workers=2)
    with h5py.File(res.path) as a, h5py.File(reference) as b:
        (ga,) = list(a["batches"].values())
        gb = b["batches"][sorted(b["batches"])[1]]
        assert ga.attrs["workers"] == 2 and gb.attrs["workers"] == 1
        for name in ("wheel_rail_force", "vehicle_acceleration", "rail_displacement_at_observation"):
            np.testing.assert_array_equal(ga[f"results/{name}"][()], gb[f"results/{name}"][()])


def test_extended_and_reduced_studies_reuse_every_stored_variant(tmp_path, reference):
    """Resumability is per variant: adding a level value computes only the new variants (one new
    batch per rail model); removing one computes nothing and the study file holds exactly the
    remaining variants (rows pruned from the stored batch), each equal to the reference's."""
    import shutil
    out = tmp_path / "out"
    shutil.copytree(reference.parent, out)
    ref_force = {}
    with h5py.File(reference) as h:
        for lb, g, r in zip(h["study_variant"].asstr()[()], h["variant_table/batch"].asstr()[()],
                            h["variant_table/batch_row"][()]):
            ref_force[lb] = h[f"batches/{g}/results/wheel_rail_force"][int(r)]
    more = _write_study(tmp_path, "smoke", _smoke_text(**{"values = [0.1e-3, 0.2e-3]": "values = [0.1e-3, 0.15e-3, 0.2e-3]"}))
    res = run_study(load_study(more), out, overwrite=True)
    assert len(res.reused) == 2 and len([c for c in res.computed if c != "receptance"]) == 2
    with h5py.File(res.path) as h:
        labels = list(h["study_variant"].asstr()[()])
        assert len(labels) == 6
        for lb, g, r in zip(labels, h["variant_table/batch"].asstr()[()], h["variant_table/batch_row"][()]):
            if lb in ref_force:
                np.testing.assert_array_equal(h[f"batches/{g}/results/wheel_rail_force"][int(r)], ref_force[lb])
    fewer = _write_study(tmp_path, "smoke", _smoke_text(**{"values = [0.1e-3, 0.2e-3]": "values = [0.2e-3]"}))
    res = run_study(load_study(fewer), out, overwrite=True)
    assert [c for c in res.computed if c != "receptance"] == []
    assert runner_ok(res.path)
    with h5py.File(res.path) as h:
        assert list(h["study_variant"].asstr()[()]) == ["single, depth=0.0002", "double, depth=0.0002"]
        for lb, g, r in zip(h["study_variant"].asstr()[()], h["variant_table/batch"].asstr()[()],
                            h["variant_table/batch_row"][()]):
            grp = h[f"batches/{g}"]
            assert grp["variant"].shape == (1,) and grp["results/wheel_rail_force"].shape[0] == 1
            assert grp["results/wheel_rail_force"].dims[0][0].name.endswith("/variant")
            np.testing.assert_array_equal(grp["results/wheel_rail_force"][int(r)], ref_force[lb])


def runner_ok(path: Path) -> bool:
    from workbench.schema.check import check_file
    return check_file(path) == []


def test_changed_settings_without_changed_inputs_are_not_silently_kept(tmp_path, reference):
    """A changed [compare] (or [paper], [receptance]) section makes the stored study file stale:
    refused without --overwrite; with it, nothing is recomputed and the file carries the new
    settings."""
    import json
    import shutil
    out = tmp_path / "out"
    shutil.copytree(reference.parent, out)
    p = _write_study(tmp_path, "smoke", _smoke_text(**{'baseline = "single"': 'baseline = "double"'}))
    with pytest.raises(RailbenchInputError, match="--overwrite"):
        run_study(load_study(p), out)
    res = run_study(load_study(p), out, overwrite=True)
    assert res.computed == []
    with h5py.File(res.path) as h:
        assert json.loads(h.attrs["compare_json"])["baseline"] == "double"


def test_a_batch_never_mixes_mode_counts(tmp_path):
    """Variants whose cutoffs give different mode counts are separate batches in a study, and a
    hand-made batch that mixes them is refused (it would silently give one variant the other's
    modes)."""
    from helpers import config_text
    from workbench.inputs.config import load_config_text
    from workbench.engine.runner import prepare
    p = _write_study(tmp_path, "cut", _smoke_text(**{
        'double = { "rail.file" = "data/rail/seed_table2_double.toml" }':
        'single-8kHz = { "rail.file" = "data/rail/seed_table2_single.toml", "rail.cutoff_frequency_Hz" = 8000.0 }'}))
    bl = batches(load_study(p))
    assert [sorted({v.config.rail.cutoff_frequency_Hz for v in b.variants}) for b in bl] == [[3000.0], [8000.0]]
    variants, _ = load_config_text(config_text(duration=0.01) + '\n[[variants]]\nlabel = "a"\n\n[[variants]]\n'
                                   'label = "b"\nset = { "rail.cutoff_frequency_Hz" = 6000.0 }\n')
    with pytest.raises(RailbenchInputError, match="rail.cutoff_frequency_Hz"):
        prepare(variants)


def test_claims_may_name_levels_the_quick_size_drops(tmp_path):
    """A claim about a model that only the full size runs is valid at both sizes (the check uses
    every level of the axis); a misspelt one is refused at both."""
    claim = ('[[paper.claims]]\nclaim = "c"\nmetric = "peak_wheel_rail_force_N"\nmodel = "{m}"\nbaseline = "single"\n\n'
             "[receptance]")
    quick = '[size.quick]\nlevels = { rail = ["single"] }\n"run.duration_s" = 0.025'
    for size in ("quick", "full"):
        ok = _write_study(tmp_path, "ok", _smoke_text(**{"[receptance]": claim.format(m="double"),
                                                          '[size.quick]\n"run.duration_s" = 0.025': quick}))
        s = load_study(ok, size)
        assert [v.levels["rail"] for v in s.variants][-1] == ("single" if size == "quick" else "double")
        bad = _write_study(tmp_path, "bad", _smoke_text(**{"[receptance]": claim.format(m="duble"),
                                                            '[size.quick]\n"run.duration_s" = 0.025': quick}))
        with pytest.raises(RailbenchInputError, match="paper.claims"):
            load_study(bad, size)


def test_paper_section_keys_and_claim_numbers_are_checked(tmp_path):
    """Issue 11, item 15: an unknown [paper] key (``claimz``) used to drop every claim silently; it is
    refused with a "did you mean"; a NaN or negative tolerance is refused naming the field."""
    claim = ('[[paper.claims]]\nclaim = "c"\nmetric = "peak_wheel_rail_force_N"\nmodel = "double"\nbaseline = "single"\n'
             '{extra}\n\n[receptance]')
    bad_key = _write_study(tmp_path, "k", _smoke_text(**{"[receptance]": claim.format(extra="").replace(
        "[[paper.claims]]", "[[paper.claimz]]")}))
    with pytest.raises(RailbenchInputError, match=r"paper.claimz.*did you mean 'claims'"):
        load_study(bad_key)
    for value, match in (("nan", "finite"), ("-1.0", ">= 0")):
        p = _write_study(tmp_path, "t", _smoke_text(**{"[receptance]": claim.format(extra=f"tolerance = {value}")}))
        with pytest.raises(RailbenchInputError, match=rf"paper.claims\[0\].tolerance.*{match}"):
            load_study(p)


def test_sweep_labels_stay_distinct_for_close_values():
    """Issue 11, item 6: %g labels collided ([4.0e7, 4.0000001e7] -> both '4e+07', then 'labels must be
    unique'); labels now use %g only where it reads back as the same number."""
    from helpers import config_text
    from workbench.inputs.config import load_config_text
    variants, _ = load_config_text(config_text(duration=0.01) +
                                   '\n[sweep]\n"track.pad_stiffness_N_per_m" = [4.0e7, 4.0000001e7, 6.0e7]\n')
    labels = [v.label for v in variants]
    assert labels == ["pad_stiffness_N_per_m=4e+07", "pad_stiffness_N_per_m=40000001.0", "pad_stiffness_N_per_m=6e+07"]


@pytest.mark.parametrize("size", ["quick", "full"])
def test_every_shipped_study_loads_and_passes_the_preflight(size):
    """Oracle: the study-file rules (docs/studies.md) and the engine's preflight (sizes, shared
    batch fields): every study under studies/ loads at both sizes and every batch of it is
    accepted by `study show`'s checks, so none fails only when a user runs it."""
    from workbench.studies.study import list_studies, load_study
    from workbench.studies.study_run import check_study
    names = list_studies()
    assert {"paper-harmonic", "paper-polygon", "paper-random", "receptance-models", "harmonic-dip-position"} <= set(names)
    for name in names:
        check_study(load_study(name, size))
