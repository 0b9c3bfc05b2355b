"""Issue 11, the result-file side: one regression test per item.

* 3: a tiny crafted file declaring huge datasets is refused from its metadata, memory bounded;
* 11: a read-only output folder is refused before any work, nothing written;
* 12: damaged files (a bit-flipped gzip chunk, a dataset or /time replaced by a group, missing
  /model attributes, a broken _config_json row) are named by the one checker in every reader, and
  a read error after the check is still a clean exit 2;
* 17: atomic writers fsync the file before the rename and its folder after it;
* 18: ``compare`` changes no file unless asked (--store, or --out for a copy).
"""

from __future__ import annotations

import hashlib
import importlib
import os
import shutil
import subprocess
import time
import tracemalloc
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from helpers import config_text
from workbench.schema import store
from workbench.schema import check as schema_check
from workbench.schema import files as schema_files
from workbench.schema import layout as schema_layout
from workbench.cli import app
from workbench.errors import RailbenchInputError

runner = CliRunner()
VARIANTS = ('\n[[variants]]\nlabel = "a"\n\n[[variants]]\nlabel = "soft"\n'
            'set = { "track.pad_stiffness_N_per_m" = 3e7 }\n')


def _digest(p: Path) -> tuple[str, int]:
    return hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns


def _clean(res) -> bool:
    """No Python traceback escaped the command."""
    return (res.exception is None or isinstance(res.exception, SystemExit)) and "Traceback" not in res.output


@pytest.fixture(scope="module")
def sim_h5(tmp_path_factory) -> Path:
    """A small valid simulate file (two variants, 0.02 s) written by the real writer
    (store.write_result) from a prepared batch with synthetic outputs: the readers' input
    without compiling the kernel (the file's numbers are not physics, its layout is)."""
    from kernels import layout as LY
    from workbench.inputs.config import dumps_toml, load_config_text
    from workbench.engine.runner import RunResult, prepare
    variants, doc = load_config_text(config_text(duration=0.02, start=0.3, dt=2.5e-5, cutoff=600.0) + VARIANTS)
    b = prepare(variants)
    V, T, nl = b.V, b.n_out, b.models[0].n_layers
    rng = np.random.default_rng(1)
    t = np.arange(T) * b.decim * b.dt_s

    def sig(*tail):
        wave = np.sin(2 * np.pi * 300 * t).reshape((1, T) + (1,) * len(tail))
        return wave + 1e-3 * rng.standard_normal((V, T) + tail)
    P = np.array([s.wheel_load_N for s in b.statics])
    arrays = dict(o_force=P[:, None, :] * (1 + 0.1 * sig(4)), o_veh=1e-3 * sig(3, 10), o_wr=1e-3 * sig(3, 4),
                  o_obs=1e-3 * sig(2, nl, len(b.obs_x_m)), o_pad=1e4 * sig(len(b.obs_sleepers)),
                  diag=np.zeros((V, LY.N_DG), dtype=np.int32))
    out = tmp_path_factory.mktemp("sim") / "r.h5"
    store.write_result(RunResult(batch=b, arrays=arrays, arch="cpu", workers=1, wall_s=0.0), out, doc,
                       dumps_toml(doc))
    assert schema_check.check_file(out) == []
    return out


@pytest.fixture
def sim(sim_h5, tmp_path) -> Path:
    p = tmp_path / "r.h5"
    shutil.copyfile(sim_h5, p)
    return p


def _readers(p: Path, tmp_path: Path) -> dict[str, list[str]]:
    return {"compare": ["compare", str(p)],
            "report": ["report", str(p), "--out", str(tmp_path / "rep")],
            "export": ["export", str(p), "--out", str(tmp_path / "exp")],
            "export-npz": ["export", str(p), "--format", "npz", "--out", str(tmp_path / "npz")]}


