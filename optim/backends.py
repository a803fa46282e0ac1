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
* ``dask``: a ``distributed`` scheduler at ``address`` (``tcp://host:port``; ``dask scheduler``
  and ``dask worker`` processes, or a ``LocalCluster``); every worker loads the walker from its
  own (shared) cache before its first task.  Each task is placed on a chosen worker, one per
  worker thread, so ``timeout_s`` counts from the start of the task.  A task past ``timeout_s``
  on a worker that still sends heartbeats is a hung simulation: recorded as "timed_out", its
  worker restarted (through its nanny).  A worker that sends none (stopped with ``SIGSTOP``, a
  frozen machine) is held out of service and restarted in the background, and its tasks are
  submitted again to the other workers; so are the tasks of a worker that left the cluster
  (killed) and of one that does not hand over a finished result within 5 s.  An evaluation is
  tried at most ``retries + 1`` times, then recorded as "crashed".  The backend never waits on a
  worker without a time limit (:class:`DaskBackend`).

Results never depend on the backend or on the order in which they arrive: the evaluation is
deterministic and results are returned by index.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import threading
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


def _worker_main(conn, spec: ProblemSpec, parent_pid: int | None = None, model: str | None = None) -> None:
    """A local worker: load once, then evaluate ``(i, x)`` messages until EOF or ``None``; it
    ends with its parent ``parent_pid`` (:func:`optim.orphan.exit_with_parent`).  A worker whose
    model (:func:`eom.compile.model_digest`) is not its parent's ``model`` -- a source edited
    after the search started -- answers ``("stale", pid, message)`` and ends."""
    if parent_pid is not None:
        from optim.orphan import exit_with_parent

        exit_with_parent(parent_pid)
    try:
        from eom.compile import model_digest

        if model is not None and model_digest() != model:
            conn.send(("stale", os.getpid(), "the model's source files (eom/, neuromech/) changed after this search "
                       "started: a worker started now would run another model than the search's; the evaluations "
                       "so far are kept, run the command again to resume with the model as it is now"))
            return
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
        from eom.compile import model_digest

        self.proc = mpctx.Process(target=_worker_main, args=(child, spec, os.getpid(), model_digest()), daemon=True)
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
                if msg is not None and msg[0] == "stale":
                    raise BackendError(msg[2])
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


#: a worker's task states (its heartbeat's task counts) that occupy one of its threads
_BUSY_STATES = ("executing", "long-running", "cancelled", "resumed", "ready", "constrained")


class BackendError(RuntimeError):
    """A backend that cannot be used (no scheduler at the address, workers that cannot load the
    walker); the message says why."""


#: seconds to wait for a Dask scheduler to answer
DASK_CONNECT_TIMEOUT_S = 30.0


