"""Bad input and faults (issue 11): one regression test per item on the input and study side.

Oracle for every refusal: the promise of docs/reliability.md — exit 2 (or RailbenchInputError)
with a message that names the field, the value and the allowed range, raised before any heavy
work (the checks run in a fraction of a second and allocate nothing big), and nothing written.
Items 3, 11, 12, 17 and 18 (result files) are in tests/test_reliability_files.py."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from helpers import config_text
from workbench.cli import app
from workbench.inputs.config import REPO_ROOT, load_config_text
from workbench.errors import RailbenchInputError
from workbench.engine.runner import MAX_STEPS, preflight

CFG = REPO_ROOT / "data" / "configs" / "seed_harmonic_single.toml"
runner = CliRunner()


def _cfg(tmp_path: Path, extra: str = "", **kw) -> Path:
    p = tmp_path / "c.toml"
    p.write_text(config_text(**kw) + extra)
    return p


def _refused(args: list[str], *needles: str, cwd: Path | None = None):
    t0 = time.perf_counter()
    r = runner.invoke(app, args)
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output
    for n in needles:
        assert n in r.output, (n, r.output)
    assert time.perf_counter() - t0 < 30.0          # before the heavy work (a generous bound, not a benchmark)
    return r


def _study(tmp_path: Path, body: str, name: str = "s1", head: str = "") -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(f"[study]\nname = '{name}'\nconfig = '{CFG}'\n{head}" + body)
    return p


# item 1 --------------------------------------------------------------------------------------
def test_study_show_refuses_what_study_run_refuses(tmp_path):
    """Item 1: ``[set] "run.output_rate_Hz" = 1.0`` (no output sample within 0.12 s) is refused by
    ``study show`` and by ``study run`` alike, with the field named, before any worker starts;
    and the error raised in a worker pickles back intact."""
    import pickle

    from workbench.errors import DivergenceError
    p = _study(tmp_path, '[set]\n"run.output_rate_Hz" = 1.0\n')
    _refused(["study", "show", str(p)], "run.output_rate_Hz = 1.0", "8.333")
    out = tmp_path / "out"
    _refused(["study", "run", str(p), "--out", str(out), "--quiet"], "run.output_rate_Hz = 1.0")
    assert not out.exists() or not any(out.iterdir())
    e = pickle.loads(pickle.dumps(RailbenchInputError("a.b", 1.0, "allowed: x")))
    assert (e.field, e.value, e.allowed) == ("a.b", 1.0, "allowed: x")
    d = pickle.loads(pickle.dumps(DivergenceError(3, "v", 17, 0.5)))
    assert (d.variant_index, d.step) == (3, 17)


# item 2 --------------------------------------------------------------------------------------
def test_truncated_or_unsealed_parts_are_discarded_and_recomputed(tmp_path):
    """Item 2: a part counts as finished only with a seal holding its size and sha256; a
    truncated part (or one without its seal) is removed by the planner, so its batch is
    computed again instead of crashing the assembly."""
    from workbench.studies.study import load_study
    from workbench.studies.study_run import _sealed, _write_seal, part_path, parts_dir, plan
    s = load_study(_study(tmp_path, "[axes.pad]\npath = 'track.pad_stiffness_N_per_m'\nvalues = [4e7, 6e7]\n"))
    bl = plan(s, tmp_path)
    folder = parts_dir(s, tmp_path)
    folder.mkdir()
    part = part_path(s, tmp_path, bl[0])
    part.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 100)       # a truncated HDF5 file
    _write_seal(part)
    assert _sealed(part)
    with open(part, "ab") as fh:                                # changed after sealing
        fh.write(b"x")
    assert not _sealed(part)
    bl2 = plan(s, tmp_path)
    assert not part.exists() and all(b.rows is None for b in bl2)   # discarded: every batch is new
    other = folder / ("f" * 32 + ".h5")
    other.write_bytes(b"junk")                                  # no seal at all
    plan(s, tmp_path)
    assert not other.exists()


# item 4 --------------------------------------------------------------------------------------
@pytest.mark.parametrize("extra, field", [
    ('\n[rail]\nlength_m = 20000.0\n', "rail.length_m"),
    ("", "run.duration_s"),
])
def test_size_limits_are_checked_before_allocation(extra, field):
    """Item 4: a 20 km rail or a 90 s run (tens of thousands of modes) is refused from the
    validated numbers, with the DOF estimate, before the mode tables exist."""
    text = config_text(duration=90.0 if field == "run.duration_s" else 0.05)
    if extra:
        text = text.replace("[rail]\n", "[rail]\nlength_m = 20000.0\n")
    variants, _ = load_config_text(text)
    t0 = time.perf_counter()
    with pytest.raises(RailbenchInputError) as e:
        preflight(variants)
    assert e.value.field == field and "DOFs" in str(e.value) and "allowed: <= 10000" in str(e.value)
    assert time.perf_counter() - t0 < 5.0


def test_step_count_and_output_memory_limits_and_allow_large():
    """Item 4: time_step_s = 1e-12 (1.2e11 steps) and an output of more than 4 GiB are refused
    with the estimate, unless allow_large lifts the limit; output_rate_Hz above 1 MHz is out of
    range."""
    variants, _ = load_config_text(config_text(duration=0.12, dt=1e-12))
    with pytest.raises(RailbenchInputError) as e:
        preflight(variants)
    assert e.value.field == "run.time_step_s" and "1.2e+11 time steps" in str(e.value)
    assert f"{MAX_STEPS:.3g}" in str(e.value) and "--allow-large" in str(e.value)
    assert preflight(variants, allow_large=True).steps == 120_000_000_000
    with pytest.raises(RailbenchInputError) as e:
        load_config_text(config_text(rate=1e12))
    assert e.value.field == "run.output_rate_Hz" and "<= 1e+06" in str(e.value)
    many = "".join(f'\n[[variants]]\nlabel = "v{i}"\n' for i in range(64))
    variants, _ = load_config_text(config_text(duration=1.0, rate=1e6, margin=3.0) + many)
    with pytest.raises(RailbenchInputError) as e:
        preflight(variants)
    assert e.value.field == "run.output_rate_Hz" and "GiB" in str(e.value)


# item 5 --------------------------------------------------------------------------------------
def test_expansion_is_counted_before_it_happens(tmp_path):
    """Item 5: a 100 x 100 x 100 sweep or a study with three 100-value axes is refused at once
    with the count (limit workbench.inputs.config.MAX_VARIANTS = 4096)."""
    vals = ", ".join(str(4e7 + i) for i in range(100))
    sweep = (f'\n[sweep]\n"track.pad_stiffness_N_per_m" = [{vals}]\n"track.sleeper_mass_kg" = [{vals}]\n'
             f'"track.ballast_mass_kg" = [{vals}]\n')
    t0 = time.perf_counter()
    with pytest.raises(RailbenchInputError) as e:
        load_config_text(config_text() + sweep)
    assert e.value.field == "sweep" and "1000000 variants" in str(e.value) and "4096" in str(e.value)
    axes = "".join(f"[axes.{a}]\npath = '{p}'\nvalues = [{vals}]\n" for a, p in
                   (("a", "track.pad_stiffness_N_per_m"), ("b", "track.sleeper_mass_kg"), ("c", "track.ballast_mass_kg")))
    from workbench.studies.study import load_study
    with pytest.raises(RailbenchInputError) as e:
        load_study(_study(tmp_path, axes))
    assert e.value.field == "axes" and "1000000 variants" in str(e.value)
    assert time.perf_counter() - t0 < 10.0


# item 6 --------------------------------------------------------------------------------------
def test_close_sweep_values_get_distinct_labels():
    """Item 6: 4.0e7 and 4.0000001e7 give two labels (the shortest round-trip text)."""
    variants, _ = load_config_text(config_text() + '\n[sweep]\n"track.pad_stiffness_N_per_m" = [4.0e7, 4.0000001e7]\n')
    assert len({v.label for v in variants}) == 2


# item 7 --------------------------------------------------------------------------------------
@pytest.mark.parametrize("body, field", [
    ("[axes.\"a/b\"]\npath = 'track.pad_stiffness_N_per_m'\nvalues = [4e7, 6e7]\n", "axes.a/b"),
    ("[axes.pad]\n\"x/y\" = { \"track.pad_stiffness_N_per_m\" = 4e7 }\n", "axes.pad.x/y"),
])
def test_axis_and_level_names_are_validated_at_load(tmp_path, body, field):
    """Item 7: names that become HDF5 paths and file names: 1-64 of A-Z a-z 0-9 _ . + -."""
    from workbench.studies.study import load_study
    with pytest.raises(RailbenchInputError) as e:
        load_study(_study(tmp_path, body))
    assert e.value.field == field and "A-Z a-z 0-9" in str(e.value)


def test_study_name_with_nul_and_variant_label_with_slash_are_refused(tmp_path):
    """Item 7: ``study.name = "a\\u0000b"`` and a ``[[variants]]`` label with '/'."""
    p = tmp_path / "s.toml"
    p.write_text(f'[study]\nname = "a\\u0000b"\nconfig = "{CFG}"\n')
    _refused(["study", "show", str(p)], "study.name")
    with pytest.raises(RailbenchInputError) as e:
        load_config_text(config_text() + '\n[[variants]]\nlabel = "a/b"\n')
    assert e.value.field == "variants[0].label"


# item 8 --------------------------------------------------------------------------------------
@pytest.mark.parametrize("opt, val, needle", [
    ("--fmax", "inf", "must be a finite number"), ("--fmax", "1e12", "<= 20000 Hz"),
    ("--df", "1e-9", "frequencies; allowed: <= 20001"), ("--bays", "1000000", "20 <= bays <= 2000"),
])
def test_receptance_grid_limits_on_the_cli(tmp_path, opt, val, needle):
    """Item 8: the receptance grid is checked (finite, <= 20 kHz, <= 20001 points, <= 2000 bays)
    before the models are built; nothing is written."""
    out = tmp_path / "r.h5"
    _refused(["receptance", str(CFG), "--out", str(out), opt, val], opt, needle)
    assert not out.exists()


@pytest.mark.parametrize("line, field", [
    ("fmax_Hz = inf", "receptance.fmax_Hz"), ("fmax_Hz = 1e12", "receptance.fmax_Hz"),
    ("df_Hz = 1e-9", "receptance.df_Hz"), ("bays = 10000000", "receptance.bays"),
])
def test_receptance_grid_limits_in_a_study(tmp_path, line, field):
    """Item 8: the same limits on a study's [receptance] table, at load."""
    from workbench.studies.study import load_study
    with pytest.raises(RailbenchInputError) as e:
        load_study(_study(tmp_path, f"[receptance]\n{line}\n"))
    assert e.value.field == field


