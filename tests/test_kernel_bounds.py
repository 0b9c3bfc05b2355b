"""Every kernel layout runs clean under Taichi's bounds checks.

Taichi writes past an ndarray's end silently unless it runs in debug mode (the project's
TAICHI_NOTES: "Out-of-bounds writes are silent unless debug=True"); such a write corrupts the
next row (another variant's state) or the heap without any error. The twin tests compare values,
which an out-of-bounds read of a zero-padded row could still pass."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from bounds_cases import CASES, batch_of
from kernels.layout import LV_FFT
from workbench.engine.runner import prepare, run_batch

HERE = Path(__file__).resolve().parent


def test_every_kernel_layout_runs_clean_under_bounds_checks(taichi_cpu, tmp_path):
    """Oracle: Taichi's own bounds checks (ti.init(debug=True)) in a child process, controlled by a
    probe kernel that indexes past an ndarray's end and must raise there (so the switch users are
    told about, RAILBENCH_TI_DEBUG=1, is what turns the checks on); the child's outputs
    equal this process's (no checks) within 1e-10 of each array's largest magnitude, so the
    checked kernels are the same computation (measured: at most 5e-12, the FE double rail's
    accelerations; the code generated with checks rounds differently)."""
    out = tmp_path / "debug.npz"
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(tmp_path / "ticache"), RAILBENCH_TI_DEBUG="1")
    proc = subprocess.run([sys.executable, str(HERE / "bounds_check_run.py"), str(out)], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = np.load(out)
    assert bool(got["probe"]), "the child's Taichi did not catch an out-of-bounds index: debug mode off"
    for name in CASES:
        b = prepare(batch_of(name))
        if name.endswith("-fft"):
            assert np.any(b.arrays["st_lv"][:, LV_FFT] >= 0), "the FFT case's plan has no FFT"
        r = run_batch(b, workers=1)
        for key in ("o_force", "o_wr", "o_obs"):
            ref, dbg = r.arrays[key], got[f"{name}/{key}"]
            assert dbg.shape == ref.shape, (name, key)
            assert np.max(np.abs(dbg - ref)) <= 1e-10 * max(np.max(np.abs(ref)), 1e-300), (name, key)
