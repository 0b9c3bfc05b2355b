"""Where work runs: spawned worker processes (one Taichi runtime and one BLAS thread each) or a
dask.distributed cluster, with progress sent back to the parent. ``railbench simulate`` spreads a
batch's variants over processes (:func:`run_blocks`); ``railbench study run`` and the fits run
whole tasks (:func:`run_tasks`). Nothing here knows about rails, files or studies."""

from __future__ import annotations

import contextlib
import hashlib
import multiprocessing as mp
import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Callable

from ..errors import RailbenchInputError


class WorkerLostError(RuntimeError):
    """A worker process died (killed, out of memory) while the work ran."""


# ------------------------------------------------------------------------------------------
# Worker processes
# ------------------------------------------------------------------------------------------
_PROGRESS: dict = {"queue": None}


def init_worker(queue, nice: int = 0) -> None:
    """Spawned worker start-up: the progress queue (passed at creation, no manager process), a
    watchdog that ends the worker when its parent is gone, and ``nice`` added to its CPU niceness
    (:func:`background_tasks`; where the OS has none, nothing)."""
    from .runtime import exit_with_parent
    _PROGRESS["queue"] = queue
    if nice:
        try:
            os.nice(nice)
        except (AttributeError, OSError):
            pass
    exit_with_parent()


def worker_queue():
    """The progress queue of this worker process (None outside a worker started by init_worker)."""
    return _PROGRESS["queue"]


# Every task runs in a spawned process with single-threaded BLAS, as dask's workers do
# (distributed sets OMP/OPENBLAS/MKL_NUM_THREADS=1): the static solve and eigen-analysis then
# round identically whatever the scheduler, so local and dask results are bit-for-bit equal.
BLAS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def single_thread_blas():
    """Environment for spawned children: one BLAS / OpenMP thread each."""
    old = {k: os.environ.get(k) for k in BLAS_ENV}
    os.environ.update({k: "1" for k in BLAS_ENV})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def spawned_pool(n: int, with_queue: bool = True):
    """(pool, queue) of ``n`` spawned workers; on any error the workers are ended, not awaited."""
    ctx = mp.get_context("spawn")
    queue = ctx.Queue() if with_queue else None
    with single_thread_blas():       # for the whole body: the pool spawns its workers on submit
        pool = ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=init_worker, initargs=(queue,))
        try:
            yield pool, queue
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            for p in list((getattr(pool, "_processes", None) or {}).values()):
                p.terminate()
            raise
        pool.shutdown(wait=True)


def _drain(queue) -> list:
    items = []
    while queue is not None:
        try:
            items.append(queue.get_nowait())
        except Exception:  # noqa: BLE001 - queue.Empty
            break
    return items


def _result(fut, name: str):
    try:
        return fut.result()
    except BrokenProcessPool as exc:
        raise WorkerLostError(f"a worker process died while running {name} ({exc}); finished work is kept") from None


# ------------------------------------------------------------------------------------------
# One batch split into variant blocks (railbench simulate)
# ------------------------------------------------------------------------------------------
_SHARED: dict = {"pool": None, "queue": None, "n": 0}


@contextlib.contextmanager
def shared_workers(n: int):
    """Keep ``n`` spawned workers for every :func:`run_blocks` of up to ``n`` blocks inside the
    block (a fit runs dozens of batches one after another): each worker starts, initialises
    Taichi and compiles a kernel layout once instead of once per batch (measured 1.7-1.9 s per
    pool). Nested or ``n`` <= 1: nothing changes. Blocks give the same results in a fresh or a
    reused worker (the kernels keep no state between launches; tests/test_fit.py)."""
    if n <= 1 or _SHARED["pool"] is not None:
        yield
        return
    with spawned_pool(n, with_queue=True) as (pool, queue):
        _SHARED.update(pool=pool, queue=queue, n=n)
        try:
            yield
        finally:
            _SHARED.update(pool=None, queue=None, n=0)


def _shared_for(n: int):
    """(pool, queue) of the open :func:`shared_workers` if they can take ``n`` blocks (the counts a
    previous batch left on the queue drained), else None."""
    if _SHARED["pool"] is None or n > _SHARED["n"]:
        return None
    _drain(_SHARED["queue"])
    return _SHARED["pool"], _SHARED["queue"]