# ------------------------------------------------------------------------------------------
# Item 3: declared sizes are checked before any data is read
# ------------------------------------------------------------------------------------------
def _crafted(path: Path, T: int, T_results: int | None = None) -> Path:
    """A file laid out like a simulate file whose datasets declare [2, T, ...] but hold no data
    (a few KB on disk)."""
    Tr = T if T_results is None else T_results
    V = 2
    with h5py.File(path, "w") as h:
        for k in schema_layout.ROOT_ATTRS:
            h.attrs[k] = "{}" if k == "seeds_json" else "x"
        h.attrs["schema_version"] = schema_layout.SCHEMA_VERSION
        h.attrs["kind"] = "simulation"
        sizes = {"time": T, "variant": V, "wheel": 4, "vehicle_dof": 10, "observation_point": 2,
                 "observation_sleeper": 2, "rail_layer": 1}
        for s, n in sizes.items():
            if s == "time":
                h.create_dataset(s, shape=(n,), dtype="f8", chunks=(min(n, 2**20),))
            elif schema_layout.SCALE_KINDS[s] == schema_layout.STRING_KINDS:
                h.create_dataset(s, data=np.array([f"{s}{i}" for i in range(n)], dtype=h5py.string_dtype()))
            else:
                h.create_dataset(s, data=np.arange(n))
        sizes["time"] = Tr
        g, m = h.create_group("results"), h.create_group("model")
        for grp, table in ((g, schema_layout.RESULTS), (m, schema_layout.MODEL)):
            for name, (dims, units, _) in table.items():
                shape = tuple(sizes[d] for d in dims)
                chunks = tuple(min(s, 2**16) for s in shape)
                ds = grp.create_dataset(name, shape=shape, dtype="f8", chunks=chunks, compression="gzip")
                ds.attrs["units"] = units
        for k in schema_layout.MODEL_ATTRS:
            m.attrs[k] = 1
        m.attrs["n_steps"] = T - 1
        vt = h.create_group("variant_table")
        vt.create_dataset("_config_json", data=np.array(['{"rail": {"model": "x"}}'] * V,
                                                        dtype=h5py.string_dtype()))
    return path


