"""Run one stage (:class:`optim.algorithms.Stage`): any pymoo algorithm on the walking problem,
evaluated on a backend, stored, checkpointed and resumable -- the same loop for NSGA-II and
CMA-ES.

The loop drives the algorithm through pymoo's ask/tell interface: ``infill()`` proposes a
generation, :class:`StoreRunner` evaluates it on the backend (:mod:`optim.backends`) and writes
every design to the store as it arrives (:mod:`optim.store`), ``advance()`` moves the algorithm
on and updates the stop rules (:mod:`optim.stopping`), and the generation's checkpoint (JSON:
stop-rule state, population, random generator state) is committed with its summary row.  One
progress line per generation and a final summary are printed.

Resume (``resume=True``): the stored run must have the same problem, algorithm, seed and start
(the budget may differ).  The algorithm is set up afresh and the run is **replayed** from the
store: every generation up to the newest checkpoint is asked again, the algorithm being
deterministic it asks for the same designs, whose evaluations are taken from the store, and the
replayed state is checked against the checkpoint (population and random generator); then the
generation that was cut off is asked, the designs already stored are taken and the rest
evaluated, and the run goes on -- it ends where the uninterrupted run ends, bit for bit (a
wall-time budget excepted: where it stops depends on the machine).  No algorithm object is ever
pickled.  Bounds widened in the code since the run started are adopted at the checkpoint (the
paper's rule, :func:`optim.space.widened_bounds`): NSGA-II's population is re-encoded in the new
unit cube (same values); a CMA-ES stage refuses (its search distribution lives in the old one).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from optim.algorithms import Stage, make_algorithm
from optim.backends import Backend, BackendError, make_backend
from optim.problem import ProblemSpec, WalkingProblem
from optim.space import BoundsNarrowed, Scaling, reencode, widened_bounds
from optim.stopping import StopRules, WalkerLog, is_walker
from optim.store import FEASIBLE_WALKER, Store, StoreError, x_hash


class SearchError(ValueError):
    """A stage that cannot run or resume as asked; the message says why."""


@dataclass(frozen=True)
class BackendConfig:
    """Where the evaluations run: ``backend`` (``"serial"``, ``"processes"``, ``"dask"``) with
    ``workers`` processes or the Dask ``scheduler``; ``timeout_s`` per evaluation and ``retries``
    of a dead worker's task."""

    backend: str = "processes"
    workers: int | None = None
    scheduler: str | None = None
    timeout_s: float = 120.0
    retries: int = 2

    def make(self, spec: ProblemSpec) -> Backend:
        return make_backend(self.backend, spec, workers=self.workers, address=self.scheduler,
                            timeout_s=self.timeout_s, retries=self.retries)


class StoreRunner:
    """pymoo elementwise runner, the one between any algorithm and a backend: evaluates a
    generation on ``backend``, reusing evaluations already in the store (a replayed or a resumed
    generation), and stores each new one as it arrives.  While ``replaying``, a design missing
    from the store is an error (the replay does not reproduce the run)."""

    def __init__(self, backend: Backend, store: Store, session: int, walkers: WalkerLog | None = None) -> None:
        self.backend, self.store, self.session = backend, store, session
        self.walkers = walkers
        self.cache: dict = store.cached()
        self.generation = 0
        self.replaying = False
        self.last: list[dict] = []
        self.reused = 0
        self.map_s = self.store_s = 0.0
        self.new_best = False

    def __call__(self, f, X) -> list[dict]:
        g = self.generation
        X = [np.asarray(x, float) for x in X]
        recs: list[dict | None] = [self.cache.get((g, x_hash(x))) for x in X]
        self.reused = sum(r is not None for r in recs)
        todo = [i for i, r in enumerate(recs) if r is None]
        if todo and self.replaying:
            raise SearchError(f"--resume: replaying the stored run, generation {g} asks for {len(todo)} design(s) that "
                              "are not in the store: the code, pymoo or the configuration changed since the run "
                              "started; start a new run (its store keeps every evaluation)")
        self.store_s = 0.0

        def on_result(j: int, rec: dict) -> None:
            t0 = time.perf_counter()
            i = todo[j]
            self.store.add_evaluation(g, i, X[i], rec, self.session)
            self.store_s += time.perf_counter() - t0

        t0 = time.perf_counter()
        for j, rec in enumerate(self.backend.map([X[i] for i in todo], on_result)):
            recs[todo[j]] = rec
        self.map_s = time.perf_counter() - t0
        self.last = recs  # type: ignore[assignment]
        self.new_best = False
        if self.walkers is not None:
            for r in recs:
                self.new_best |= self.walkers.add(r)
        return [{"F": r["F"], **({"G": r["G"]} if len(r["G"]) else {})} for r in recs]  # type: ignore[index]