def run_blocks(fn: Callable, payloads: list, progress: Callable[[float], None] | None = None) -> list:
    """``fn(payload)`` for each payload, one spawned process each (the :func:`shared_workers`
    where they are open and enough), results in order. ``fn`` may put step counts on
    :func:`worker_queue`; ``progress`` receives them divided by the number of blocks (the blocks
    advance together)."""
    n = len(payloads)
    shared = _shared_for(n)
    if shared is not None:
        return _run_on(*shared, fn, payloads, progress)
    with spawned_pool(n, with_queue=progress is not None) as (pool, queue):
        return _run_on(pool, queue, fn, payloads, progress)


def submit_blocks(fn: Callable, payloads: list) -> Callable[[], list]:
    """:func:`run_blocks` without waiting, where :func:`shared_workers` are open and enough (the
    caller prepares the next batch meanwhile): returns a function that waits for the results, in
    order. Elsewhere the blocks run now and the function returns them."""
    shared = _shared_for(len(payloads))
    if shared is not None:
        futs = [shared[0].submit(fn, p) for p in payloads]
        return lambda: [_result(f, f"variant block {i}") for i, f in enumerate(futs)]
    done = run_blocks(fn, payloads)
    return lambda: done


def _run_on(pool, queue, fn: Callable, payloads: list, progress: Callable[[float], None] | None) -> list:
    n = len(payloads)
    futs = [pool.submit(fn, p) for p in payloads]
    pending = set(futs)
    while pending:
        _, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
        for c in _drain(queue):
            if progress is not None:
                progress(c / n)
    for c in _drain(queue):
        if progress is not None:
            progress(c / n)
    return [_result(f, f"variant block {i}") for i, f in enumerate(futs)]


# ------------------------------------------------------------------------------------------
# Independent tasks (study batches, receptance jobs)
# ------------------------------------------------------------------------------------------
@dataclass
class Task:
    """One unit of work. ``fn(*args)`` runs in a worker (module-level, picklable arguments);
    ``done(result)`` runs in the parent as each task finishes. With ``progress``, ``fn`` is also
    given ``queue=`` (put ``(done_units, total_units)`` on it) and ``split=`` (how many further
    processes it may spread its ``width`` independent lanes over), and ``progress(done, total)``
    runs in the parent."""

    name: str
    fn: Callable
    args: tuple
    done: Callable
    progress: Callable[[float, int], None] | None = None
    width: int = 1


class _TaskQueue:
    """The worker's progress queue, tagging each message with the task's number."""

    def __init__(self, queue, task_id: int):
        self.queue, self.task_id = queue, task_id

    def put(self, item: tuple) -> None:
        self.queue.put((self.task_id, *item))


def _task_call(payload):
    fn, args, task_id, split = payload
    if task_id is None:
        return fn(*args)
    q = worker_queue()
    return fn(*args, queue=_TaskQueue(q, task_id) if q is not None else None, split=split)


def splits(tasks: list[Task], cores: int) -> list[int]:
    """Spare workers (fewer progress tasks than cores) split the widest tasks' lanes."""
    out = [1] * len(tasks)
    spare = max(0, cores - sum(t.progress is not None for t in tasks))
    for i in sorted((i for i, t in enumerate(tasks) if t.progress is not None), key=lambda i: -tasks[i].width):
        extra = min(spare, tasks[i].width - 1)
        out[i] += extra
        spare -= extra
    return out


def run_tasks(tasks: list[Task], arch: str = "cpu", workers: int = 0, scheduler: str | None = None) -> None:
    """Run every task, calling its ``done`` in the parent as it finishes. ``scheduler``: None
    (spawned processes, ``workers`` of them, 0 = one per core), ``"local"`` (a dask LocalCluster on
    loopback) or a dask scheduler address. A dead worker is WorkerLostError."""
    if not tasks:
        return
    if scheduler is not None:
        return _run_dask(tasks, workers, scheduler)
    cores = workers or (os.cpu_count() or 1)
    n = max(1, min(cores, len(tasks))) if arch == "cpu" else 1      # one GPU: one process
    split = splits(tasks, cores) if arch == "cpu" else [1] * len(tasks)
    with spawned_pool(n) as (pool, queue):
        futs = {pool.submit(_task_call, (t.fn, t.args, i if t.progress is not None else None, split[i])): i
                for i, t in enumerate(tasks)}
        done_units = [0.0] * len(tasks)
        pending = set(futs)
        while pending:
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for i, c, tot in _drain(queue):
                done_units[i] += c
                tasks[i].progress(done_units[i], tot)
            for f in done:
                t = tasks[futs[f]]
                t.done(_result(f, t.name))


