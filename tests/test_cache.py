"""The disk cache of the stability analysis (workbench.cache, workbench.model.system.
linear_stability): a hit gives the uncached answer bit for bit without the eigen-analyses,
any change of the question is a miss, a damaged entry is recomputed, and the cache can be off."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from workbench import cache
from workbench.model import system


def _oscillators(n: int = 6, seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Diagonal mass, stiffness and (non-proportional) damping of a fixed-fixed spring chain."""
    rng = np.random.default_rng(seed)
    k = rng.uniform(1e6, 1e7, n + 1)
    K = np.diag(k[:-1] + k[1:]) - np.diag(k[1:-1], 1) - np.diag(k[1:-1], -1)
    C = np.diag(rng.uniform(10.0, 500.0, n))
    m = rng.uniform(1.0, 5.0, n)
    return m, K, C


@pytest.fixture()
def cache_in(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path / "c"))
    return tmp_path / "c"


def _count_analyses(monkeypatch) -> list:
    calls = []
    real = system._analyse_stability

    def counted(*a, **kw):
        calls.append(a[-2])
        return real(*a, **kw)
    monkeypatch.setattr(system, "_analyse_stability", counted)
    return calls


def _uncached(m, K, C, psi=0.5, phi=0.5, verify_dt=None, verify_max_dof=800):
    return system._analyse_stability(m, K, C, psi, phi, verify_dt, verify_max_dof)


def test_a_hit_gives_the_uncached_analysis_without_the_eigen_analysis(cache_in, monkeypatch):
    """Oracle: the uncached analysis itself. The step asked for is 30 % above the stable one so
    the answer comes from the bisection of the exact check; the second call must not analyse."""
    m, K, C = _oscillators()
    est = _uncached(m, K, C)
    ask = 1.3 * est.dt_limit_s
    direct = _uncached(m, K, C, verify_dt=ask)
    calls = _count_analyses(monkeypatch)
    first = system.linear_stability(m, K, C, 0.5, 0.5, ask)
    assert first == direct and len(calls) == 1
    assert len(list((cache_in / "stability").glob("*.json"))) == 1
    calls.clear()
    second = system.linear_stability(m, K, C, 0.5, 0.5, ask)
    assert second == direct and calls == []


@pytest.mark.parametrize("change", ["C", "size", "psi", "verify_dt", "no verify"])
def test_any_change_of_the_question_is_a_miss(cache_in, monkeypatch, change):
    """One ulp of one damping entry, a system one DOF smaller, another psi, another step to
    verify or none each make a new key: the analysis runs again and equals the uncached one."""
    m, K, C = _oscillators()
    ask = 1.0e-4
    system.linear_stability(m, K, C, 0.5, 0.5, ask)
    psi = 0.5
    if change == "C":
        C = C.copy()
        C[2, 2] = np.nextafter(C[2, 2], 0.0)
    elif change == "size":
        m, K, C = m[:-1], K[:-1, :-1], C[:-1, :-1]
    elif change == "psi":
        psi = 0.45
    elif change == "verify_dt":
        ask = np.nextafter(ask, 1.0)
    else:
        ask = None
    calls = _count_analyses(monkeypatch)
    got = system.linear_stability(m, K, C, psi, 0.5, ask)
    assert calls, "a changed question was answered from the cache"
    assert got == _uncached(m, K, C, psi=psi, verify_dt=ask)
    assert len(list((cache_in / "stability").glob("*.json"))) == 2


def test_a_damaged_entry_is_recomputed_and_rewritten(cache_in, monkeypatch):
    """A truncated file, a file of another key, a missing field, a negative limit, a limit that
    is a string and a flag that is not a bool are all misses."""
    m, K, C = _oscillators()
    ask = 1.0e-3
    want = _uncached(m, K, C, verify_dt=ask)
    system.linear_stability(m, K, C, 0.5, 0.5, ask)
    (entry,) = (cache_in / "stability").glob("*.json")
    good = json.loads(entry.read_text())
    damaged = ['{"dt_limit_s": 1e-', json.dumps({**good, "key": "0" * 64}),
               json.dumps({k: v for k, v in good.items() if k != "max_frequency_Hz"}),
               json.dumps({**good, "dt_limit_s": -1.0}), json.dumps({**good, "dt_limit_s": "1e-5"}),
               json.dumps({**good, "exact_check": 1})]
    for text in damaged:
        entry.write_text(text)
        calls = _count_analyses(monkeypatch)
        assert system.linear_stability(m, K, C, 0.5, 0.5, ask) == want
        assert calls
        assert json.loads(entry.read_text()) == good


