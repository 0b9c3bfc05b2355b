"""workbench.engine.executor.background_tasks: tasks that run while the caller goes on (the main
job's reports beside the next study). Oracles: the OS's own niceness of the worker (os.nice(0)),
the order the tasks were submitted in, and files the tasks write (present = the task ran to its
end)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from workbench.engine.executor import BACKGROUND_NICE, Task, background_tasks


def _niceness_and_pid() -> tuple[int, int]:
    return os.nice(0), os.getpid()


def _write_after(path: str, delay_s: float, text: str) -> str:
    time.sleep(delay_s)
    Path(path).write_text(text)
    return text


def _fail(msg: str) -> None:
    raise ValueError(msg)


def test_background_tasks_run_niced_in_other_processes_and_finish_in_submit_order(tmp_path):
    """Each task runs in a spawned process whose niceness is the parent's + BACKGROUND_NICE (the
    kernel caps it at 19); ``done`` runs in the parent for every task, in submit order, although
    the first task finishes last."""
    got: list = []
    parent_nice = os.nice(0)
    with background_tasks(2) as submit:
        submit(Task("slow", _write_after, (str(tmp_path / "a"), 1.0, "a"), got.append))
        submit(Task("fast", _write_after, (str(tmp_path / "b"), 0.0, "b"), got.append))
        submit(Task("nice", _niceness_and_pid, (), got.append))
        assert got == []                                  # the caller goes on meanwhile
    assert got[:2] == ["a", "b"]
    nice, pid = got[2]
    assert pid != os.getpid() and nice == min(19, parent_nice + BACKGROUND_NICE)
    assert (tmp_path / "a").read_text() == "a"


def test_a_failed_background_task_is_raised_after_the_others_finished(tmp_path):
    """The failing task's own error reaches the caller; the tasks beside it still ran to their end
    and had their ``done`` called."""
    got: list = []
    with pytest.raises(ValueError, match="report broke"):
        with background_tasks(2) as submit:
            submit(Task("bad", _fail, ("report broke",), got.append))
            submit(Task("good", _write_after, (str(tmp_path / "g"), 0.5, "g"), got.append))
    assert got == ["g"] and (tmp_path / "g").read_text() == "g"


def test_an_error_in_the_block_waits_for_running_tasks_and_cancels_the_rest(tmp_path):
    """An error in the caller's block (a later study failing) does not kill a task while it
    writes: the running task finishes (its file is complete); a task still queued behind it in a
    one-worker pool never starts."""
    with pytest.raises(RuntimeError, match="study failed"):
        with background_tasks(1) as submit:
            submit(Task("running", _write_after, (str(tmp_path / "r"), 1.5, "r"), lambda r: None))
            submit(Task("queued", _write_after, (str(tmp_path / "q"), 0.0, "q"), lambda r: None))
            time.sleep(1.0)                               # the first task has started (spawn < 1 s here)
            raise RuntimeError("study failed")
    assert (tmp_path / "r").read_text() == "r"
    assert not (tmp_path / "q").exists()


def _die() -> None:
    os._exit(9)


def test_a_dead_background_worker_is_worker_lost_and_ends_nothing_else_hanging(tmp_path):
    """A worker that dies (as under the OOM killer) gives WorkerLostError at the end of the block,
    also for the task queued behind it in a one-worker pool (the broken pool takes no more work),
    instead of a wait that never ends."""
    from workbench.engine.executor import WorkerLostError
    with pytest.raises(WorkerLostError, match="worker process died"):
        with background_tasks(1) as submit:
            submit(Task("dies", _die, (), lambda r: None))
            submit(Task("after", _write_after, (str(tmp_path / "x"), 0.0, "x"), lambda r: None))


def test_wait_inside_the_block_raises_there_and_later_tasks_still_run(tmp_path):
    """``submit.wait()`` inside the block: every task submitted so far has finished and its
    ``done`` was called, a failure is raised there (the caller turns it into its own message);
    tasks submitted after a successful wait are waited for at the block's end."""
    got: list = []
    with background_tasks(2) as submit:
        submit(Task("one", _write_after, (str(tmp_path / "1"), 0.2, "1"), got.append))
        submit.wait()
        assert got == ["1"]
        submit(Task("two", _write_after, (str(tmp_path / "2"), 0.2, "2"), got.append))
    assert got == ["1", "2"]
    with pytest.raises(ValueError, match="broke"):
        with background_tasks(1) as submit:
            submit(Task("bad", _fail, ("broke",), got.append))
            submit.wait()
            raise AssertionError("not reached: wait raises")