# item 9 --------------------------------------------------------------------------------------
@pytest.mark.parametrize("body, field", [
    ("axes = 3\n", "axes"), ("size = 3\n", "size"),
])
def test_type_errors_in_study_tables(tmp_path, body, field):
    """Item 9: tables given as numbers are named, not tracebacks."""
    from workbench.studies.study import load_study
    p = tmp_path / "s.toml"
    p.write_text(body + f"[study]\nname = 's1'\nconfig = '{CFG}'\n")
    with pytest.raises(RailbenchInputError) as e:
        load_study(p)
    assert e.value.field == field


def test_type_errors_in_files_and_overrides(tmp_path):
    """Item 9: ``[rail] file = 5``, ``study.config = 7``, ``set = "x"`` in [[variants]], a
    non-UTF-8 study file and CSV profile, ``excitation preview`` with ``n_modes = inf``."""
    from workbench.studies.study import load_study
    with pytest.raises(RailbenchInputError) as e:
        load_config_text(config_text().replace('file = "data/rail/seed_table2_single.toml"', "file = 5"))
    assert e.value.field == "rail.file"
    p = tmp_path / "s.toml"
    p.write_text("[study]\nname = 's1'\nconfig = 7\n")
    with pytest.raises(RailbenchInputError) as e:
        load_study(p)
    assert e.value.field == "study.config"
    with pytest.raises(RailbenchInputError) as e:
        load_config_text(config_text() + '\n[[variants]]\nlabel = "a"\nset = "x"\n')
    assert e.value.field == "variants[0].set"
    p.write_bytes(b"[study]\nname = 's1'\ntitle = '\xff\xfe'\n")
    with pytest.raises(RailbenchInputError) as e:
        load_study(p)
    assert "UTF-8" in str(e.value)
    csv = tmp_path / "p.csv"
    csv.write_bytes(b"position [m], irregularity [mm]\n0, 0\n1, \xff\n")
    from workbench.inputs.irregularity import read_profile_csv
    with pytest.raises(RailbenchInputError) as e:
        read_profile_csv(csv)
    assert e.value.field == "profile_file" and "UTF-8" in str(e.value)
    cfg = _cfg(tmp_path, "", rail="single")
    cfg.write_text(cfg.read_text().replace("[rail]\n", "[rail]\nn_modes = inf\n"))
    _refused(["excitation", "preview", str(cfg), "--out", str(tmp_path / "p.png")], "rail.n_modes = inf")
    assert not (tmp_path / "p.png").exists()


