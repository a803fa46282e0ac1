"""Workers of the processes backend end when their parent is killed (kill -9): the kernel's
death signal on Linux, a watchdog on the parent's pid everywhere (optim/orphan.py)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: the parent is killed this long after starting its workers (they are loading or evaluating)
BUSY_S = 4.0

PARENT = """
import sys, time
from optim.backends import ProcessBackend
from optim.cost import paper_cost
from optim.problem import ProblemSpec
from optim.space import Scaling

s = Scaling()
hang = ProblemSpec(cost=paper_cost(duration=0.1), fault=(("kind", "hang"), ("below", s.xu[0] + 1)))
b = ProcessBackend(hang, workers=2, timeout_s=600.0)
print(" ".join(str(w.proc.pid) for w in b._workers), flush=True)
b.map([s.xl, s.xu])  # both workers busy (loading, then a task that sleeps for an hour)
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (dead, not yet reaped by init) is gone for our purpose
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return not sys.platform.startswith("linux")


def _kill_parent_and_watch(code: str) -> list[int]:
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        pids = [int(v) for v in line.split()]
        assert len(pids) == 2 and all(_alive(p) for p in pids), line
        time.sleep(BUSY_S)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10.0  # generous: without the fix they live on for ever
        while any(_alive(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.05)
        return [p for p in pids if _alive(p)]
    finally:
        proc.kill()
        proc.wait()


def test_workers_of_a_killed_parent_exit() -> None:
    left = _kill_parent_and_watch(PARENT)
    for pid in left:  # clean up before failing
        os.kill(pid, signal.SIGKILL)
    assert left == []


def test_the_watchdog_alone_ends_an_orphan(tmp_path: Path) -> None:
    """Without the Linux death signal (as on other systems) the pid watchdog ends the worker."""
    code = (
        "import os, sys, time, subprocess\n"
        "child = subprocess.Popen([sys.executable, '-c', "
        "'import os, time, optim.orphan as o; o._death_signal = lambda: False; "
        "o.exit_with_parent(os.getppid(), poll_s=0.05); time.sleep(120)'])\n"
        "print(child.pid, child.pid, flush=True)\n"
        "time.sleep(120)\n")
    left = _kill_parent_and_watch(code)
    for pid in set(left):
        os.kill(pid, signal.SIGKILL)
    assert left == []


@pytest.mark.slow
def test_workers_of_a_killed_parent_exit_within_a_second() -> None:
    for _ in range(5):
        proc = subprocess.Popen([sys.executable, "-c", PARENT], cwd=ROOT, stdout=subprocess.PIPE, text=True)
        pids = [int(v) for v in proc.stdout.readline().split()]
        time.sleep(BUSY_S)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        time.sleep(1.0)
        left = [p for p in pids if _alive(p)]
        for pid in left:
            os.kill(pid, signal.SIGKILL)
        assert left == []