BACKGROUND_NICE = 19     # the lowest CPU priority: a background task takes only the cycles others leave


@contextlib.contextmanager
def background_tasks(workers: int = 0):
    """Tasks that run while the caller goes on: spawned processes (``workers``, 0 = one per core)
    at the lowest CPU priority (nice BACKGROUND_NICE), so that they use only the cores the
    caller's own work leaves idle (the main job's reports while the next study's kernels step and
    its parent prepares). Yields ``submit(task)``. Leaving the block waits for every task and calls
    its ``done`` in the parent, in submit order; a failed task's error is raised (WorkerLostError
    for a dead worker) after the others have finished. ``submit.wait()`` does the same inside the
    block (tasks submitted after it are waited for at the block's end). An error inside the block
    cancels the tasks not yet started and waits for the running ones (a task killed while writing
    would leave its temporary files), then propagates; Ctrl-C ends the workers at once (they get
    it too)."""
    import threading
    from concurrent.futures import Future
    n = max(1, workers or (os.cpu_count() or 1))
    ctx = mp.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=init_worker,
                               initargs=(None, BACKGROUND_NICE))
    submitted: list[tuple[Task, Future]] = []
    queued: list[tuple[Task, Future]] = []       # not handed to the pool yet: at most n tasks are
    lock = threading.Lock()                      # (the pool queues what it is given beyond reach of cancel)
    state = {"running": 0, "closed": False}

    def feed(_done=None) -> None:
        with lock:
            if _done is not None:
                state["running"] -= 1
            while queued and state["running"] < n and not state["closed"]:
                task, outer = queued.pop(0)
                try:
                    with single_thread_blas():  # the pool spawns a worker on submit, with this environment
                        inner = pool.submit(_task_call, (task.fn, task.args, None, 1))
                except Exception as exc:  # noqa: BLE001 - a broken pool: the task's own error
                    outer.set_exception(exc)
                    continue
                state["running"] += 1
                inner.add_done_callback(lambda f, outer=outer: _copy_outcome(f, outer))
                inner.add_done_callback(feed)

    def submit(task: Task) -> None:
        outer: Future = Future()
        submitted.append((task, outer))
        with lock:
            queued.append((task, outer))
        feed()

    def wait() -> None:
        first_error = None
        while submitted:
            task, fut = submitted.pop(0)
            try:
                task.done(_result(fut, task.name))
            except Exception as exc:  # noqa: BLE001 - raised below, once every task has finished
                first_error = first_error or exc
        if first_error is not None:
            raise first_error
    submit.wait = wait
    try:
        yield submit
    except KeyboardInterrupt:
        pool.shutdown(wait=False, cancel_futures=True)
        for p in list((getattr(pool, "_processes", None) or {}).values()):
            p.terminate()
        raise
    except BaseException:
        with lock:
            state["closed"] = True              # nothing more starts; the running tasks finish
            queued.clear()
        pool.shutdown(wait=True)
        raise
    try:
        wait()
    finally:
        pool.shutdown(wait=True)


def _copy_outcome(src, dst) -> None:
    """The result or error of future ``src`` into future ``dst`` (cancelled: cancelled)."""
    if src.cancelled():
        dst.cancel()
        return
    exc = src.exception()
    if exc is not None:
        dst.set_exception(exc)
    else:
        dst.set_result(src.result())


def _run_dask(tasks: list[Task], workers: int, scheduler: str) -> None:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise RailbenchInputError("--scheduler", scheduler, "needs dask.distributed: pip install 'railbench[dask]'") from None
    cluster = None
    if scheduler == "local":
        n = max(1, min(workers or (os.cpu_count() or 1), len(tasks)))
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=20)
        except OSError as exc:
            raise RailbenchInputError("--scheduler", scheduler, "must be a reachable dask scheduler address",
                                      str(exc)) from None
    try:
        futs = {client.submit(t.fn, *t.args, pure=False,
                              key=f"railbench-{hashlib.sha1(t.name.encode()).hexdigest()[:12]}-{time.time_ns()}"): t
                for t in tasks}
        for fut in as_completed(list(futs)):
            t = futs[fut]
            r = fut.result()
            if t.progress is not None:
                t.progress(1, 1)
            t.done(r)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