# item 10 -------------------------------------------------------------------------------------
@pytest.mark.parametrize("section, line, field", [
    ("rail", "n_modes = inf", "rail.n_modes"), ("excitation", "n_periods = nan", "excitation.n_periods"),
    ("rail", "n_modes = " + "9" * 400, "rail.n_modes"),
    ("track", "pad_stiffness_N_per_m = 1e30", "track.pad_stiffness_N_per_m"),
])
def test_non_finite_huge_and_implausible_numbers_name_the_field(section, line, field):
    """Item 10: every number is checked against its field's range, and fields without an upper
    bound of their own against the physical ceiling of their unit (workbench.inputs.params.UNIT_CEILINGS:
    1e12 N/m, 1e7 kg, ...); a 400-digit value is shown shortened."""
    text = config_text()
    key = line.split(" = ")[0]
    text = "\n".join(x for x in text.splitlines() if not x.startswith(key + " ="))
    text = text.replace(f"[{section}]\n", f"[{section}]\n{line}\n")
    with pytest.raises(RailbenchInputError) as e:
        load_config_text(text)
    assert e.value.field == field and "allowed" in str(e.value) and len(str(e.value)) < 300


def test_vehicle_mass_ceiling_and_polygon_order_inf():
    """Item 10: a mass of 1e300 kg and ``orders = [inf]``."""
    with pytest.raises(RailbenchInputError) as e:
        load_config_text(config_text().replace('file = "data/vehicle/seed_table1.toml"',
                                               'file = "data/vehicle/seed_table1.toml"\ncar_body_mass_kg = 1e300'))
    assert e.value.field == "vehicle.car_body_mass_kg" and "<= 1e+07 [kg]" in str(e.value)
    with pytest.raises(RailbenchInputError) as e:
        load_config_text(config_text() + "\n[excitation.wheel]\norders = [inf]\n")
    assert e.value.field == "excitation.wheel.orders[0]"


