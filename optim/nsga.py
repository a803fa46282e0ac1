"""The paper's NSGA-II search from a run configuration, persistent and resumable.

    python -m optim.nsga --config run.toml [--resume] [--results DIR] [--scheduler tcp://HOST:PORT]

The configuration (:mod:`optim.config`) describes one NSGA-II stage (:class:`optim.algorithms.Stage`)
on the paper's problem (:func:`optim.cost.paper_cost`: eq. 12, eq. 14, the staged speed-band
constraint, optionally the mechanism limit), run by :func:`optim.search.run_stage`: every
evaluation stored as it arrives, a JSON checkpoint per generation, ``--resume`` replaying the run
from its store and going on (the run ends where the uninterrupted one ends, bit for bit, on every
backend), one progress line per generation and a final summary.

Start: pymoo's random initial population (the paper's), or seeded: the ``start`` parameter
files, the rest of the first generation uniform random or (``start_sigma`` > 0) perturbations of
them.  Stop (the first rule met, :mod:`optim.stopping`): the paper's rule, no new Pareto-optimal
solution for ``budget.stall_generations`` generations, or the generation, evaluation or
wall-time budget.  The progress line's "in band" counts the feasible walkers.
"""

from __future__ import annotations

import sys
from dataclasses import replace

from optim.algorithms import Stage
from optim.config import ConfigError, RunConfig, load_config, scheduler_address
from optim.cost import paper_cost
from optim.problem import ProblemSpec, read_param_file
from optim.search import BackendConfig, SearchError, StageSummary, run_stage
from optim.stopping import Budget


def spec_of(cfg: RunConfig) -> ProblemSpec:
    """The problem of a run configuration."""
    fixed = tuple(sorted(read_param_file(cfg.params).items())) if cfg.params else ()
    cost = paper_cost(duration=cfg.duration, dt=cfg.dt, mechanism_max=cfg.mechanism_max,
                      shape_weight=cfg.shape_weight)
    return ProblemSpec(participant=cfg.participant, fixed=fixed, cost=cost, eval_delay_s=cfg.eval_delay_s)


def stage_of(cfg: RunConfig) -> Stage:
    """The NSGA-II stage of a run configuration."""
    b = cfg.budget
    return Stage(name="nsga2", algorithm="nsga2", cost=spec_of(cfg).cost, seed=cfg.seed, pop_size=cfg.pop_size,
                 start_sigma=cfg.start_sigma,
                 budget=Budget(stall_generations=b.stall_generations, generations=b.generations,
                               evaluations=b.evaluations, time_s=b.time_s))


def backends_of(cfg: RunConfig) -> BackendConfig:
    return BackendConfig(backend=cfg.backend, workers=cfg.workers, scheduler=cfg.scheduler, timeout_s=cfg.timeout_s,
                         retries=cfg.retries)


def run(cfg: RunConfig, resume: bool = False, out=None, command: str | None = None) -> StageSummary:
    """Run (or resume) the search of ``cfg``; ConfigError for a run that cannot start or resume."""
    starts = [read_param_file(f) for f in cfg.start]
    try:
        return run_stage(stage_of(cfg), spec_of(cfg), cfg.out, backends_of(cfg), starts=starts, resume=resume,
                         out=out, command=command)
    except SearchError as exc:
        raise ConfigError(str(exc)) from None


def check_files(cfg: RunConfig) -> None:
    """Every parameter file the run reads (``params``, ``start``), read and checked now;
    ConfigError naming the bad one (a NaN, an unknown name, not JSON)."""
    from neuromech.params import validate, with_values
    from optim.problem import base_params

    for f in (cfg.params, *cfg.start):
        if f is None:
            continue
        try:
            validate(with_values(base_params(cfg.participant), read_param_file(f)))
        except ValueError as exc:
            raise ConfigError(f"{'params' if f == cfg.params else 'start'}: {exc}") from None


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring): the configuration, its files and ``--results``
    checked before any work (exit 2 and one line otherwise)."""
    from neuromech.cli import Parser, UsageError, input_file, output_folder
    from neuromech.cli import run as run_command
    from optim.store import StoreError

    ap = Parser(prog="python -m optim.nsga", description=__doc__)
    ap.add_argument("--config", required=True, help="run configuration TOML (see optim/config.py)")
    ap.add_argument("--resume", action="store_true", help="continue the run stored in the configuration's out folder")
    ap.add_argument("--results", default=None,
                    help="after the run, write optimum.json, front.csv, archive.csv, run.json into this folder")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="evaluate on the Dask scheduler at ADDRESS (tcp://host:port, as 'dask scheduler' prints it): "
                    "backend 'dask', overriding the configuration's backend and scheduler")

    def body() -> int:
        args = ap.parse_args(argv)
        input_file("--config", args.config, "configuration TOML file")
        results = None if args.results is None else output_folder("--results", args.results)
        if args.scheduler is not None:
            try:
                scheduler = scheduler_address(args.scheduler, "--scheduler")
            except ConfigError as exc:
                raise UsageError(str(exc)) from None
        try:
            cfg = load_config(args.config)
            check_files(cfg)
            if args.scheduler is not None:
                cfg = replace(cfg, backend="dask", scheduler=scheduler)
        except ConfigError as exc:
            raise UsageError(f"--config: {exc}") from None
        if cfg.backend == "dask":  # a scheduler must answer before the run folder is touched
            from optim.backends import require_scheduler

            require_scheduler(cfg.scheduler, "--scheduler" if args.scheduler else "--config")
        command = "python -m optim.nsga " + " ".join(argv if argv is not None else sys.argv[1:])
        try:
            run(cfg, resume=args.resume, command=command)
        except (ConfigError, StoreError) as exc:
            raise UsageError(str(exc)) from None
        except KeyboardInterrupt:
            print("interrupted: resume with --resume", file=sys.stderr)
            return 130
        if results is not None:
            from optim.results import write_results

            try:
                write_results(cfg.out, results, command=command)
            except StoreError as exc:
                raise UsageError(f"--results: {exc}") from None
        return 0

    return run_command(ap.prog, body)


if __name__ == "__main__":
    sys.exit(main())
