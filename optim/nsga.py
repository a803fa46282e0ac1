"""NSGA-II search (pymoo) over the 28 parameters, persistent and resumable.

    python -m optim.nsga --config run.toml [--resume]

The run (configuration: :mod:`optim.config`) drives pymoo's ``NSGA2`` (population
``pop_size``, SBX crossover and polynomial mutation, pymoo's defaults) through its ask/tell
interface: ``infill()`` proposes a generation, :class:`StoreRunner` evaluates it on the chosen
backend (:mod:`optim.backends`) and writes every individual to the store as it arrives
(:mod:`optim.store`), ``advance()`` selects the survivors, and a checkpoint (the pickled
algorithm with its population and ``numpy.random.Generator``, and the stop-rule state) is
committed with the generation's summary row.

Start: pymoo's random initial population (the paper's), or seeded: the design vectors of the
``start`` parameter files, completed with uniform random vectors drawn from the seed.

Stop (the first rule met, checked after each generation): the paper's rule, no new
Pareto-optimal solution for ``budget.stall_generations`` generations -- "new" meaning a
feasible (in-band walker; with ``mechanism_max`` also within the mechanism limit) non-dominated
individual of the population that was not in the previous generation's front; while no
individual is feasible, a generation counts as new when the smallest constraint violation (the
staged fall/band/mechanism measure, :mod:`optim.problem`) falls -- or the generation, evaluation
or wall-time budget.  The progress line's "in band" counts the feasible walkers.

Reproducibility: the same seed and configuration give the same run bit for bit on every
backend (evaluations are deterministic, results are placed by index, and pymoo draws all its
random numbers from the algorithm's own Generator).  ``--resume`` loads the newest checkpoint,
asks the restored algorithm for the next generation -- the same individuals the killed process
was evaluating -- takes those already in the store from it, evaluates the rest, and goes on:
the final front equals that of the uninterrupted run.  A wall-time budget is the exception
(where it stops depends on the machine).
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.core.problem import LoopedElementwiseEvaluation
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

from optim.backends import Backend, make_backend
from optim.config import ConfigError, RunConfig, load_config
from optim.problem import ProblemSpec, Scaling, WalkingProblem, read_param_file
from optim.store import Store, x_hash


def spec_of(cfg: RunConfig) -> ProblemSpec:
    fixed = tuple(sorted(read_param_file(cfg.params).items())) if cfg.params else ()
    return ProblemSpec(participant=cfg.participant, fixed=fixed, duration=cfg.duration, dt=cfg.dt,
                       eval_delay_s=cfg.eval_delay_s, mechanism_max=cfg.mechanism_max, shape_weight=cfg.shape_weight)


class StoreRunner:
    """pymoo elementwise runner: evaluates a generation on ``backend``, reusing evaluations
    already in the store (a resumed generation), and stores each new one as it arrives."""

    def __init__(self, backend: Backend, store: Store, names: tuple[str, ...], decode, session: int) -> None:
        self.backend, self.store, self.names, self.decode, self.session = backend, store, names, decode, session
        self.cache: dict = store.cached()
        self.generation = 0
        self.last: list[dict] = []
        self.reused = 0
        self.map_s = self.store_s = 0.0

    def __call__(self, f, X) -> list[dict]:
        g = self.generation
        X = [np.asarray(x, float) for x in X]
        recs: list[dict | None] = [self.cache.get((g, x_hash(x))) for x in X]
        self.reused = sum(r is not None for r in recs)
        todo = [i for i, r in enumerate(recs) if r is None]

        self.store_s = 0.0

        def on_result(j: int, rec: dict) -> None:
            t0 = time.perf_counter()
            i = todo[j]
            self.store.add_evaluation(g, i, X[i], self.names, self.decode(X[i]), rec, self.session)
            self.store_s += time.perf_counter() - t0

        t0 = time.perf_counter()
        for j, rec in enumerate(self.backend.map([X[i] for i in todo], on_result)):
            recs[todo[j]] = rec
        self.map_s = time.perf_counter() - t0
        self.last = recs  # type: ignore[assignment]
        return [{"F": r["F"], "G": r["G"]} for r in recs]  # type: ignore[index]


@dataclass
class RunSummary:
    generations: int
    evaluations: int
    walkers: int
    in_band: int
    front_size: int
    best_cot: float | None
    best_r: float | None
    wall_s: float
    stop: str
    out: Path


def _front(pop) -> tuple[list[str], float]:
    """Hashes of the feasible non-dominated individuals of ``pop`` and the smallest violation."""
    F, G, X = pop.get("F"), pop.get("G"), pop.get("X")
    cv = np.maximum(G, 0.0).sum(axis=1)
    feas = np.flatnonzero(cv <= 0)
    hashes = []
    if feas.size:
        nd = NonDominatedSorting().do(F[feas], only_non_dominated_front=True)
        hashes = sorted(x_hash(X[feas[k]]) for k in nd)
    return hashes, float(cv.min()) if len(cv) else float("inf")


def _pickle_algorithm(algorithm) -> bytes:
    problem = algorithm.problem
    runner = problem.elementwise_runner
    problem.elementwise_runner = LoopedElementwiseEvaluation()
    try:
        return pickle.dumps(algorithm, protocol=pickle.HIGHEST_PROTOCOL)
    finally:
        problem.elementwise_runner = runner


def initial_sampling(cfg: RunConfig, problem: WalkingProblem):
    from pymoo.operators.sampling.rnd import FloatRandomSampling

    if not cfg.start:
        return FloatRandomSampling()
    seeded = [problem.encode_params(read_param_file(f)) for f in cfg.start]
    rng = np.random.default_rng([cfg.seed, 1])
    n_rand = cfg.pop_size - len(seeded)
    if cfg.start_sigma > 0:  # perturbations of the seeds, in turn, clipped to the bounds
        base = np.array([seeded[i % len(seeded)] for i in range(n_rand)]).reshape(n_rand, problem.n_var)
        noise = rng.normal(0.0, cfg.start_sigma, (n_rand, problem.n_var)) * (problem.xu - problem.xl)
        rand = np.clip(base + noise, problem.xl, problem.xu)
    else:
        rand = problem.xl + rng.random((n_rand, problem.n_var)) * (problem.xu - problem.xl)
    return np.vstack([np.array(seeded), rand]) if n_rand else np.array(seeded)


def _fmt_time(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def _archive_stats(store: Store) -> tuple[int, int, float | None, float | None]:
    row = store.db.execute(
        "SELECT SUM(status = 'completed'), SUM(status = 'completed' AND g <= 0), "
        "MIN(CASE WHEN g <= 0 THEN cot_krishnaswamy2011 END), MAX(CASE WHEN g <= 0 THEN r_mean END) "
        "FROM evaluations").fetchone()
    return int(row[0] or 0), int(row[1] or 0), row[2], row[3]


def run(cfg: RunConfig, resume: bool = False, out=None, command: str | None = None) -> RunSummary:
    """Run (or resume) the search of ``cfg``; print a progress line per generation to ``out``
    (default stdout) and a final summary."""
    out = sys.stdout if out is None else out
    spec = spec_of(cfg)
    store = Store(cfg.out)
    try:
        if store.count() and not resume:
            raise ConfigError(f"out = {str(cfg.out)!r} already holds a run ({store.count()} evaluations): "
                              "use --resume to continue it, or another out folder")
        stored = store.get("spec")
        if resume and stored is not None:
            now = _spec_json(spec, cfg)
            diff = sorted(k for k in set(now) | set(stored) if now.get(k) != stored.get(k))
            if diff:
                raise ConfigError(f"--resume: the configuration differs from the stored run in {diff}")
        store.set("spec", _spec_json(spec, cfg))
        store.set("config", cfg.as_json())
        session = int(store.get("sessions", 0)) + 1
        store.set("sessions", session)
        store.set(f"command_{session}", command or " ".join(sys.argv))

        problem = WalkingProblem(spec)
        ck = store.last_checkpoint() if resume else None
        if ck is not None:
            _, algorithm, state = ck
            algorithm.problem.spec = spec  # identical (checked), but re-bound to this process
            problem = algorithm.problem
            widened = _adopt_widened_bounds(problem)
            if widened:
                store.set(f"bounds_widened_{session}", {"generation": state["generation"], "bounds": widened})
                print(f"resume: bounds widened since generation {state['generation']} "
                      f"({', '.join(widened)}); the search continues in the new ones", file=out, flush=True)
        else:
            algorithm = NSGA2(pop_size=cfg.pop_size, sampling=initial_sampling(cfg, problem),
                              eliminate_duplicates=True)
            algorithm.setup(problem, termination=("n_gen", 10**9), seed=cfg.seed, verbose=False)
            state = {"generation": 0, "stall": 0, "front": [], "best_cv": None, "elapsed_s": 0.0, "n_eval": 0}
        backend = make_backend(cfg.backend, spec, workers=cfg.workers, address=cfg.scheduler,
                               timeout_s=cfg.timeout_s, retries=cfg.retries)
        with backend:
            runner = StoreRunner(backend, store, problem.scaling.names, problem.scaling.decode, session)
            problem.elementwise_runner = runner
            stop = _loop(cfg, algorithm, problem, runner, store, state, out)
        walkers, band, best_cot, best_r = _archive_stats(store)
        summary = RunSummary(generations=state["generation"], evaluations=state["n_eval"], walkers=walkers,
                             in_band=band, front_size=len(state["front"]), best_cot=best_cot, best_r=best_r,
                             wall_s=state["elapsed_s"], stop=stop, out=cfg.out)
        store.set("summary", {k: (str(v) if isinstance(v, Path) else v) for k, v in summary.__dict__.items()})
        print(f"done: {stop}; {summary.generations} generations, {summary.evaluations} evaluations, "
              f"{walkers} walkers ({band} in the band), front {summary.front_size}, best COT "
              f"{'-' if best_cot is None else f'{best_cot:.3f}'}, best R {'-' if best_r is None else f'{best_r:.3f}'}, "
              f"wall {_fmt_time(summary.wall_s)}; store {store.path}", file=out, flush=True)
        return summary
    finally:
        store.close()


def _adopt_widened_bounds(problem: WalkingProblem) -> dict[str, list[float]]:
    """A resumed run's problem keeps the bounds it was pickled with.  Where the code's bounds
    (``neuromech/params.py``) were widened since, by the paper's rule (Section II-E: a bound the
    optimisation reached is expanded and the optimisation rerun), adopt them: the design
    variables are the parameters themselves (or their log10), so the population keeps its
    meaning.  Returns ``{name: [old lower, old upper, new lower, new upper]}`` of the widened
    ones; a narrowed bound raises ConfigError naming it (its population could lie outside)."""
    old, new = problem.scaling, Scaling()
    changed = {n: [float(a), float(b), float(c), float(d)]
               for n, a, b, c, d in zip(new.names, old.lower, old.upper, new.lower, new.upper) if (a, b) != (c, d)}
    narrowed = sorted(n for n, (a, b, c, d) in changed.items() if c > a or d < b)
    if narrowed:
        raise ConfigError(f"--resume: the bounds of {narrowed} are narrower than when the run started; a "
                          "resumed run may only widen them (start a new run for narrower bounds)")
    if changed:
        problem.scaling, problem.xl, problem.xu = new, new.xl, new.xu
    return changed


def _spec_json(spec: ProblemSpec, cfg: RunConfig) -> dict:
    """The stored problem a ``--resume`` must match.  The mechanism fields appear only when set,
    so a run stored before they existed resumes under a configuration without them."""
    d = {"participant": spec.participant, "fixed": [list(f) for f in spec.fixed], "duration": spec.duration,
         "dt": spec.dt, "band": list(spec.band), "seed": cfg.seed, "pop_size": cfg.pop_size,
         "start": [str(s) for s in cfg.start], "eval_delay_s": spec.eval_delay_s}
    if spec.mechanism_max is not None:
        d["mechanism_max"] = spec.mechanism_max
    if spec.shape_weight:
        d["shape_weight"] = spec.shape_weight
    return d


def _stop_reason(cfg: RunConfig, state: dict, session_t0: float, session_elapsed0: float) -> str | None:
    b = cfg.budget
    if state["generation"] and state["stall"] >= b.stall_generations:
        return f"no new Pareto-optimal solution for {state['stall']} generations"
    if b.generations is not None and state["generation"] >= b.generations:
        return f"generation budget ({b.generations}) reached"
    if b.evaluations is not None and state["n_eval"] >= b.evaluations:
        return f"evaluation budget ({b.evaluations}) reached"
    if b.time_s is not None and session_elapsed0 + time.perf_counter() - session_t0 >= b.time_s:
        return f"time budget ({b.time_s:g} s) reached"
    return None


def _loop(cfg: RunConfig, algorithm, problem, runner: StoreRunner, store: Store, state: dict, out) -> str:
    t_session = time.perf_counter()
    elapsed0 = state["elapsed_s"]
    while True:
        stop = _stop_reason(cfg, state, t_session, elapsed0)
        if stop:
            return stop
        t0 = time.perf_counter()
        g = state["generation"] + 1
        runner.generation = g
        runner.map_s = runner.store_s = 0.0
        pop = algorithm.infill()
        algorithm.evaluator.eval(problem, pop, algorithm=algorithm)
        t_eval = runner.map_s - runner.store_s  # the backend's time (store writes happen inside map)
        algorithm.advance(infills=pop)
        front, best_cv = _front(algorithm.pop)
        if g == 1:
            new = True
        elif front:
            new = bool(set(front) - set(state["front"]))
        else:
            new = state["best_cv"] is None or best_cv < state["best_cv"]
        state.update(generation=g, stall=0 if new else state["stall"] + 1, front=front,
                     best_cv=best_cv if state["best_cv"] is None else min(best_cv, state["best_cv"]),
                     n_eval=state["n_eval"] + len(pop))
        dt_gen = time.perf_counter() - t0
        state["elapsed_s"] = state["elapsed_s"] + dt_gen
        recs = runner.last
        walkers = sum(r["metrics"]["status"] == "completed" for r in recs)
        band = sum(r["metrics"]["status"] == "completed" and r["G"][0] <= 0 for r in recs)
        _, _, best_cot, best_r = _archive_stats(store)
        summary = {"n_eval": len(pop), "n_total": state["n_eval"], "walkers": walkers, "in_band": band,
                   "best_cot": best_cot, "best_r": best_r, "front_size": len(front), "stall": state["stall"],
                   "elapsed_s": state["elapsed_s"], "eval_s": t_eval, "store_s": runner.store_s}
        blob = _pickle_algorithm(algorithm)
        summary["optimiser_s"] = time.perf_counter() - t0 - runner.map_s  # ask, tell, stop rule, checkpoint
        store.checkpoint(g, blob, _rng_state(algorithm), state, summary)
        rate = (len(pop) - runner.reused) / t_eval if t_eval > 0 else float("nan")
        gens_left = cfg.budget.stall_generations - state["stall"]
        if cfg.budget.generations is not None:
            gens_left = min(gens_left, cfg.budget.generations - g)
        if cfg.budget.evaluations is not None:
            gens_left = min(gens_left, -(-(cfg.budget.evaluations - state["n_eval"]) // cfg.pop_size))
        eta = max(gens_left, 0) * state["elapsed_s"] / g
        print(f"gen {g:4d} | {rate:6.1f} eval/s | walkers {walkers:3d} | in band {band:3d} | best COT "
              f"{'-' if best_cot is None else f'{best_cot:.3f}'} | best R {'-' if best_r is None else f'{best_r:.3f}'} "
              f"| front {len(front):3d} | stall {state['stall']:2d} | elapsed {_fmt_time(state['elapsed_s'])} "
              f"| stop in <= {max(gens_left, 0)} gen (~{_fmt_time(eta)})"
              + (f" | {runner.reused} reused" if runner.reused else ""), file=out, flush=True)


def _rng_state(algorithm) -> dict:
    rs = getattr(algorithm, "random_state", None)
    return rs.bit_generator.state if rs is not None else {}


def final_population(store_or_path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(X, F, G)`` of the population in the newest checkpoint."""
    store = store_or_path if isinstance(store_or_path, Store) else Store(store_or_path)
    try:
        ck = store.last_checkpoint()
        if ck is None:
            raise FileNotFoundError(f"{store.path}: no checkpoint")
        pop = ck[1].pop
        return pop.get("X"), pop.get("F"), pop.get("G")
    finally:
        if store is not store_or_path:
            store.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m optim.nsga", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", required=True, help="run configuration TOML (see optim/config.py)")
    ap.add_argument("--resume", action="store_true", help="continue the run stored in the configuration's out folder")
    ap.add_argument("--results", default=None,
                    help="after the run, write optimum.json, front.csv, archive.csv, run.json into this folder")
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:  # a usage error (2) or --help (0)
        return int(e.code or 0)
    try:
        cfg = load_config(args.config)
        command = "python -m optim.nsga " + " ".join(argv if argv is not None else sys.argv[1:])
        summary = run(cfg, resume=args.resume, command=command)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: resume with --resume", file=sys.stderr)
        return 130
    if args.results:
        from optim.results import write_results

        write_results(cfg.out, Path(args.results), command=command)
    return 0 if summary.generations >= 0 else 1


if __name__ == "__main__":
    sys.exit(main())