@pytest.mark.parametrize("consistent", [True, False], ids=["huge-time-axis", "results-larger-than-time-axis"])
def test_item3_crafted_huge_declared_shapes_are_refused_without_reading(tmp_path, consistent):
    """Oracle: the issue's file (2 x 3e8 x 4 float datasets in a few KB): every reader refuses it,
    naming the object, within seconds and a few MB of Python memory (reading one such dataset
    would take 19 GB)."""
    p = _crafted(tmp_path / "big.h5", 300_000_000 if consistent else 400, None if consistent else 300_000_000)
    assert p.stat().st_size < 200_000
    for mod in ("workbench.analysis.compare", "workbench.schema.export", "workbench.report.report"):   # their own memory is not measured
        importlib.import_module(mod)
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        problems = schema_check.check_file(p)
        res = runner.invoke(app, ["inspect", str(p)])
        outs = {k: runner.invoke(app, args) for k, args in _readers(p, tmp_path).items()}
        with pytest.raises(RailbenchInputError):
            from workbench.schema.results import load
            load(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert time.perf_counter() - t0 < 30
    assert peak < 64 * 2**20, peak
    if consistent:
        assert any("declare" in x and schema_check.READ_LIMIT_ENV in x for x in problems), problems
    else:
        assert any(x.startswith("/results/wheel_rail_force: has shape (2, 300000000, 4), expected (2, 400, 4)")
                   for x in problems), problems
    assert res.exit_code == 1 and _clean(res) and "FAILED" in res.output
    for name, r in outs.items():
        assert r.exit_code == 2 and _clean(r), (name, r.output)
        assert "FILE" in r.output and ("declare" in r.output or "/results/" in r.output), (name, r.output)
    assert not (tmp_path / "rep").exists() and not (tmp_path / "exp").exists() and not (tmp_path / "npz").exists()


def test_item3_unwritten_chunks_are_named_even_above_a_lifted_limit(tmp_path, monkeypatch):
    """With the read limit lifted (RAILBENCH_MAX_READ_BYTES), the crafted file is still refused
    from its metadata: its chunks are not in the file."""
    monkeypatch.setenv(schema_check.READ_LIMIT_ENV, str(10**15))
    p = _crafted(tmp_path / "big.h5", 300_000_000)
    tracemalloc.start()
    try:
        problems = schema_check.check_file(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 64 * 2**20
    assert any(x.startswith("/results/wheel_rail_force: only 0 of its") for x in problems), problems
    assert any(x.startswith("/time: only 0 of its") for x in problems), problems


def test_item3_check_reads_in_bounded_blocks(sim, monkeypatch):
    """Oracle: a valid file still passes when the checker may read only 4 KB at a time, and it then
    reads the largest dataset in many blocks (never whole)."""
    monkeypatch.setattr(schema_check, "BLOCK_BYTES", 4096)
    reads: dict[str, int] = {}
    real = schema_check._blocks

    def counting(ds):
        for sel in real(ds):
            reads[ds.name] = reads.get(ds.name, 0) + 1
            yield sel
    monkeypatch.setattr(schema_check, "_blocks", counting)
    assert schema_check.check_file(sim) == []
    with h5py.File(sim) as h:
        nbytes = h["results/vehicle_displacement"].nbytes
    assert nbytes > 4 * 4096 and reads["/results/vehicle_displacement"] >= 2


# ------------------------------------------------------------------------------------------
# Item 11: a read-only output folder is refused first
# ------------------------------------------------------------------------------------------
@pytest.fixture
def readonly_dir(tmp_path):
    """A folder in which no file can be created: mode 0o555, or (as root, who ignores modes) the
    immutable attribute; skipped where neither holds."""
    d = tmp_path / "ro"
    d.mkdir()
    (d / "in.h5").write_bytes(b"")          # placeholder, replaced by tests that need an input there
    state = {"chattr": False}

    def lock():
        os.chmod(d, 0o555)
        if _writable(d):
            r = subprocess.run(["chattr", "+i", str(d)], capture_output=True)
            state["chattr"] = r.returncode == 0
        if _writable(d):
            unlock()
            pytest.skip("cannot make a read-only folder here")

    def unlock():
        if state["chattr"]:
            subprocess.run(["chattr", "-i", str(d)], capture_output=True)
        os.chmod(d, 0o755)
    yield d, lock
    unlock()


def _writable(d: Path) -> bool:
    try:
        (d / ".probe").write_bytes(b"")
    except OSError:
        return False
    (d / ".probe").unlink()
    return True


def test_item11_check_target_refuses_a_read_only_folder_and_creates_nothing(readonly_dir):
    d, lock = readonly_dir
    lock()
    for target in (d / "r.h5", d / "sub" / "deeper" / "r.h5"):
        with pytest.raises(RailbenchInputError) as ei:
            schema_files.check_target(target, overwrite=False)
        assert ei.value.field == "--out" and "cannot create files in" in str(ei.value) and str(d) in str(ei.value)
    assert sorted(p.name for p in d.iterdir()) == ["in.h5"]


def test_item11_check_target_creates_no_folder(tmp_path):
    p = schema_files.check_target(tmp_path / "a" / "b" / "r.h5", overwrite=False)
    assert p == tmp_path / "a" / "b" / "r.h5" and not (tmp_path / "a").exists()
    with pytest.raises(RailbenchInputError, match="is a file, not a folder"):
        (tmp_path / "f").write_text("x")
        schema_files.check_target(tmp_path / "f" / "r.h5", overwrite=False)


def test_item11_every_writer_refuses_a_read_only_folder_before_work(sim, readonly_dir, tmp_path, monkeypatch):
    """simulate, receptance, compare --out / --store, report and export: exit 2 naming the option
    and the folder, before the input is even read (the readers are replaced by a tripwire), and
    nothing is written."""
    d, lock = readonly_dir
    shutil.copyfile(sim, d / "in.h5")
    lock()
    before = _digest(d / "in.h5")

    def tripwire(*a, **k):
        raise AssertionError("heavy work started before the output folder was checked")
    import workbench.inputs.config
    import workbench.schema.results
    monkeypatch.setattr(workbench.schema.results, "load", tripwire)
    monkeypatch.setattr(workbench.inputs.config, "load_config", tripwire)
    cfg = tmp_path / "c.toml"
    cfg.write_text(config_text(duration=0.003, start=0.05))
    cases = {
        "simulate": (["simulate", str(cfg), "--out", str(d / "r.h5"), "--quiet"], "--out"),
        "simulate-sub": (["simulate", str(cfg), "--out", str(d / "new" / "r.h5"), "--quiet"], "--out"),
        "receptance": (["receptance", str(cfg), "--out", str(d / "rec.h5")], "--out"),
        "compare-out": (["compare", str(sim), "--out", str(d / "c.h5")], "--out"),
        "compare-store": (["compare", str(d / "in.h5"), "--store"], "--store"),
        "report": (["report", str(sim), "--out", str(d / "rep")], "--out"),
        "export": (["export", str(sim), "--out", str(d / "exp")], "--out"),
        "export-npz": (["export", str(sim), "--format", "npz", "--out", str(d)], "--out"),
    }
    for name, (args, field) in cases.items():
        r = runner.invoke(app, args)
        assert r.exit_code == 2 and _clean(r), (name, r.output)
        assert f"{field} = " in r.output and "cannot create files in" in r.output and str(d) in r.output, (name, r.output)
    assert sorted(p.name for p in d.iterdir()) == ["in.h5"] and _digest(d / "in.h5") == before


# ------------------------------------------------------------------------------------------
# Item 12: damaged files, one checker in every reader
# ------------------------------------------------------------------------------------------
def _flip_chunk(p: Path, name: str = "results/wheel_rail_force") -> None:
    with h5py.File(p, "r") as h:
        info = h[name].id.get_chunk_info(0)
    with open(p, "r+b") as fh:
        fh.seek(info.byte_offset + info.size // 2)
        b = fh.read(8)
        fh.seek(info.byte_offset + info.size // 2)
        fh.write(bytes(x ^ 0xFF for x in b))


def _dataset_to_group(p: Path, name: str) -> None:
    with h5py.File(p, "a") as h:
        del h[name]
        h.create_group(name)


def _drop_model_attr(p: Path) -> None:
    with h5py.File(p, "a") as h:
        del h["model"].attrs["rail_length_m"]


def _break_config(p: Path) -> None:
    with h5py.File(p, "a") as h:
        h["variant_table/_config_json"][1] = "{not json"


DAMAGE = {
    "bit-flipped-gzip-chunk": (_flip_chunk, "/results/wheel_rail_force: cannot be read"),
    "dataset-replaced-by-group": (lambda p: _dataset_to_group(p, "results/wheel_rail_force"),
                                  "/results/wheel_rail_force: is a group, expected a dataset"),
    "time-replaced-by-group": (lambda p: _dataset_to_group(p, "time"), "/time: is a group, expected a dataset"),
    "model-attribute-missing": (_drop_model_attr, "/model: attribute 'rail_length_m' missing"),
    "config-json-broken": (_break_config, "/variant_table/_config_json: row 1 is not a JSON object"),
}


@pytest.mark.parametrize("kind", list(DAMAGE))
def test_item12_damaged_file_is_named_by_every_reader(sim, tmp_path, kind):
    """Oracle: the damage we made. inspect lists it (exit 1); compare, report, export and
    workbench.schema.results.load refuse the file with exit 2 / RailbenchInputError naming the same HDF5
    object; no traceback, nothing written, the file unchanged."""
    from workbench.schema.results import load
    damage, expect = DAMAGE[kind]
    damage(sim)
    before = _digest(sim)
    problems = schema_check.check_file(sim)
    assert any(x.startswith(expect) for x in problems), problems
    r = runner.invoke(app, ["inspect", str(sim)])
    assert r.exit_code == 1 and _clean(r) and expect in r.output, r.output
    obj = expect.split(":")[0]
    for name, args in _readers(sim, tmp_path).items():
        r = runner.invoke(app, args)
        assert r.exit_code == 2 and _clean(r), (name, r.output)
        assert "FILE = " in r.output and obj in r.output, (name, r.output)
    with pytest.raises(RailbenchInputError) as ei:
        load(sim)
    assert obj in str(ei.value)
    assert _digest(sim) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5"]


def test_item12_read_error_after_the_check_is_a_clean_exit(sim, tmp_path, monkeypatch):
    """A chunk that goes bad between the check and the read (simulated: the checker passes
    everything) still ends as exit 2 naming the file and the object, never a traceback."""
    from workbench.schema.results import load
    _flip_chunk(sim)
    monkeypatch.setattr(schema_check, "check_file", lambda path: [])
    for name, args in _readers(sim, tmp_path).items():
        r = runner.invoke(app, args)
        assert r.exit_code == 2 and _clean(r), (name, r.output)
        assert "/results/wheel_rail_force" in r.output and "cannot be read" in r.output, (name, r.output)
    with pytest.raises(RailbenchInputError, match="/results/wheel_rail_force"):
        load(sim)


def test_item12_not_hdf5_and_unknown_kind(tmp_path):
    p = tmp_path / "x.h5"
    p.write_bytes(b"not an hdf5 file" * 10)
    assert schema_check.check_file(p)[0].startswith("cannot open as HDF5")
    r = runner.invoke(app, ["compare", str(p)])
    assert r.exit_code == 2 and _clean(r) and "cannot open as HDF5" in r.output
    with h5py.File(p, "w") as h:
        h.attrs["kind"] = "spreadsheet"
    assert any("attribute 'kind' = 'spreadsheet'" in x for x in schema_check.check_file(p))


# ------------------------------------------------------------------------------------------
# Item 17: durable writes
# ------------------------------------------------------------------------------------------
@pytest.fixture
def sync_log(monkeypatch):
    """Records ('fsync', path) and ('replace', src, dst) in order."""
    log: list[tuple] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        log.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        return real_fsync(fd)

    def replace(src, dst, *a, **k):
        log.append(("replace", str(Path(src).resolve()), str(Path(dst).resolve())))
        return real_replace(src, dst, *a, **k)
    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    return log


def _assert_durable(log: list[tuple], final: Path) -> None:
    """The temporary file behind ``final`` was fsynced before its rename, the folder after it."""
    final = final.resolve()
    i = next(k for k, e in enumerate(log) if e[0] == "replace" and e[2] == str(final))
    tmp = log[i][1]
    assert ("fsync", tmp) in log[:i], (tmp, log)
    assert ("fsync", str(final.parent)) in log[i + 1:], log


def test_item17_atomic_h5_fsyncs_file_and_folder(tmp_path, sync_log):
    p = tmp_path / "sub" / "x.h5"
    with schema_files.atomic_h5(p, overwrite=False) as h:
        h["x"] = np.arange(3)
    _assert_durable(sync_log, p)


def test_item17_compare_store_and_export_are_durable(sim, tmp_path, sync_log):
    r = runner.invoke(app, ["compare", str(sim), "--store"])
    assert r.exit_code == 0, r.output
    _assert_durable(sync_log, sim)
    sync_log.clear()
    r = runner.invoke(app, ["compare", str(sim), "--out", str(tmp_path / "copy.h5")])
    assert r.exit_code == 0, r.output
    _assert_durable(sync_log, tmp_path / "copy.h5")
    sync_log.clear()
    r = runner.invoke(app, ["export", str(sim), "--out", str(tmp_path / "exp")])
    assert r.exit_code == 0, r.output
    for name in ("a.csv", "soft.csv", "variants.csv"):
        _assert_durable(sync_log, tmp_path / "exp" / "r" / name)
    sync_log.clear()
    r = runner.invoke(app, ["export", str(sim), "--format", "npz", "--out", str(tmp_path / "npz")])
    assert r.exit_code == 0, r.output
    _assert_durable(sync_log, tmp_path / "npz" / "r.npz")


def test_item17_report_is_durable(sim, tmp_path, sync_log, monkeypatch):
    """The report's HTML, PDF and figure files (sections cut down to one figure: the writing is
    under test, not the drawing)."""
    import matplotlib.pyplot as plt

    from workbench.report import blocks, report
    fig = plt.figure(figsize=(2, 1))
    monkeypatch.setattr(report, "build_sections", lambda rf, *rest: [blocks.Section(
        "summary", [blocks.Para("x"), blocks.Fig("one", fig, "a figure")])])
    paths = report.write_report(sim, tmp_path / "rep")
    plt.close(fig)
    assert len(paths["figures"]) == 1
    for p in [paths["html"], paths["pdf"], *paths["figures"]]:
        _assert_durable(sync_log, p)


# ------------------------------------------------------------------------------------------
# Item 18: compare changes nothing unless asked
# ------------------------------------------------------------------------------------------
def test_item18_compare_prints_only_by_default(sim):
    before = _digest(sim)
    r = runner.invoke(app, ["compare", str(sim), "--baseline", "a"])
    assert r.exit_code == 0, r.output
    assert "200-1000 Hz" in r.output and "stored" not in r.output
    assert _digest(sim) == before and sorted(p.name for p in sim.parent.iterdir()) == ["r.h5"]


def test_item18_compare_store_and_out(sim, tmp_path):
    """--store adds /comparison to FILE (which still passes inspect); --out writes a copy with it
    and leaves FILE unchanged; an existing --out needs --overwrite; --store with --out, or --out
    naming FILE itself, are refused."""
    before = _digest(sim)
    copy = tmp_path / "copy.h5"
    r = runner.invoke(app, ["compare", str(sim), "--baseline", "a", "--out", str(copy)])
    assert r.exit_code == 0 and f"stored /comparison/wheel_rail_force in {copy}" in r.output, r.output
    assert _digest(sim) == before
    with h5py.File(copy) as h, h5py.File(sim) as src:
        assert h["comparison/wheel_rail_force"].attrs["baseline"] == "variant 'a'"
        assert "comparison" not in src
        np.testing.assert_array_equal(h["results/wheel_rail_force"][()], src["results/wheel_rail_force"][()])
    assert schema_check.check_file(copy) == []
    copy_before = _digest(copy)
    for args, field in ((["--out", str(copy)], "--out"), (["--store", "--out", str(tmp_path / "x.h5")], "--out"),
                        (["--out", str(sim)], "--out")):
        r = runner.invoke(app, ["compare", str(sim), *args])
        assert r.exit_code == 2 and f"{field} = " in r.output, (args, r.output)
    assert _digest(copy) == copy_before and _digest(sim) == before and not (tmp_path / "x.h5").exists()
    r = runner.invoke(app, ["compare", str(sim), "--out", str(copy), "--overwrite", "--output", "rail_acceleration_under_wheel"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["compare", str(sim), "--store"])
    assert r.exit_code == 0 and f"stored /comparison/wheel_rail_force in {sim}" in r.output, r.output
    with h5py.File(sim) as h:
        assert "comparison/wheel_rail_force" in h
    # a stored comparison is not replaced silently (it was, by a second --store with another baseline)
    stored = _digest(sim)
    r = runner.invoke(app, ["compare", str(sim), "--store", "--baseline", "a"])
    assert r.exit_code == 2 and "--store = " in r.output and "--overwrite" in r.output, r.output
    assert _digest(sim) == stored
    r = runner.invoke(app, ["compare", str(sim), "--store", "--baseline", "a", "--overwrite"])
    assert r.exit_code == 0, r.output
    with h5py.File(sim) as h:
        assert h["comparison/wheel_rail_force"].attrs["baseline"] == "variant 'a'"
    assert runner.invoke(app, ["inspect", str(sim)]).exit_code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["copy.h5", "r.h5"]
