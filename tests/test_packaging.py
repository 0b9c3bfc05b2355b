"""The imported ``kernels`` and ``workbench`` are this repository's (PyPI has distributions with
those names)."""

from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_imports_are_this_repository():
    import kernels
    import workbench
    assert Path(kernels.__file__).resolve().parent == REPO / "kernels"
    assert Path(workbench.__file__).resolve().parent == REPO / "workbench"


def test_a_built_wheel_runs_a_study_outside_the_repository(tmp_path):
    """Issue 12: a normal (non-editable) install carries data/ and studies/ as package data.
    Oracle: the wheel built from this checkout, unpacked alone on PYTHONPATH and run from a
    folder outside the repository, lists the shipped studies, resolves a study whose config and
    rail file are named ``data/...`` (bundled) and writes a study file that passes its checker;
    every module it imports comes from the wheel, none from the checkout."""
    import os
    import subprocess
    import sys

    import pytest
    wheels = tmp_path / "wheels"
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", str(REPO), "-w", str(wheels)],
                       capture_output=True, text=True, timeout=600)
    if r.returncode != 0 and "No matching distribution" in (r.stderr + r.stdout):
        pytest.skip("no package index reachable to fetch the build backend")
    assert r.returncode == 0, r.stderr[-2000:]
    site = tmp_path / "site"
    whl = next(wheels.glob("railbench-*.whl"))
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(whl)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    away = tmp_path / "away"
    away.mkdir()
    (away / "tiny.toml").write_text(
        '[study]\nname = "tiny"\nconfig = "data/configs/seed_harmonic_single.toml"\nbatch_size = 1\n'
        '[set]\n"run.duration_s" = 0.004\n"run.output_rate_Hz" = 10000.0\n"rail.end_margin_m" = 3.0\n'
        '"rail.cutoff_frequency_Hz" = 1500.0\n"excitation.start_m" = 0.05\n'
        '[axes.rail]\nsingle = { "rail.file" = "data/rail/seed_table2_single.toml" }\n')
    env = {**os.environ, "PYTHONPATH": str(site)}
    code = ("import sys, workbench, kernels\n"
            f"assert workbench.__file__.startswith({str(site)!r}), workbench.__file__\n"
            f"assert kernels.__file__.startswith({str(site)!r}), kernels.__file__\n"
            "from workbench.cli import app\n"
            "sys.argv = ['railbench'] + sys.argv[1:]\n"
            "app()\n")
    def cli(*args):
        return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, cwd=away,
                              env=env, timeout=600)
    r = cli("study", "list")
    assert r.returncode == 0 and "paper-harmonic" in r.stdout and "INVALID" not in r.stdout, r.stdout + r.stderr
    r = cli("study", "run", "tiny.toml", "--out", "out", "--quiet", "--workers", "1")
    assert r.returncode == 0, r.stdout + r.stderr
    r = cli("inspect", "out/tiny.h5")
    assert r.returncode == 0 and "schema check    OK" in r.stdout, r.stdout + r.stderr
    r = cli("report", "out/tiny.h5", "--out", "rep")              # the Jinja2 templates ship in the wheel
    assert r.returncode == 0 and (away / "rep" / "tiny.html").is_file(), r.stdout + r.stderr