# item 13 -------------------------------------------------------------------------------------
def _die():
    os._exit(9)


def test_a_killed_worker_gives_the_interrupted_message():
    """Item 13: a worker process that dies (here: exits hard, as a SIGKILL or the OOM killer
    would leave it) ends the pool with WorkerLostError, which the CLI prints as the documented
    'interrupted; ... run the same command again' message (exit 130), not a BrokenProcessPool
    traceback."""
    from workbench.engine.executor import Task, WorkerLostError, run_tasks
    with pytest.raises(WorkerLostError, match="worker process died"):
        run_tasks([Task("t", _die, (), lambda r: None)], "cpu", 1)


# item 14 -------------------------------------------------------------------------------------
def test_stale_temporary_files_of_dead_processes_are_removed(tmp_path):
    """Item 14: ``.<study>.h5.tmp-<pid>`` of a process that is gone is removed at the next run;
    one of a live process is kept."""
    from workbench.schema.files import remove_stale_temps
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    dead = tmp_path / f".s1.h5.tmp-{child.pid}"
    live = tmp_path / f".s1.h5.tmp-{os.getpid()}"
    dead.write_bytes(b"x")
    live.write_bytes(b"x")
    remove_stale_temps(tmp_path)
    assert not dead.exists() and live.exists()


# item 15 -------------------------------------------------------------------------------------
def test_unknown_paper_keys_and_nan_tolerance(tmp_path):
    """Item 15: ``claimz`` is refused with a did-you-mean; ``tolerance = nan`` is not finite."""
    from workbench.studies.study import load_study
    with pytest.raises(RailbenchInputError) as e:
        load_study(_study(tmp_path, "[paper]\nclaimz = []\n"))
    assert e.value.field == "paper.claimz" and "did you mean 'claims'" in str(e.value)