def connect(address: str):
    """A ``distributed.Client`` of the scheduler at ``address`` (not the default client);
    BackendError naming the address if no scheduler answers within
    :data:`DASK_CONNECT_TIMEOUT_S`, or if ``distributed`` is not installed."""
    try:
        from distributed import Client
    except ImportError:
        raise BackendError("backend 'dask' needs the distributed package: pip install 'dask[distributed]' "
                           "(the project's 'distributed' extra)") from None
    try:
        return Client(address, set_as_default=False, timeout=DASK_CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise BackendError(f"scheduler {address}: no Dask scheduler answers there within "
                           f"{DASK_CONNECT_TIMEOUT_S:g} s ({type(exc).__name__}); start one with 'dask scheduler' "
                           "(docs/optimisation.md)") from None


def probe_scheduler(address: str) -> None:
    """BackendError (see :func:`connect`) unless a Dask scheduler answers at ``address``."""
    connect(address).close()


def require_scheduler(address: str, flag: str) -> None:
    """For a command line: a :class:`neuromech.cli.UsageError` naming ``flag`` (the argument the
    address came from) unless a Dask scheduler answers at ``address``; call it before any run
    folder is touched."""
    from neuromech.cli import UsageError

    try:
        probe_scheduler(address)
    except BackendError as exc:
        raise UsageError(f"{flag}: {exc}") from None


class _DaskWorker:
    """What the backend knows of one Dask worker: threads, heartbeats, warm-up and hold."""

    def __init__(self, address: str, nthreads: int) -> None:
        self.address, self.nthreads = address, max(1, int(nthreads))
        self.last_seen: float | None = None
        self.beats = 0             # heartbeats seen (changes of the scheduler's last_seen)
        self.busy = 0              # threads its last heartbeat reported busy
        self.status = "running"
        self.warm = None           # the warm-up future; ready once it is done
        self.ready = False
        self.held: str | None = None   # "lost" (stopped responding) or "hung" (a task ran past timeout_s)
        self.held_beats = 0


class _DaskTask:
    def __init__(self, i: int, worker: str) -> None:
        self.i, self.worker, self.t0 = i, worker, time.perf_counter()
        self.t_late: float | None = None   # when the task passed its timeout, and the heartbeats then
        self.beats_late = 0


class DaskBackend(Backend):
    """Tasks on a ``distributed`` cluster at ``address`` (see module docstring).

    Every task is placed on a chosen worker (``workers=[address]``, at most one task per worker
    thread), so its timeout counts from its start and the backend always knows where it runs.
    A task past ``timeout_s`` is judged by its worker's heartbeats: a worker that still beats
    runs a hung simulation (recorded "timed_out", the worker restarted); a worker that sent no
    heartbeat for ``stale_s`` after the deadline stopped responding (``SIGSTOP``, a frozen host):
    its tasks are cancelled and submitted again, under new keys, to the other workers, and it is
    held out (and restarted through its nanny, in the background) until it beats again with no
    busy thread.  A task whose worker left the cluster (killed) is submitted again too, and so is
    one whose finished result its worker does not hand over within ``gather_s`` (stopped after
    the task ended); an evaluation is tried at most ``retries + 1`` times, then recorded
    "crashed".  Nothing here waits on a worker without a time limit."""

    name = "dask"

    def __init__(self, spec: ProblemSpec, address: str, timeout_s: float = 120.0, retries: int = 2,
                 stale_s: float | None = None) -> None:
        super().__init__(spec, timeout_s, retries)
        import uuid

        self.address = address
        self.client = connect(address)
        self._token = uuid.uuid4().hex[:12]
        self._workers: dict[str, _DaskWorker] = {}
        self._refreshed = -1.0
        self._n_warm = 0
        self._stale_s = stale_s
        #: seconds to wait for a finished task's result from its worker (a small record: a worker
        #: that does not hand it over in this time has stopped responding)
        self.gather_s = 5.0
        self.restarts = 0
        self.resubmitted = 0
        self._restarting: list[threading.Thread] = []
        self._refresh(force=True)
        self.n_workers = max(1, sum(w.nthreads for w in self._workers.values()))
        self._batch = 0

    # ------------------------------------------------------------ the cluster, from the scheduler
    def _scheduler_workers(self) -> dict:
        try:
            return self.client.scheduler_info(n_workers=-1)["workers"]
        except TypeError:  # distributed before n_workers
            return self.client.scheduler_info()["workers"]

    def _refresh(self, force: bool = False) -> None:
        """Workers joined or gone, heartbeats, warm-ups (at most every 0.2 s unless forced)."""
        now = time.perf_counter()
        if not force and now - self._refreshed < 0.2:
            return
        self._refreshed = now
        info = self._scheduler_workers()
        for addr in [a for a in self._workers if a not in info]:
            w = self._workers.pop(addr)
            if w.warm is not None:
                w.warm.cancel()
        for addr, d in info.items():
            w = self._workers.get(addr)
            if w is None:
                w = self._workers[addr] = _DaskWorker(addr, d.get("nthreads", 1))
                self._n_warm += 1
                w.warm = self.client.submit(_dask_warm, self.spec, workers=[addr], allow_other_workers=False,
                                            pure=False, key=f"walk-warm-{self._token}-{self._n_warm}")
            seen = d.get("last_seen")
            if seen != w.last_seen:
                w.last_seen = seen
                w.beats += 1
                counts = (d.get("metrics") or {}).get("task_counts") or {}
                w.busy = sum(int(counts.get(s, 0)) for s in _BUSY_STATES)
            w.status = str(d.get("status", "running")).rsplit(".", 1)[-1]
            if w.warm is not None and w.warm.done():
                fut, w.warm = w.warm, None
                if fut.status == "finished":
                    w.ready = True
                elif fut.status == "error" and addr in info:
                    try:
                        exc = fut.exception(timeout=self.gather_s)
                    except Exception:  # noqa: BLE001 -- not known: tried again when the worker comes back
                        exc = None
                    if exc is not None and not type(exc).__name__.startswith("Killed"):
                        raise BackendError(f"Dask worker {addr} cannot load the walker: {type(exc).__name__}: {exc}")
            if w.held and w.beats - w.held_beats >= 2 and w.busy == 0:
                w.held = None  # it beats again and no thread is busy: back in service

    def stale_s(self) -> float:
        """Seconds without a heartbeat after which a worker past a task's deadline counts as
        stopped: 4 of the scheduler's heartbeat intervals, at least 2 s."""
        if self._stale_s is not None:
            return self._stale_s
        n = len(self._workers)
        interval = 0.5 if n <= 10 else 1.0 if n < 50 else 2.0 if n < 200 else n / 200 + 1
        return max(2.0, 4 * interval)

    def _hold(self, w: _DaskWorker, why: str) -> None:
        """Take ``w`` out of service and restart it through its nanny, in the background."""
        if w.held:
            return
        w.held, w.held_beats = why, w.beats
        self.restarts += 1
        client, addr = self.client, w.address

        def restart() -> None:
            try:
                client.restart_workers([addr], timeout=30, raise_for_error=False)
            except Exception:  # no nanny, or the client closed meanwhile: the worker stays held
                pass

        th = threading.Thread(target=restart, name=f"dask-restart-{addr}", daemon=True)
        th.start()
        self._restarting.append(th)

    # ------------------------------------------------------------ evaluation
    def map(self, X, on_result: OnResult = None) -> list[dict]:
        from distributed.client import FutureCancelledError

        X = [np.asarray(x, float) for x in X]
        results: list[dict | None] = [None] * len(X)
        attempts = [0] * len(X)
        pending = deque(range(len(X)))
        running: dict = {}  # future -> _DaskTask
        self._batch += 1
        n_sub = 0
        woke = threading.Event()
        waiting_since = time.perf_counter()
        warned = False

        def finish(i: int, rec: dict) -> None:
            rec["attempts"] = attempts[i]
            results[i] = rec
            if on_result:
                on_result(i, rec)

        def again(i: int, why: str) -> None:
            if attempts[i] > self.retries:
                finish(i, {**record_for_failure(self.spec, "crashed", f"{why} ({attempts[i]} attempts)", X[i]),
                           "wall_s": 0.0})
            else:
                self.resubmitted += 1
                pending.appendleft(i)

        def lose(w: _DaskWorker) -> None:  # w stopped responding: hold it, its tasks again elsewhere
            self._hold(w, "lost")
            for f2, t2 in list(running.items()):
                if t2.worker == w.address:
                    del running[f2]
                    f2.cancel()
                    again(t2.i, f"Dask worker {w.address} stopped responding")

        while pending or running:
            self._refresh(force=not running)
            # submit: one task per free thread of a ready worker in service
            for w in self._workers.values():
                if not pending:
                    break
                if not w.ready or w.held or w.status != "running":
                    continue
                free = w.nthreads - sum(t.worker == w.address for t in running.values())
                for _ in range(max(0, free)):
                    if not pending:
                        break
                    i = pending.popleft()
                    attempts[i] += 1
                    n_sub += 1
                    fut = self.client.submit(_dask_task, self.spec, X[i], pure=False, workers=[w.address],
                                             allow_other_workers=False,
                                             key=f"walk-eval-{self._token}-{self._batch}-{i}-{n_sub}")
                    fut.add_done_callback(lambda _f: woke.set())
                    running[fut] = _DaskTask(i, w.address)
            if pending and not running:
                if not warned and time.perf_counter() - waiting_since > 30:
                    print(f"dask: waiting for a worker at {self.address} ({len(self._workers)} known, none "
                          "ready and in service)", file=sys.stderr, flush=True)
                    warned = True
                time.sleep(0.1)
                continue
            waiting_since = time.perf_counter()
            woke.wait(0.2)
            woke.clear()
            self._refresh()
            now = time.perf_counter()
            for fut in list(running):
                t = running.get(fut)
                if t is None:  # taken out with its worker below
                    continue
                w = self._workers.get(t.worker)
                if fut.done():
                    del running[fut]
                    if fut.status == "finished":
                        # the result sits on the worker: fetched with a timeout, never from a held one
                        try:
                            if w is not None and w.held == "lost":
                                raise TimeoutError("the worker is held out of service")
                            rec = fut.result(timeout=self.gather_s)
                        except Exception as exc:  # its worker does not hand the result over: stopped
                            fut.cancel()
                            if w is not None:
                                lose(w)
                            again(t.i, f"the result could not be fetched from Dask worker {t.worker} "
                                       f"({type(exc).__name__})")
                            continue
                        finish(t.i, rec)
                        continue
                    try:  # the error is the scheduler's (no worker asked); a timeout all the same
                        exc = fut.exception(timeout=self.gather_s) if fut.status == "error" else None
                    except Exception as err:  # noqa: BLE001 -- treated as a lost worker
                        exc = FutureCancelledError(t.worker, type(err).__name__)
                    if fut.status == "cancelled" or type(exc).__name__ == "KilledWorker" or isinstance(
                            exc, FutureCancelledError):
                        again(t.i, f"Dask worker lost ({type(exc).__name__ if exc else 'cancelled'})")
                    else:  # the evaluation itself raised: the same design would raise again
                        finish(t.i, {**record_for_failure(self.spec, "crashed", f"{type(exc).__name__}: {exc}",
                                                          X[t.i]), "wall_s": now - t.t0})
                elif w is None:  # its worker left the cluster (killed; restarted under a new address)
                    del running[fut]
                    fut.cancel()
                    again(t.i, "Dask worker died")
                elif now - t.t0 > self.timeout_s:
                    if t.t_late is None:
                        t.t_late, t.beats_late = now, w.beats
                    if w.beats - t.beats_late >= 2:  # it still beats: the simulation hangs
                        del running[fut]
                        fut.cancel()
                        self._hold(w, "hung")
                        finish(t.i, {**record_for_failure(self.spec, "timed_out",
                                                          f"no result within {self.timeout_s:g} s", X[t.i]),
                                     "wall_s": self.timeout_s})
                    elif now - t.t_late > self.stale_s():  # no heartbeat: the worker stopped responding
                        lose(w)
        return results  # type: ignore[return-value]

    def close(self, restart_wait_s: float = 20.0) -> None:
        """Close the client, after the restarts of held workers have ended (at most
        ``restart_wait_s``: the cluster is left with every worker in service)."""
        client = getattr(self, "client", None)
        if client is not None:
            end = time.perf_counter() + restart_wait_s
            for th in getattr(self, "_restarting", []):
                th.join(timeout=max(0.0, end - time.perf_counter()))
            try:
                client.close()
            finally:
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
