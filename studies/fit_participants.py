"""Fit the nine participants: a recipe, one scenario per participant, run by :func:`optim.fit.fit`.

Each participant's scenario (:func:`scenario`) is the published fit (``results/README.md``):

1. **start**: the shipped nominal walker (:data:`neuromech.params.TUNED`) scaled to the
   participant's mass and leg length by dimensional analysis (:func:`optim.walkers.scale_values`);
2. **walk**: CMA-ES on the walk search's cost (:func:`optim.cost.walk_search_cost`: the worse of
   initial speeds 1.25 and 1.4 m/s and of the default and the half step, 20 s; the speed band,
   COT, R and the mechanism and stance-shape penalties), stopped at cost 0.4 or 1,500 evaluations;
3. **nsga**: the paper's NSGA-II (:func:`optim.cost.paper_cost`: eq. 12, eq. 14, the speed band as
   a staged constraint, with the mechanism limit 0.2), population 100, its first generation the
   CMA walker and perturbations of it (SD 0.03), stopped by the paper's rule (10 generations
   without a new Pareto-optimal solution) or at 80 generations or 20 minutes;

then ``<results>/<participant>/`` is written (optimum, front, archive, run.json) by
:func:`optim.results.write_results`.  Every stage checkpoints; running the command again resumes
where it stopped::

    python -m studies.fit_participants --out runs/fit --results results            # all nine
    python -m studies.fit_participants --participants WBDS01,WBDS04
    python -m studies.fit_participants --participants p01 --stages walk   # Dorschky's participant 1

That is :func:`optim.scenario.default_scenario` with the published start, cost and budgets (the
default fit adds a 40-s trial and stops on time).  The committed results were found by this
recipe's predecessor, which ran the same stages with another CMA-ES implementation; pymoo's draws
other samples, so a rerun finds other walkers.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from optim.cost import walk_search_cost
from optim.scenario import Scenario, default_scenario
from optim.stopping import Budget
from studies.common import PARTICIPANTS


def scenario(name: str, workers: int = 2) -> Scenario:
    """The published fit of participant ``name`` (module docstring)."""
    fit = default_scenario(name, workers=workers)
    walk, nsga = fit.stages
    cost = walk_search_cost(speeds=(1.25, 1.4), robust_dt=2.5e-4, stride_s=None,
                            weights={"mechanism": 1.0, "shape": 1.0, "one_minus_r": 2.0, "cot": 0.1})
    walk = replace(walk, cost=cost, budget=Budget(stall_generations=None, generations=None, evaluations=1500,
                                                  target=0.4))
    nsga = replace(nsga, budget=Budget(stall_generations=10, generations=80, time_s=1200.0))
    return replace(fit, stages=(walk, nsga), start="nominal")


def main(argv: list[str] | None = None) -> int:
    from eom.participant import shipped_participants
    from optim.fit import fit
    from optim.results import write_results

    ap = argparse.ArgumentParser(prog="python -m studies.fit_participants", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--participants", default=",".join(PARTICIPANTS))
    ap.add_argument("--out", default="runs/fit", help="fit folders (checkpoints), one per participant")
    ap.add_argument("--results", default="results", help="where results/<participant>/ are written")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--stages", default="walk,nsga", help="the stages to run, in order (walk, nsga)")
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:  # a usage error (2) or --help (0)
        return int(e.code or 0)
    names = [n for n in args.participants.split(",") if n]
    unknown = sorted(set(names) - set(shipped_participants()))
    if unknown:
        print(f"{ap.prog}: error: --participants: unknown {unknown}; shipped: {shipped_participants()}",
              file=sys.stderr)
        return 2
    wanted = args.stages.split(",")
    for name in names:
        sc = scenario(name, args.workers)
        stages = tuple(s for s in sc.stages if s.name in wanted)
        if not stages:
            print(f"{ap.prog}: error: --stages: none of {wanted} is a stage; stages: {[s.name for s in sc.stages]}",
                  file=sys.stderr)
            return 2
        t0 = time.time()
        fit(replace(sc, stages=stages), Path(args.out) / name)
        if any(s.name == "nsga" for s in stages):
            write_results(Path(args.out) / name / "nsga", Path(args.results) / name)
        print(f"== {name}: done in {time.time() - t0:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
