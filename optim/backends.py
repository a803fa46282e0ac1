"""Evaluation backends: serial, local processes, Dask distributed.

Each backend evaluates designs with :func:`optim.problem.evaluate_point` for one
:class:`optim.problem.ProblemSpec`: :meth:`Backend.map` returns the record of every evaluation
with its wall time and number of attempts, and calls ``on_result(i, record)`` as each one
arrives (the store writes it at once, so a crash loses nothing already evaluated).  The one
pymoo elementwise runner over a backend is :class:`optim.search.StoreRunner`.

* ``serial``: in this process.  No timeout (a hung simulation hangs the run).
* ``processes``: ``workers`` local processes (``spawn``ed: each imports the package and loads
  the compiled walker from the shared cache once, nothing compiled is pickled), one task at a
  time each.  A task that runs longer than ``timeout_s`` is recorded as "timed_out" and its
  worker killed and replaced; a worker that dies (segfault, OOM kill) is replaced and its task
  retried up to ``retries`` times, then recorded as "crashed".  Workers end when their parent
  does, ``kill -9`` included, within a second (:func:`optim.orphan.exit_with_parent`).
* ``dask``: a ``distributed`` scheduler at ``address`` (``tcp://host:port``); every worker loads
  the walker from its own (shared) cache on its first task.  At most one task per worker thread
  is in flight, so ``timeout_s`` counts from the start of the task; a timed-out task is
  cancelled and recorded as "timed_out" and its worker restarted (best effort, needs a nanny).
  Worker deaths are retried by the scheduler (``distributed.scheduler.allowed-failures``), then
  recorded as "crashed".

Results never depend on the backend or on the order in which they arrive: the evaluation is
deterministic and results are returned by index.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from collections import deque
from collections.abc import Callable, Sequence
from multiprocessing.connection import wait

import numpy as np

from optim.problem import ProblemSpec, context, evaluate_point, record_for_failure

BACKENDS: tuple[str, ...] = ("serial", "processes", "dask")
OnResult = Callable[[int, dict], None] | None


class Backend:
    """Base class: ``map`` evaluates."""

    name = "base"
    n_workers = 1

    def __init__(self, spec: ProblemSpec, timeout_s: float = 120.0, retries: int = 2) -> None:
        self.spec = spec
        self.timeout_s = float(timeout_s)
        self.retries = int(retries)

    def map(self, X: Sequence[np.ndarray], on_result: OnResult = None) -> list[dict]:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __getstate__(self):  # pymoo may deep-copy the problem holding us: keep only settings
        return {"spec": self.spec, "timeout_s": self.timeout_s, "retries": self.retries}

    def __setstate__(self, state):
        self.__dict__.update(state)


class SerialBackend(Backend):
    name = "serial"

    def __init__(self, spec: ProblemSpec, timeout_s: float = 120.0, retries: int = 2) -> None:
        super().__init__(spec, timeout_s, retries)
        context(spec).warm_up()

    def map(self, X, on_result: OnResult = None) -> list[dict]:
        out = []
        for i, x in enumerate(X):
            t0 = time.perf_counter()
            rec = evaluate_point(self.spec, x)
            rec.update(wall_s=time.perf_counter() - t0, attempts=1)
            out.append(rec)
            if on_result:
                on_result(i, rec)
        return out


# ----------------------------------------------------------------------------- processes


def _worker_main(conn, spec: ProblemSpec, parent_pid: int | None = None) -> None:
    """A local worker: load once, then evaluate ``(i, x)`` messages until EOF or ``None``; it
    ends with its parent ``parent_pid`` (:func:`optim.orphan.exit_with_parent`)."""
    if parent_pid is not None:
        from optim.orphan import exit_with_parent

        exit_with_parent(parent_pid)
    try:
        context(spec).warm_up()
        conn.send(("ready", os.getpid()))
        while True:
            msg = conn.recv()
            if msg is None:
                break
            i, x = msg
            t0 = time.perf_counter()
            rec = evaluate_point(spec, x)
            rec["wall_s"] = time.perf_counter() - t0
            conn.send(("done", i, rec))
    except (EOFError, BrokenPipeError, KeyboardInterrupt):  # parent gone or interrupted
        pass


class _Worker:
    def __init__(self, mpctx, spec: ProblemSpec) -> None:
        self.conn, child = mpctx.Pipe()
        self.proc = mpctx.Process(target=_worker_main, args=(child, spec, os.getpid()), daemon=True)
        self.proc.start()
        child.close()
        self.ready = False
        self.task: int | None = None
        self.t0 = 0.0

    def kill(self) -> None:
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join(timeout=5)
        self.conn.close()


class ProcessBackend(Backend):
    """``workers`` spawned local processes (see module docstring)."""

    name = "processes"

    def __init__(self, spec: ProblemSpec, workers: int | None = None, timeout_s: float = 120.0,
                 retries: int = 2) -> None:
        super().__init__(spec, timeout_s, retries)
        self.n_workers = int(workers or os.cpu_count() or 1)
        self._mp = mp.get_context("spawn")
        self._workers = [_Worker(self._mp, spec) for _ in range(self.n_workers)]
        self.restarts = 0
        self._startup_failures = 0

    def _replace(self, k: int) -> None:
        self._workers[k].kill()
        self._workers[k] = _Worker(self._mp, self.spec)
        self.restarts += 1

    def map(self, X, on_result: OnResult = None) -> list[dict]:
        X = [np.asarray(x, float) for x in X]
        results: list[dict | None] = [None] * len(X)
        attempts = [0] * len(X)
        pending = deque(range(len(X)))

        def finish(i: int, rec: dict) -> None:
            rec["attempts"] = attempts[i]
            results[i] = rec
            if on_result:
                on_result(i, rec)

        while pending or any(w.task is not None for w in self._workers):
            for w in self._workers:
                if w.ready and w.task is None and pending:
                    i = pending.popleft()
                    attempts[i] += 1
                    w.task, w.t0 = i, time.perf_counter()
                    w.conn.send((i, X[i]))
            now = time.perf_counter()
            deadlines = [w.t0 + self.timeout_s - now for w in self._workers if w.task is not None]
            ready = wait([w.conn for w in self._workers] + [w.proc.sentinel for w in self._workers],
                         timeout=max(0.0, min(deadlines)) if deadlines else 1.0)
            for k, w in enumerate(list(self._workers)):
                msg = None
                if w.conn in ready:
                    try:
                        msg = w.conn.recv()
                    except (EOFError, OSError):
                        msg = None
                if msg is not None and msg[0] == "ready":
                    w.ready = True
                    continue
                if msg is not None and msg[0] == "done":
                    _, i, rec = msg
                    w.task = None
                    finish(i, rec)
                    continue
                died = (w.conn in ready or w.proc.sentinel in ready) and not w.proc.is_alive()
                if died:
                    i = w.task
                    if not w.ready:
                        self._startup_failures += 1
                        if self._startup_failures > 2 + self.retries:
                            raise RuntimeError(f"evaluation workers die while starting (exit code "
                                               f"{w.proc.exitcode}); run the serial backend to see why")
                    self._replace(k)
                    if i is not None:
                        if attempts[i] > self.retries:
                            finish(i, {**record_for_failure(self.spec, "crashed", f"worker died {attempts[i]} times",
                                                            X[i]), "wall_s": 0.0})
                        else:
                            pending.appendleft(i)
                    continue
                if w.task is not None and time.perf_counter() - w.t0 > self.timeout_s:
                    i = w.task
                    self._replace(k)
                    finish(i, {**record_for_failure(self.spec, "timed_out", f"no result within {self.timeout_s:g} s",
                                                    X[i]), "wall_s": self.timeout_s})
        return results  # type: ignore[return-value]

    def close(self) -> None:
        for w in getattr(self, "_workers", []):
            try:
                w.conn.send(None)
            except (OSError, BrokenPipeError):
                pass
        for w in getattr(self, "_workers", []):
            w.proc.join(timeout=2)
            w.kill()
        self._workers = []


# ----------------------------------------------------------------------------- dask


def _dask_task(spec: ProblemSpec, x: np.ndarray) -> dict:
    t0 = time.perf_counter()
    rec = evaluate_point(spec, x)
    rec["wall_s"] = time.perf_counter() - t0
    return rec


def _dask_warm(spec: ProblemSpec) -> int:
    context(spec).warm_up()
    return os.getpid()


class DaskBackend(Backend):
    """Tasks on a ``distributed`` cluster at ``address`` (see module docstring)."""

    name = "dask"

    def __init__(self, spec: ProblemSpec, address: str, timeout_s: float = 120.0, retries: int = 2) -> None:
        super().__init__(spec, timeout_s, retries)
        from distributed import Client

        self.address = address
        self.client = Client(address, set_as_default=False, timeout=30)
        self.client.run(_dask_warm, spec)
        self.n_workers = max(1, sum(self.client.nthreads().values()))
        self._batch = 0

    def map(self, X, on_result: OnResult = None) -> list[dict]:
        from distributed.client import FutureCancelledError

        X = [np.asarray(x, float) for x in X]
        results: list[dict | None] = [None] * len(X)
        pending = deque(range(len(X)))
        running: dict = {}  # future -> (i, t0)
        self._batch += 1
        slots = max(1, sum(self.client.nthreads().values()))

        def finish(i: int, rec: dict, attempts: int = 1) -> None:
            rec["attempts"] = attempts
            results[i] = rec
            if on_result:
                on_result(i, rec)

        while pending or running:
            while pending and len(running) < slots:
                i = pending.popleft()
                fut = self.client.submit(_dask_task, self.spec, X[i], pure=False,
                                         key=f"walk-eval-{os.getpid()}-{self._batch}-{i}")
                running[fut] = (i, time.perf_counter())
            # poll (distributed.wait needs a default client, which we do not install)
            deadline = min(t0 for _, t0 in running.values()) + self.timeout_s
            while not any(f.done() for f in running) and time.perf_counter() < deadline:
                time.sleep(0.002)
            for fut in list(running):
                i, t0 = running[fut]
                if fut.done():
                    del running[fut]
                    try:
                        finish(i, fut.result())
                    except (FutureCancelledError, Exception) as exc:  # KilledWorker after the retries
                        finish(i, {**record_for_failure(self.spec, "crashed", f"{type(exc).__name__}: {exc}", X[i]),
                                   "wall_s": time.perf_counter() - t0}, attempts=self.retries + 1)
                elif time.perf_counter() - t0 > self.timeout_s:
                    del running[fut]
                    self._cancel_and_restart(fut)
                    finish(i, {**record_for_failure(self.spec, "timed_out", f"no result within {self.timeout_s:g} s",
                                                    X[i]), "wall_s": self.timeout_s})
                    now = time.perf_counter()  # the others waited for the restart: their clocks start again
                    running = {f: (j, now) for f, (j, _) in running.items()}
        return results  # type: ignore[return-value]

    def _cancel_and_restart(self, fut) -> None:
        """Cancel ``fut`` (first, so the scheduler does not run it again on the restarted
        worker), then restart the worker that holds it (best effort: needs a nanny)."""
        try:
            busy = [w for w, keys in self.client.processing().items() if fut.key in keys]
        except Exception:
            busy = []
        fut.cancel()
        if busy:
            try:
                self.client.restart_workers(busy, timeout=60, raise_for_error=False)
            except Exception:  # without a nanny the worker keeps its hung thread
                pass

    def close(self) -> None:
        client = getattr(self, "client", None)
        if client is not None:
            client.close()
            self.client = None


def make_backend(name: str, spec: ProblemSpec, workers: int | None = None, address: str | None = None,
                 timeout_s: float = 120.0, retries: int = 2) -> Backend:
    """A backend by name (:data:`BACKENDS`)."""
    if name == "serial":
        return SerialBackend(spec, timeout_s, retries)
    if name == "processes":
        return ProcessBackend(spec, workers, timeout_s, retries)
    if name == "dask":
        if not address:
            raise ValueError("backend 'dask' needs a scheduler address (tcp://host:port)")
        return DaskBackend(spec, address, timeout_s, retries)
    raise ValueError(f"backend = {name!r} is not allowed; allowed: {list(BACKENDS)}")
