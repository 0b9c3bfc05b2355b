"""Child process of tests/test_kernel_bounds.py: Taichi in debug mode through RAILBENCH_TI_DEBUG=1
(every ndarray access bounds-checked), one small batch of each kernel layout, the outputs saved
to an .npz file.

Usage: python tests/bounds_check_run.py OUT.npz
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bounds_cases import CASES, batch_of  # noqa: E402


def probe_catches_out_of_bounds() -> bool:
    """True when this process's Taichi raises on an ndarray index past its end (the control that
    debug mode is on: without it the write lands silently in the next row)."""
    import taichi as ti

    @ti.kernel
    def poke(a: ti.types.ndarray(dtype=ti.f64, ndim=2), j: ti.i32):
        for i in range(1):
            a[0, j] = 1.0

    try:
        poke(np.zeros((2, 3)), 5)
    except Exception as exc:          # TaichiAssertionError: "Out of bound access to ndarray"
        return "out of bound" in str(exc).lower()
    return False


def main(out: str) -> None:
    from workbench.engine.runner import prepare, run_batch
    from workbench.engine.runtime import init_taichi
    init_taichi("cpu")          # debug mode from RAILBENCH_TI_DEBUG=1, as a user turns it on
    arrays = {"probe": np.array(probe_catches_out_of_bounds())}
    for name in CASES:
        r = run_batch(prepare(batch_of(name)), workers=1)
        for key in ("o_force", "o_wr", "o_obs"):
            arrays[f"{name}/{key}"] = r.arrays[key]
    np.savez(out, **arrays)


if __name__ == "__main__":
    main(sys.argv[1])