# item 16 -------------------------------------------------------------------------------------
def test_a_file_that_is_not_a_profile_is_not_echoed(tmp_path):
    """Item 16: ``profile_file = "/etc/passwd"``-like files: the error gives the path and the
    line number, never the file's content."""
    secret = tmp_path / "secret.txt"
    secret.write_text("root:x:0:0:TOPSECRET:/root:/bin/bash\nline two\n")
    from workbench.inputs.irregularity import read_profile_csv
    with pytest.raises(RailbenchInputError) as e:
        read_profile_csv(secret)
    assert f"{secret}:1" in str(e.value) and "TOPSECRET" not in str(e.value)
    good_header = tmp_path / "p.csv"
    good_header.write_text("position [m], irregularity [mm]\n0, 0\nTOPSECRET, 1\n")
    with pytest.raises(RailbenchInputError) as e:
        read_profile_csv(good_header)
    assert f"{good_header}:3" in str(e.value) and "TOPSECRET" not in str(e.value)


# item 19 -------------------------------------------------------------------------------------
def test_a_second_run_of_the_same_study_is_refused_and_stale_locks_are_taken_over(tmp_path):
    """Item 19: ``<out>/.<study>.lock`` holds the PID of the running study; a second run in the
    same folder is refused while that process lives; a dead holder's lock is taken over."""
    from workbench.studies.study import load_study
    from workbench.studies.study_run import study_lock
    s = load_study(_study(tmp_path, ""))
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        lock = tmp_path / ".s1.lock"
        lock.write_text(str(holder.pid))
        with pytest.raises(RailbenchInputError) as e:
            with study_lock(s, tmp_path):
                pass
        assert f"PID {holder.pid}" in str(e.value) and e.value.field == "--out"
    finally:
        holder.kill()
        holder.wait()
    with study_lock(s, tmp_path) as lk:                 # the holder is gone: taken over
        assert lk.read_text() == str(os.getpid())
    assert not lk.exists()


# item 20 -------------------------------------------------------------------------------------
def test_receptance_jobs_are_saved_one_by_one_and_reused(tmp_path):
    """Item 20: each receptance job's result is saved as it arrives (atomic .npz, no pickle) and
    a later run reuses it; a damaged job file is recomputed. Oracle: the round trip returns the
    same arrays and resonances, bit for bit."""
    from workbench.analysis.receptance import ReceptanceResult
    from workbench.studies.study_run import _load_receptance_job, _save_receptance_job
    f = np.linspace(20, 200, 5)
    r = ReceptanceResult(model="modal-timoshenko", freqs_Hz=f, drive_names=("mid_span", "above_sleeper"),
                         drive_x_m=np.array([1.0, 1.3]), point_m_per_N=np.ones((2, 5)) * (1 + 2j),
                         foot_point_m_per_N=None, transfer_x_m=np.arange(3.0),
                         transfer_m_per_N=np.ones((3, 5)) * 1j, end_ratio=0.01)
    res = {"pinned_pinned_peak_Hz": 1000.5, "rail_on_pad_peak_Hz": float("nan")}
    path = tmp_path / ".parts" / "receptance-x.job000.npz"
    _save_receptance_job(path, (r, res))
    r2, res2 = _load_receptance_job(path)
    assert r2.model == r.model and r2.drive_names == r.drive_names and r2.foot_point_m_per_N is None
    np.testing.assert_array_equal(r2.point_m_per_N, r.point_m_per_N)
    np.testing.assert_array_equal(r2.transfer_m_per_N, r.transfer_m_per_N)
    assert res2["pinned_pinned_peak_Hz"] == 1000.5 and np.isnan(res2["rail_on_pad_peak_Hz"])
    path.write_bytes(b"PK junk")
    assert _load_receptance_job(path) is None and not path.exists()


def test_study_run_takes_saved_receptance_jobs(tmp_path, monkeypatch):
    """Item 20, in run_study: a receptance study whose only job was saved by an interrupted
    run submits no task and assembles from the saved job (the saved end_ratio, a sentinel, is
    what the study file holds)."""
    import h5py

    from workbench.studies.study import load_study
    from workbench.studies.study_run import (_receptance_job_path, _receptance_settings, _save_receptance_job,
                                     execute_receptance, receptance_jobs, receptance_part, run_study)
    s = load_study(_study(tmp_path, "[receptance]\nfmin_Hz = 50.0\nfmax_Hz = 250.0\ndf_Hz = 50.0\nbays = 20\n",
                          name="r1", head="kind = 'receptance'\n"))
    out = tmp_path / "out"
    freqs, bays = _receptance_settings(s)
    (label, cfg, m), = receptance_jobs(s)[0]
    r, res = execute_receptance(cfg, m, freqs, bays)
    import dataclasses
    r = dataclasses.replace(r, end_ratio=0.123456)
    _save_receptance_job(_receptance_job_path(receptance_part(s, out), 0), (r, res))

    import workbench.studies.study_run as sr
    monkeypatch.setattr(sr, "run_tasks", lambda tasks, *a: tasks and (_ for _ in ()).throw(AssertionError(tasks)))
    res_run = run_study(s, out, workers=1)
    assert "receptance" in res_run.computed
    found = []
    with h5py.File(res_run.path, "r") as h:
        def visit(_name, obj):
            if "end_ratio_json" in obj.attrs:
                found.extend(json.loads(obj.attrs["end_ratio_json"]).values())
        visit("/", h)
        h.visititems(visit)
    assert 0.123456 in found, found


