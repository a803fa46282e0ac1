"""The Dask backend under trouble (issue 20): a worker stopped with SIGSTOP in the middle of a
run (its evaluation times out, is submitted again to the other worker, and the run ends equal to
the undisturbed one, repeated in a slow test), and Dask as users deploy it: a scheduler and two
workers started with Dask's own command-line tools, the optimiser's command line pointed at the
scheduler, one worker killed in the middle of the run."""

from __future__ import annotations

import os
import re
import shlex
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from optim.backends import _dask_warm
from optim.config import ConfigError, load_config, scheduler_address
from optim.nsga import main, run, spec_of
from tests._store_rows import stored_rows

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
    assert stored_rows(cfg.out) == stored_rows(reference)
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


# --------------------------------------------------------------------------- as deployed


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def documented_commands() -> list[str]:
    """The commands of docs/optimisation.md's Dask block (scheduler, worker, optimiser)."""
    text = (ROOT / "docs" / "optimisation.md").read_text()
    block = re.search(r"<!-- dask-commands -->\s*```sh\n(.*?)```", text, flags=re.S)
    assert block, "docs/optimisation.md: the Dask commands block (<!-- dask-commands -->) is missing"
    return [ln.split("  #", 1)[0].strip() for ln in block.group(1).splitlines() if ln.strip() and
            not ln.startswith("#")]


def test_the_documented_dask_commands_name_the_tools_and_the_scheduler() -> None:
    sched, worker, optimiser = documented_commands()
    assert sched.startswith(".venv/bin/dask scheduler --host 127.0.0.1 --port 8786")
    assert worker.startswith(".venv/bin/dask worker tcp://127.0.0.1:8786 --nworkers 1 --nthreads 1")
    assert optimiser.startswith(".venv/bin/python -m optim.nsga --config") and \
        "--scheduler tcp://127.0.0.1:8786" in optimiser
    assert scheduler_address("tcp://127.0.0.1:8786") == "tcp://127.0.0.1:8786"


@pytest.mark.parametrize("address", ["127.0.0.1:8786", "http://127.0.0.1:8786", "tcp://127.0.0.1", "tcp://:8786",
                                     "tcp://127.0.0.1:0", "tcp://127.0.0.1:port"])
def test_a_bad_scheduler_address_is_refused_by_name(address, tmp_path, capsys) -> None:
    with pytest.raises(ConfigError, match="scheduler"):
        scheduler_address(address)
    path = _config(tmp_path)
    capsys.readouterr()
    assert main(["--config", str(path), "--scheduler", address]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--scheduler" in err[0] and address in err[0], err
    assert not (tmp_path / "run").exists()


def test_no_scheduler_at_the_address_is_refused_by_name(tmp_path, capsys, monkeypatch) -> None:
    import optim.backends

    monkeypatch.setattr(optim.backends, "DASK_CONNECT_TIMEOUT_S", 2.0)
    address = f"tcp://127.0.0.1:{_free_port()}"
    path = _config(tmp_path)
    capsys.readouterr()
    assert main(["--config", str(path), "--scheduler", address]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and all(w in err[0] for w in ("--scheduler", "no Dask scheduler answers", address)), err
    assert not (tmp_path / "run").exists()


def _start(cmd: str, port: int, config: Path, log: Path) -> subprocess.Popen:
    argv = shlex.split(cmd.replace("8786", str(port)))
    argv = [str(Path(sys.executable).parent / a[len(".venv/bin/"):]) if a.startswith(".venv/bin/") else a
            for a in argv]
    argv = [str(config) if a == "run.toml" else a for a in argv]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # the workers import this checkout's optim
    return subprocess.Popen(argv, cwd=ROOT, env=env, stdout=log.open("w"), stderr=subprocess.STDOUT,
                            start_new_session=True)


def _kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)


@pytest.mark.slow
def test_dask_as_deployed_survives_a_killed_worker(reference, tmp_path) -> None:
    """The documented commands: ``dask scheduler``, two ``dask worker`` processes and the
    optimiser's command line pointed at the scheduler; one worker (its nanny and its process)
    killed with SIGKILL once 4 evaluations are stored; the run ends equal to the serial one."""
    sched_cmd, worker_cmd, opt_cmd = documented_commands()
    assert (Path(sys.executable).parent / "dask").exists(), "the dask command-line tool is not installed"
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    config = _config(tmp_path, timeout_s=30.0, eval_delay_s=0.3)
    procs: list[subprocess.Popen] = []
    try:
        procs.append(_start(sched_cmd, port, config, tmp_path / "scheduler.log"))
        procs += [_start(worker_cmd, port, config, tmp_path / f"worker{k}.log") for k in (1, 2)]
        deadline = time.monotonic() + 90
        with distributed.Client(address, set_as_default=False, timeout=60) as client:
            while len(client.scheduler_info(n_workers=-1)["workers"]) < 2:
                assert time.monotonic() < deadline, (tmp_path / "worker1.log").read_text()[-2000:]
                time.sleep(0.2)
        done = threading.Event()
        killed = []
        watcher = _when(tmp_path / "run" / "store.sqlite", 4, lambda: (_kill_group(procs[1]), killed.append(1)),
                        done)
        opt = _start(opt_cmd, port, config, tmp_path / "optimiser.log")
        try:
            rc = opt.wait(timeout=240)
        finally:
            done.set()
            if opt.poll() is None:
                _kill_group(opt)
        watcher.join(timeout=30)
        log = (tmp_path / "optimiser.log").read_text()
        assert rc == 0, log[-3000:]
        assert killed == [1], "the worker was not killed in the middle of the run"
        assert procs[1].poll() is not None and procs[2].poll() is None
    finally:
        for p in procs:
            _kill_group(p)
    assert stored_rows(tmp_path / "run") == stored_rows(reference)
    assert _max_attempts(tmp_path / "run") >= 2  # the killed worker's evaluation was tried again
