"""The Dask backend under trouble (issue 20): a worker stopped with SIGSTOP in the middle of a
run (its evaluation times out, is submitted again to the other worker, and the run ends equal to
the undisturbed one, repeated in a slow test)."""

from __future__ import annotations

import os
import signal
import sqlite3
import threading
import time
from pathlib import Path

import pytest

from optim.backends import _dask_warm
from optim.config import load_config
from optim.nsga import run, spec_of

distributed = pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parent.parent
TINY = {"participant": "WBDS01", "seed": 7, "duration": 0.5, "pop_size": 6, "backend": "serial"}
#: the disturbed runs: 2 generations of 6, a short timeout
GENERATIONS, TIMEOUT_S = 2, 3.0


def _config(folder: Path, **over) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    d = {**TINY, "out": "run", **over}
    lines = [f"{k} = {v!r}".replace("'", '"') for k, v in d.items()]
    path = folder / "run.toml"
    path.write_text("\n".join(lines) + f"\n[budget]\ngenerations = {GENERATIONS}\n")
    return path


def _rows(out: Path) -> list[tuple]:
    db = sqlite3.connect(str(out / "store.sqlite"))
    try:
        return db.execute("SELECT generation, idx, x, f1, f2, g, status FROM evaluations "
                          "ORDER BY generation, idx").fetchall()
    finally:
        db.close()


def _count(db_file: Path) -> int:
    try:
        db = sqlite3.connect(f"file:{db_file}?mode=ro", uri=True, timeout=1)
        try:
            return db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
        finally:
            db.close()
    except sqlite3.OperationalError:
        return 0


def _max_attempts(out: Path) -> int:
    db = sqlite3.connect(str(out / "store.sqlite"))
    try:
        return db.execute("SELECT MAX(attempts) FROM evaluations").fetchone()[0]
    finally:
        db.close()


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The undisturbed serial run the disturbed Dask runs must equal."""
    folder = tmp_path_factory.mktemp("reference")
    cfg = load_config(_config(folder))
    run(cfg, out=open(os.devnull, "w"))
    return cfg.out


def _when(db_file: Path, n: int, action, done: threading.Event) -> threading.Thread:
    """A thread that calls ``action()`` once the store holds ``n`` evaluations (unless ``done``)."""
    def watch() -> None:
        while not done.is_set():
            if db_file.exists() and _count(db_file) >= n:
                action()
                return
            time.sleep(0.005)

    th = threading.Thread(target=watch, daemon=True)
    th.start()
    return th


def _signal(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except ProcessLookupError:  # already restarted by its nanny
        pass


def sigstop_run(reference: Path, folder: Path, stop_after: int) -> float:
    """A tiny optimiser run on a 2-worker LocalCluster whose first worker is stopped (SIGSTOP)
    once ``stop_after`` evaluations are stored; asserts it completes within 120 s, equal to
    ``reference``, with an evaluation tried twice; returns its wall time."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        cfg = load_config(_config(folder, backend="dask", scheduler=cluster.scheduler_address, timeout_s=TIMEOUT_S,
                                  eval_delay_s=0.2))
        with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
            pids = sorted(client.run(os.getpid).values())
            client.run(_dask_warm, spec_of(cfg))  # both workers in service from the first evaluation on
        done, stopped, errors = threading.Event(), [], []
        victim = pids[stop_after % 2]
        watcher = _when(cfg.out / "store.sqlite", stop_after,
                        lambda: (os.kill(victim, signal.SIGSTOP), stopped.append(victim)), done)

        def optimise() -> None:
            try:
                run(cfg, out=open(os.devnull, "w"))
            except BaseException as exc:  # noqa: BLE001 -- reported below
                errors.append(exc)

        t0 = time.perf_counter()
        th = threading.Thread(target=optimise, daemon=True)
        th.start()
        th.join(timeout=120)
        wall = time.perf_counter() - t0
        done.set()
        watcher.join(timeout=5)
        _signal(victim, signal.SIGKILL)  # the stopped worker, if its restart has not ended it yet
        assert not th.is_alive(), f"the run hangs ({wall:.0f} s) with worker {victim} stopped"
        assert not errors, errors
    assert stopped == [victim], "the worker was not stopped in the middle of the run"
    assert _rows(cfg.out) == _rows(reference)
    assert _max_attempts(cfg.out) >= 2  # the stopped worker's evaluation was tried again
    return wall


def test_a_run_with_a_stopped_worker_completes_equal_to_the_undisturbed_one(reference, tmp_path):
    wall = sigstop_run(reference, tmp_path, stop_after=3)
    assert wall < 60


@pytest.mark.slow
def test_runs_with_a_stopped_worker_complete_every_time(reference, tmp_path):
    """The issue saw 1 of 22 such runs hang: 20 runs, the worker stopped after 1..10 evaluations."""
    walls = [sigstop_run(reference, tmp_path / f"r{k}", stop_after=1 + k % 10) for k in range(20)]
    print(f"20/20 runs with a stopped worker completed; wall {min(walls):.1f}-{max(walls):.1f} s, "
          f"mean {sum(walls) / len(walls):.1f} s")