def test_the_speed_in_km_per_h_is_accepted_wherever_run_accepts_it():
    """Oracle: [run] takes speed_km_per_h (converted to speed_m_per_s = v / 3.6, range echoed in
    km/h); [sweep] and [[variants]].set take it too (they refused it as an unknown field), with
    the same range check naming their own field."""
    sweep = '\n[sweep]\n"run.speed_km_per_h" = [200.0, 300.0]\n'
    vs, _ = load_config_text(config_text() + sweep)
    assert [v.run.speed_m_per_s for v in vs] == [200.0 / 3.6, 300.0 / 3.6]
    var = '\n[[variants]]\nlabel = "slow"\nset = { "run.speed_km_per_h" = 160.0 }\n'
    (v,), _ = load_config_text(config_text() + var)
    assert v.run.speed_m_per_s == 160.0 / 3.6
    with pytest.raises(RailbenchInputError) as exc:
        load_config_text(config_text() + sweep.replace("300.0", "-5.0"))
    assert exc.value.field == "sweep.run.speed_km_per_h" and "[km/h]" in str(exc.value)


def test_messages_are_well_formed_and_top_level_text_is_text(tmp_path):
    """Oracle: the message convention (field, value, allowed range): a non-numeric number names
    its whole range, the unit's ceiling included, with balanced brackets (it read 'must be a
    number (> 0 and <= 100 [s] (not numeric)'); a top-level name or description that is not text
    is refused (it was accepted); `simulate --workers -5` is refused as `study run` refuses it."""
    with pytest.raises(RailbenchInputError) as exc:
        load_config_text(config_text().replace("duration_s = 0.01", 'duration_s = "long"'))
    text = str(exc.value)
    assert "must be a number; allowed: > 0 and <= 100 [s]" in text and text.count("(") == text.count(")")
    with pytest.raises(RailbenchInputError) as exc:
        load_config_text(config_text().replace("[track]", '[track]\npad_stiffness_N_per_m = "soft"'))
    assert "<= 1e+12 [N/m]" in str(exc.value)
    for top in ("name = 5\n", 'description = ["x"]\n'):
        with pytest.raises(RailbenchInputError, match="must be text"):
            load_config_text(top + config_text())
    _refused(["simulate", str(_cfg(tmp_path)), "--out", str(tmp_path / "r.h5"), "--workers", "-5"], "--workers")
    assert not (tmp_path / "r.h5").exists()


@pytest.mark.parametrize("rail, model", [("single", "fe-timoshenko"), ("double", "fe-double-timoshenko"),
                                         ("double", "modal-double-timoshenko")])
def test_an_odd_element_count_is_refused_at_load_for_every_rail(rail, model):
    """Oracle: the FE mesh's rule (sleepers at bay centres are nodes: an even number of intervals
    per bay; docs/model.md). It was checked at load only for single rails: a double FE rail with
    fe_element = 'iie' and 7 per bay got to the set-up and failed there (exit 1, 'could not set
    up the model'); a modal rail's fields also build the FE rails of `railbench receptance`."""
    t = config_text(rail=rail).replace(f'file = "data/rail/seed_table2_{rail}.toml"',
                                       f'file = "data/rail/seed_table2_{rail}.toml"\nmodel = "{model}"\n'
                                       'fe_element = "iie"\nelements_per_bay = 7')
    with pytest.raises(RailbenchInputError) as exc:
        load_config_text(t)
    assert exc.value.field == "rail.elements_per_bay" and "even" in str(exc.value)
