"""The one place that calls ``ti.init`` (once per process)."""

from __future__ import annotations

import contextlib
import io
import os

from ..errors import RailbenchInputError

_STATE: dict = {"arch": None, "threads": 1}   # threads: the CPU runtime's
ARCHES = ("cpu", "cuda")


def import_taichi():
    os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
    os.environ.setdefault("TI_LOG_LEVEL", "warn")
    with contextlib.redirect_stdout(io.StringIO()):   # keep the import banner off stdout
        import taichi as ti
    return ti


def cuda_available() -> bool:
    ti = import_taichi()
    try:
        from taichi.lang.misc import is_arch_supported
        return bool(is_arch_supported(ti.cuda))
    except Exception:  # noqa: BLE001 - any failure means no usable CUDA
        return False


def kernel_lanes() -> int:
    """Loop iterations per variant for the advance kernels (kernels.layout.CPU_TASK_ITERATIONS)
    on a CPU runtime with more than one thread, so that the variants of a batch spread over the
    threads; else 1 (one-thread runtimes such as the worker processes; CUDA: one GPU thread per
    variant). The two compilations round differently in the last bits (fast math): runs with the
    same lanes agree bit for bit, runs with different lanes to ~1e-15 of the force
    (docs/performance.md)."""
    from kernels.layout import CPU_TASK_ITERATIONS
    if _STATE["arch"] != "cpu" or _STATE["threads"] <= 1:
        return 1
    return CPU_TASK_ITERATIONS


def init_taichi(arch: str = "cpu", threads: int | None = None, debug: bool | None = None) -> str:
    """Initialise Taichi with f64 and the loop-invariant caching pass off (it miscompiled an
    explicit beam kernel in Taichi 1.7.4, upstream #8576/#8578). Idempotent for the same arch."""
    if arch not in ARCHES:
        raise RailbenchInputError("arch", arch, "allowed: one of 'cpu', 'cuda'")
    ti = import_taichi()
    if arch == "cuda" and not cuda_available():
        raise RailbenchInputError("--arch", arch, "allowed: 'cpu' here: no CUDA device is present")
    if _STATE["arch"] is not None:
        if _STATE["arch"] != arch:
            raise RuntimeError(f"Taichi already initialised with arch={_STATE['arch']!r}; one arch per process")
        return arch
    if debug is None:
        debug = os.environ.get("RAILBENCH_TI_DEBUG", "0") == "1"
    kwargs = dict(arch=ti.cpu if arch == "cpu" else ti.cuda, default_fp=ti.f64, default_ip=ti.i32,
                  cache_loop_invariant_global_vars=False, offline_cache=True, debug=debug)
    if threads is not None and arch == "cpu":
        kwargs["cpu_max_num_threads"] = int(threads)
    with contextlib.redirect_stdout(io.StringIO()):
        ti.init(**kwargs)
    _STATE["arch"] = arch
    _STATE["threads"] = int(threads) if threads is not None else (os.cpu_count() or 1)
    return arch


_WATCHDOG: dict = {"on": False}


def exit_with_parent(poll_s: float = 1.0) -> None:
    """In a worker process: exit as soon as the parent process is gone (a killed study must not
    leave workers computing batches nobody will store). Idempotent."""
    import threading
    import time
    if _WATCHDOG["on"]:
        return
    _WATCHDOG["on"] = True
    parent = os.getppid()

    def watch():
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent:
                os._exit(1)
    threading.Thread(target=watch, name="railbench-parent-watchdog", daemon=True).start()