def test_the_cache_can_be_off_or_unwritable(tmp_path, monkeypatch):
    """RAILBENCH_CACHE_DIR=off writes nothing; a cache path that is a file (cannot be a folder)
    still gives the answer."""
    m, K, C = _oscillators()
    want = _uncached(m, K, C, verify_dt=1e-3)
    monkeypatch.setenv(cache.CACHE_ENV, "off")
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    assert cache.cache_dir() is None
    assert system.linear_stability(m, K, C, 0.5, 0.5, 1e-3) == want
    assert list(tmp_path.iterdir()) == []
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(cache.CACHE_ENV, str(blocker))
    assert system.linear_stability(m, K, C, 0.5, 0.5, 1e-3) == want


def test_a_second_set_up_of_the_same_model_reads_its_stability_from_the_cache(cache_in, monkeypatch, taichi_cpu):
    """The README example's variant: the prepared batch (time step, stability info, kernel
    arrays) is the same with a cold and a warm cache, and the warm set-up runs no eigenvalues."""
    from workbench.engine.runner import clear_caches, prepare
    from workbench.inputs.config import load_config
    cfg = load_config(Path(__file__).resolve().parent.parent / "data/configs/seed_harmonic_double.toml")[0][:1]
    clear_caches()
    cold = prepare(cfg)
    clear_caches()
    calls = _count_analyses(monkeypatch)
    warm = prepare(cfg)
    assert calls == []
    assert warm.dt_s == cold.dt_s and warm.stab == cold.stab and warm.n_steps == cold.n_steps


def test_cache_info_and_clear_on_the_command_line(cache_in):
    """`railbench cache info` counts what the analyses wrote (oracle: the files on disk), `clear`
    deletes exactly those entries and leaves other files in the folder alone; with the cache off
    both say so and touch nothing."""
    from typer.testing import CliRunner
    from workbench.cli import app
    m, K, C = _oscillators()
    for psi in (0.5, 0.45):
        system.linear_stability(m, K, C, psi, 0.5, 1e-3)
    on_disk = list((cache_in / "stability").glob("*.json"))
    assert len(on_disk) == 2
    (cache_in / "notes.txt").write_text("keep me")
    runner = CliRunner()
    info = runner.invoke(app, ["cache", "info"])
    assert info.exit_code == 0 and str(cache_in) in info.output and "entries         2" in info.output
    cleared = runner.invoke(app, ["cache", "clear"])
    assert cleared.exit_code == 0 and "deleted 2 entries" in cleared.output
    assert list((cache_in / "stability").glob("*.json")) == [] and (cache_in / "notes.txt").exists()
    assert "entries         0" in runner.invoke(app, ["cache", "info"]).output
    system.linear_stability(m, K, C, 0.5, 0.5, 1e-3)
    off = runner.invoke(app, ["cache", "clear"], env={cache.CACHE_ENV: "off"})
    assert off.exit_code == 0 and "cache off" in off.output
    assert len(list((cache_in / "stability").glob("*.json"))) == 1


def test_the_cache_folder_is_chosen_as_documented(tmp_path, monkeypatch):
    """workbench.cache's docstring and docs/performance.md: RAILBENCH_CACHE_DIR if set (with ~
    expanded), else $XDG_CACHE_HOME/railbench, else ~/.cache/railbench; 'off', 'none' and '0'
    turn it off."""
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv(cache.CACHE_ENV, "~/mine")
    assert cache.cache_dir() == tmp_path / "home" / "mine"
    monkeypatch.delenv(cache.CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.cache_dir() == tmp_path / "xdg" / "railbench"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache.cache_dir() == tmp_path / "home" / ".cache" / "railbench"
    for off in ("off", "None", "0"):
        monkeypatch.setenv(cache.CACHE_ENV, off)
        assert cache.cache_dir() is None


def test_a_cached_modal_set_up_runs_without_scipy(tmp_path):
    """SciPy's import (~0.3 s of a process's start here, docs/performance.md) is paid where it is
    needed: the README example's set-up analyses its stability with SciPy on the first run, and a
    second process, whose stability check comes from the cache, sets up on NumPy alone
    (workbench.model.system.CholeskySolver for the static solve; the FE family imports its sparse
    model on first use)."""
    import os
    import subprocess
    import sys
    root = Path(__file__).resolve().parent.parent
    code = ("import sys; from workbench.inputs.config import load_config; "
            "from workbench.engine.runner import prepare; "
            "prepare(load_config('data/configs/seed_harmonic_double.toml')[0]); "
            "print(sorted(m for m in sys.modules if m == 'scipy' or m.startswith('scipy.'))[:3])")
    env = {**os.environ, cache.CACHE_ENV: str(tmp_path / "cache")}
    runs = [subprocess.run([sys.executable, "-c", code], cwd=root, env=env, capture_output=True, text=True,
                           check=True).stdout.strip().splitlines()[-1] for _ in range(2)]
    assert runs[0] != "[]", "the first set-up analyses the stability with SciPy"
    assert runs[1] == "[]", f"a cached modal set-up imported SciPy: {runs[1]}"