@dataclass
class StageSummary:
    """What a stage did: generations, evaluations, walkers (every trial completed in the band,
    feasible), the best COT and R among them, the first walker (evaluations and elapsed time
    until its generation ended), wall time, stop reason, folder."""

    name: str
    generations: int
    evaluations: int
    walkers: int
    front_size: int
    best_cot: float | None
    best_r: float | None
    best_f: list[float] | None
    first_walker: dict | None
    wall_s: float
    stop: str
    out: Path

    def as_json(self) -> dict:
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in self.__dict__.items()}


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def spec_json(spec: ProblemSpec, stage: Stage, starts: list[dict[str, float]]) -> dict:
    """The stored problem a resume must match (JSON)."""
    import json

    d = {"participant": spec.participant, "fixed": [list(f) for f in spec.fixed], "cost": spec.cost.as_json(),
         "stage": stage.as_json(), "start": starts, "eval_delay_s": spec.eval_delay_s,
         **({"design": [list(d) for d in spec.design]} if spec.design else {})}
    return json.loads(json.dumps(d))  # tuples as lists, as the store gives them back


def fmt_num(v: float | None, spec: str = ".3f") -> str:
    return "-" if v is None else format(v, spec)


def fmt_time(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def walker_stats(store: Store) -> tuple[int, float | None, float | None]:
    """Number of walkers (every trial completed in the band, feasible) and their best COT and R."""
    row = store.db.execute(
        "SELECT COUNT(*), MIN(cot_krishnaswamy2011), MAX(r_mean) FROM evaluations "
        f"WHERE {FEASIBLE_WALKER}").fetchone()
    return int(row[0] or 0), row[1], row[2]


def first_walker(store: Store) -> dict | None:
    """The first walker of the run: its generation, index, the evaluations up to it and the
    elapsed time (s) when its generation ended."""
    row = store.db.execute(f"SELECT generation, idx FROM evaluations WHERE {FEASIBLE_WALKER} "
                           "ORDER BY generation, idx LIMIT 1").fetchone()
    if row is None:
        return None
    g, idx = row[0], row[1]
    before = store.db.execute("SELECT COUNT(*) FROM evaluations WHERE generation < ?", (g,)).fetchone()[0]
    gen = store.db.execute("SELECT elapsed_s FROM generations WHERE generation = ?", (g,)).fetchone()
    return {"generation": g, "idx": idx, "evaluations": int(before) + idx + 1,
            "elapsed_s": None if gen is None else gen[0]}


def best_row(store: Store):
    """The stored design with the lowest first objective among the walkers (feasible), else among
    all; None for an empty store."""
    for where in (FEASIBLE_WALKER, "1"):
        row = store.db.execute(f"SELECT * FROM evaluations WHERE {where} ORDER BY f1, generation, idx LIMIT 1"
                               ).fetchone()
        if row is not None:
            return row
    return None


def _population_json(pop) -> dict:
    G = pop.get("G")
    return {"X": pop.get("X").tolist(), "F": pop.get("F").tolist(), "G": G.tolist() if G.size else [],
            "hashes": [x_hash(x) for x in pop.get("X")]}


def _reencode_population(algorithm, old: Scaling, new: Scaling) -> None:
    for pop in (algorithm.pop, algorithm.opt):
        if pop is not None and len(pop):
            pop.set("X", reencode(pop.get("X"), old, new))


def run_stage(stage: Stage, spec: ProblemSpec, folder: str | Path, backends: BackendConfig = BackendConfig(),
              starts: list[dict[str, float]] | None = None, resume: bool = False, out=None,
              command: str | None = None, on_walker: Callable[[dict[str, float]], None] | None = None) -> StageSummary:
    """Run (or resume) ``stage`` on ``spec`` into ``folder`` (its store), started from the
    parameter sets ``starts`` (``{name: value}``; missing names: the base values); print a
    progress line per generation to ``out`` (default stdout) and a final summary.
    ``on_walker(values)`` is called after every generation that found a better walker (a design
    whose every trial completed in the band, feasible; the lowest first objective so far)."""
    out = sys.stdout if out is None else out
    starts = [dict(s) for s in (starts or [])]
    try:
        store = Store(folder, lock=True)  # the folder's lock first: one run per folder
    except StoreError as exc:
        raise SearchError(str(exc)) from None
    try:
        try:
            if resume and not store.legacy_checkpoints:
                store.check_spec()
        except StoreError as exc:
            raise SearchError(str(exc)) from None
        if store.count() and not resume:
            raise SearchError(f"{store.path.parent} already holds a run ({store.count()} evaluations): "
                              "use --resume to continue it, or another out folder")
        if resume and store.legacy_checkpoints and store.count():
            raise SearchError(f"{store.path}: its checkpoints are pickled algorithms (written by an earlier version), "
                              "which are not read any more; start a new run (the evaluations stay readable)")
        now = spec_json(spec, stage, starts)
        stored = store.get("spec")
        if resume and stored is not None:
            a, b = _flat(now), _flat(stored)
            diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
            if diff:
                raise SearchError(f"--resume: the configuration differs from the stored run in {diff}")
        store.set("spec", now)
        store.set("budget", stage.budget.__dict__)
        session = int(store.get("sessions", 0)) + 1
        store.set("sessions", session)
        store.set(f"command_{session}", command or " ".join(sys.argv))

        ck = store.last_checkpoint() if resume else None
        replay_to = ck[0] if ck else 0
        history = _bounds_history(store, stage, spec, session, replay_to, out)
        problem = WalkingProblem(spec)
        cube = Scaling.from_json(history[0])
        x_starts = [cube.encode(_start_values(problem, s)) for s in starts]
        algorithm = make_algorithm(stage, problem, x_starts)
        clock = _Clock({r["generation"]: r["elapsed_s"] for r in store.generations()})
        found = WalkerLog()
        rules = StopRules(stage.budget, clock, problem.n_obj, found)
        algorithm.setup(problem, termination=rules, seed=stage.seed, verbose=False)
        try:  # BackendError: no scheduler at the address, distributed missing, workers that cannot load
            with backends.make(spec) as backend:
                runner = StoreRunner(backend, store, session, found)
                problem.elementwise_runner = runner
                loop = _Loop(stage, algorithm, problem, runner, store, rules, clock, out, on_walker)
                stop = loop.run(replay_to, ck[1] if ck else None,
                                {h["generation"]: Scaling.from_json(h) for h in history[1:]}, cube)
        except BackendError as exc:
            kept = f" ({store.count()} evaluations are stored: --resume continues)" if store.count() else ""
            raise SearchError(f"{exc}{kept}") from None
        walkers, best_cot, best_r = walker_stats(store)
        opt = algorithm.opt
        best_f = None if opt is None or not len(opt) else [float(v) for v in opt.get("F").min(axis=0)]
        summary = StageSummary(name=stage.name, generations=loop.generation, evaluations=loop.n_eval,
                               walkers=walkers, front_size=len(rules.stall.front) if rules.stall else 0,
                               best_cot=best_cot, best_r=best_r, best_f=best_f, first_walker=first_walker(store),
                               wall_s=clock.elapsed, stop=stop, out=Path(folder))
        store.set("summary", summary.as_json())
        fw = summary.first_walker
        print(f"done: {stop}; {summary.generations} generations, {summary.evaluations} evaluations, {walkers} "
              f"walkers, front {summary.front_size}, best COT {fmt_num(best_cot)}, best R {fmt_num(best_r)}"
              + ("" if fw is None else f", first walker after {fw['evaluations']} evaluations")
              + f", wall {fmt_time(summary.wall_s)}; store {store.path}", file=out, flush=True)
        return summary
    finally:
        store.close()


def _bounds_history(store: Store, stage: Stage, spec: ProblemSpec, session: int, replay_to: int, out) -> list[dict]:
    """The bounds the run searched, from generation 0 on (``[{"generation", "lower", "upper"}, ...]``),
    with the code's bounds appended (and recorded) where they were widened since the checkpoint
    ``replay_to``; SearchError for narrowed bounds and for a widening under CMA-ES."""
    scaling = spec.scaling()
    history = store.get("bounds_history") or []
    if not history or not replay_to:
        history = [{"generation": 0, **scaling.bounds_json()}]
    try:
        widened = widened_bounds(Scaling.from_json(history[-1]), scaling)
    except BoundsNarrowed as exc:
        raise SearchError(f"--resume: {exc}") from None
    if widened:
        if stage.algorithm == "cma":
            raise SearchError(f"--resume: the bounds of {sorted(widened)} changed since this CMA-ES stage "
                              "started; its search distribution lives in the old unit cube. Start a new stage "
                              "from its best design instead")
        history.append({"generation": replay_to, **scaling.bounds_json()})
        store.set(f"bounds_widened_{session}", {"generation": replay_to, "bounds": widened})
        print(f"resume: bounds widened since generation {replay_to} ({', '.join(widened)}); the search "
              "continues in the new ones", file=out, flush=True)
    store.set("bounds_history", history)
    return history


def _start_values(problem: WalkingProblem, values: dict[str, float]) -> np.ndarray:
    from neuromech.params import PARAM_INDEX
    from optim.problem import context

    p = context(problem.spec).base.copy()
    for k, v in values.items():
        if k in PARAM_INDEX:
            p[PARAM_INDEX[k]] = v
    return p[context(problem.spec).index]


class _Clock:
    """The run's elapsed time (s): the stored one while replaying, then this session's added."""

    def __init__(self, stored: dict[int, float]) -> None:
        self.stored = stored
        self.elapsed = 0.0

    def __call__(self) -> float:
        return self.elapsed


class _Loop:
    def __init__(self, stage, algorithm, problem, runner: StoreRunner, store: Store, rules: StopRules, clock: _Clock,
                 out, on_walker=None) -> None:
        self.stage, self.algorithm, self.problem, self.runner = stage, algorithm, problem, runner
        self.store, self.rules, self.clock, self.out = store, rules, clock, out
        self.on_walker = on_walker
        self.better_walker = False
        self.generation = 0
        self.n_eval = 0

    def run(self, replay_to: int, checkpoint: dict | None, widen_at: dict[int, Scaling], cube: Scaling) -> str:
        algorithm, problem, runner, rules, clock = self.algorithm, self.problem, self.runner, self.rules, self.clock
        if replay_to:
            print(f"resume: replaying {replay_to} generation(s) from the store", file=self.out, flush=True)
        while True:
            if self.generation:
                reason = rules.stop_reason()
                if reason:
                    return reason
            g = self.generation + 1
            replaying = g <= replay_to
            runner.generation, runner.replaying = g, replaying
            runner.map_s = runner.store_s = 0.0
            t0 = time.perf_counter()
            pop = algorithm.infill()
            if pop is None or len(pop) == 0:
                return "the algorithm proposed no more designs"
            algorithm.evaluator.eval(problem, pop, algorithm=algorithm)
            self.better_walker |= runner.new_best
            elapsed0 = clock.elapsed
            clock.elapsed = clock.stored.get(g, elapsed0) if replaying else elapsed0 + time.perf_counter() - t0
            algorithm.advance(infills=pop)
            self.generation, self.n_eval = g, self.n_eval + len(pop)
            if replaying:
                if g == replay_to:
                    self._check_replay(checkpoint)
            else:
                clock.elapsed = elapsed0 + time.perf_counter() - t0
                self._checkpoint(pop, t0)
            if self.better_walker and not replaying and self.on_walker is not None:
                self.on_walker(dict(runner.walkers.best_values))
                self.better_walker = False
            if g in widen_at:
                _reencode_population(algorithm, cube, widen_at[g])
                cube = widen_at[g]

    def _state(self) -> dict:
        st = self.rules.stall
        rs = getattr(self.algorithm, "random_state", None)
        return {"generation": self.generation, "n_eval": self.n_eval, "elapsed_s": self.clock.elapsed,
                "stall": st.stall if st else 0, "front": st.front if st else [],
                "best_cv": st.best_cv if st else None, "rng": rs.bit_generator.state if rs is not None else {},
                "pop": _population_json(self.algorithm.pop)}

    def _check_replay(self, checkpoint: dict | None) -> None:
        if checkpoint is None:
            return
        now = self._state()
        same = (now["pop"]["hashes"] == checkpoint["pop"]["hashes"] and now["rng"] == checkpoint["rng"]
                and now["n_eval"] == checkpoint["n_eval"])
        if not same:
            raise SearchError(f"--resume: replaying the stored run did not reproduce its generation "
                              f"{self.generation} (the code or pymoo changed since it started); start a new run")
        print(f"resume: generation {self.generation} reproduced ({self.n_eval} evaluations from the store)",
              file=self.out, flush=True)

    def _checkpoint(self, pop, t0: float) -> None:
        runner, g = self.runner, self.generation
        recs = runner.last
        walkers = sum(all(t["status"] == "completed" for t in r.get("trials") or [r["metrics"]]) for r in recs)
        in_band = sum(is_walker(r) for r in recs)
        n_walkers, best_cot, best_r = walker_stats(self.store)
        st = self.rules.stall
        t_eval = runner.map_s - runner.store_s  # the backend's time (store writes happen inside map)
        state = self._state()
        summary = {"n_eval": len(pop), "n_total": self.n_eval, "walkers": walkers, "in_band": in_band,
                   "best_cot": best_cot, "best_r": best_r, "front_size": len(st.front) if st else 0,
                   "stall": st.stall if st else 0, "elapsed_s": self.clock.elapsed, "eval_s": t_eval,
                   "store_s": runner.store_s, "optimiser_s": time.perf_counter() - t0 - runner.map_s}
        self.store.checkpoint(g, state, summary)
        rate = (len(pop) - runner.reused) / t_eval if t_eval > 0 else float("nan")
        left = self.rules.generations_left(g, self.n_eval, self.stage.pop_size)
        eta = "" if left is None else f" | stop in <= {left} gen (~{fmt_time(left * self.clock.elapsed / g)})"
        best = ""
        if self.problem.n_obj == 1 and self.algorithm.opt is not None and len(self.algorithm.opt):
            best = f" | best cost {float(self.algorithm.opt.get('F').min()):.4f}"
        reused = f" | {runner.reused} reused" if runner.reused else ""
        self._warn_capped(pop)
        print(f"gen {g:4d} | {rate:6.1f} eval/s | walkers {walkers:3d} | in band {in_band:3d} | best COT "
              f"{fmt_num(best_cot)} | best R {fmt_num(best_r)}{best} | front {summary['front_size']:3d} | stall "
              f"{summary['stall']:2d} | evals {self.n_eval:6d} | elapsed {fmt_time(self.clock.elapsed)}{eta}{reused}",
              file=self.out, flush=True)


    def _warn_capped(self, pop) -> None:
        """Once per run: say so when most of a generation's costs sit at an objective's
        ``walk_cap``: the walkers beyond the cap all score alike, so the search cannot rank them
        (a scenario whose weights put its start above the cap stalls at the start)."""
        if getattr(self, "_capped_warned", False):
            return
        F = np.atleast_2d(np.asarray(pop.get("F"), float))
        for k, o in enumerate(self.stage.cost.objectives):
            if math.isfinite(o.walk_cap) and F.shape[1] > k and np.mean(F[:, k] == o.walk_cap) >= 0.5:
                print(f"warning: {int(np.sum(F[:, k] == o.walk_cap))} of {len(F)} costs of generation "
                      f"{self.generation} are at objective {k}'s walk_cap = {o.walk_cap:g}: walkers beyond it are "
                      f"not ranked; raise walk_cap (and fall_base to at least it)", file=self.out, flush=True)
                self._capped_warned = True
                return


def final_population(store_or_path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(X, F, G)`` of the population in the newest checkpoint."""
    store = store_or_path if isinstance(store_or_path, Store) else Store(store_or_path)
    try:
        ck = store.last_checkpoint()
        if ck is None:
            raise FileNotFoundError(f"{store.path}: no checkpoint")
        pop = ck[1]["pop"]
        return np.array(pop["X"], float), np.array(pop["F"], float), np.array(pop["G"], float)
    finally:
        if store is not store_or_path:
            store.close()
