"""Fit the nine participants: the strategy that finds walking, then the paper's NSGA-II.

The paper's random initial population finds no 20-s walk in any budget we could afford (see the
README, "Optimisation"), so each participant is fitted in three resumable stages:

1. **scale**: the shipped nominal walker (``neuromech/params.py``), found on the 80 kg nominal
   body by ``studies/walk_search.py``, scaled to the participant's mass and leg length by
   dimensional analysis (:func:`studies.walk_search.scale_values`);
2. **cma**: a CMA-ES stage from it on the participant's body (``studies/walk_search.py``: the
   worse of two initial speeds and of the default and a half step, 20 s; the speed band, COT,
   R and the mechanism and stance-shape penalties of :mod:`neuromech.mechanisms` in the cost),
   stopped once the cost reaches ``--target``;
3. **nsga**: the paper's NSGA-II (``optim/nsga.py``, population 100, eq. 12 and eq. 14, the
   speed band as a staged constraint, stop after 10 generations without a new Pareto-optimal
   solution or at the budget), its first generation the CMA walker and perturbations of it
   (``start_sigma``); then ``results/<participant>/`` is written (optimum, front, archive,
   run.json) by :func:`optim.results.write_results`.

Every stage checkpoints; running the command again resumes where it stopped::

    python -m studies.fit_participants --out runs/fit --results results            # all nine
    python -m studies.fit_participants --participants WBDS01,WBDS04 --nsga-generations 20
    python -m studies.fit_participants --participants p01 --only cma   # Dorschky's participant 1
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from neuromech.params import OPTIMISED, PARAM_NAMES, nominal_params

PARTICIPANTS = ("WBDS01", "WBDS04", "WBDS05", "WBDS06", "WBDS11", "WBDS18", "WBDS19", "WBDS20", "WBDS22")


def nominal_walker() -> dict[str, float]:
    """The shipped nominal values of the 28 optimisation parameters."""
    p = nominal_params()
    return {n: float(p[PARAM_NAMES.index(n)]) for n in OPTIMISED}


def stage_cma(name: str, folder: Path, args) -> Path:
    from studies import walk_search

    seed = folder / "seed_scaled.json"
    if not seed.exists():
        seed.write_text(json.dumps(walk_search.scale_values(nominal_walker(), "nominal", name), indent=1))
    cma_dir = folder / "cma"
    best = cma_dir / "best.json"
    done = cma_dir / "done"
    if not done.exists():
        argv = ["--out", str(cma_dir), "--bodies", name, "--duration", str(args.duration), "--start", str(seed),
                "--sigma", str(args.cma_sigma), "--popsize", str(args.cma_popsize), "--evals", str(args.cma_evals),
                "--target", str(args.target), "--robust-speeds", "1.25,1.4", "--workers", str(args.workers),
                "--robust-dt", str(args.robust_dt), "--mech-weight", str(args.mech_weight),
                "--shape-weight", str(args.shape_weight), "--r-weight", str(args.r_weight),
                "--stride-range", args.stride_range]
        if (cma_dir / "checkpoint.pkl").exists():
            argv.append("--resume")
        walk_search.main(argv)
        done.write_text(time.strftime("%Y-%m-%dT%H:%M:%S"))
    values = json.loads(best.read_text())["values"]
    start = folder / "cma_walker.json"
    start.write_text(json.dumps(values, indent=1))
    return start


def stage_nsga(name: str, folder: Path, start: Path, args) -> None:
    from optim.config import load_config
    from optim.nsga import run
    from optim.results import write_results

    run_dir = folder / "nsga"
    cfg_path = folder / "nsga.toml"
    cfg_path.write_text("\n".join([
        f'participant = "{name}"', f'out = "{run_dir.resolve()}"', f"seed = {args.seed}",
        f"duration = {args.duration}", f"pop_size = {args.pop_size}", 'backend = "processes"',
        f"workers = {args.workers}", f'start = ["{start.resolve()}"]', f"start_sigma = {args.start_sigma}",
        *([f"mechanism_max = {args.mechanism_max}", f"shape_weight = {args.shape_weight}"]
          if args.mechanism_max >= 0 else []),
        "", "[budget]", "stall_generations = 10", f"generations = {args.nsga_generations}",
        f"time_s = {args.nsga_time}", ""]))
    cfg = load_config(cfg_path)
    resume = (run_dir / "store.sqlite").exists()
    command = f"python -m optim.nsga --config {cfg_path}" + (" --resume" if resume else "")
    run(cfg, resume=resume, command=command)
    write_results(run_dir, Path(args.results) / name, command=command)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.fit_participants", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--participants", default=",".join(PARTICIPANTS))
    ap.add_argument("--out", default="runs/fit", help="run folders (checkpoints)")
    ap.add_argument("--results", default="results", help="where results/<participant>/ are written")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--target", type=float, default=0.3, help="CMA stage: stop at this cost (a walker in "
                    "the band from both starts and at the smaller step costs 0.1 COT + 0.5 (1 - R), ~0.15)")
    ap.add_argument("--robust-dt", type=float, default=2.5e-4,
                    help="CMA stage: a walker must also walk at this step (s; 0: no check)")
    ap.add_argument("--mech-weight", type=float, default=1.0,
                    help="CMA stage: weight of neuromech.mechanisms.mechanism_penalty in the cost")
    ap.add_argument("--shape-weight", type=float, default=1.0,
                    help="CMA stage cost and NSGA-II constraint: weight of neuromech.mechanisms.shape_penalty")
    ap.add_argument("--r-weight", type=float, default=2.0, help="CMA stage: weight of 1 - R in the cost")
    ap.add_argument("--stride-range", default="none",
                    help="CMA stage: the shape penalty's stride range (s) 'lo,hi', or 'none' (default: no stride term)")
    ap.add_argument("--mechanism-max", type=float, default=0.2,
                    help="NSGA-II: a band walk with mechanism + shape_weight x shape penalty above this "
                    "violates the constraint (negative: no mechanism constraint, the paper's problem)")
    ap.add_argument("--cma-sigma", type=float, default=0.04)
    ap.add_argument("--cma-popsize", type=int, default=16)
    ap.add_argument("--cma-evals", type=int, default=3000)
    ap.add_argument("--pop-size", type=int, default=100)
    ap.add_argument("--start-sigma", type=float, default=0.03)
    ap.add_argument("--nsga-generations", type=int, default=30)
    ap.add_argument("--nsga-time", type=float, default=1800.0, help="NSGA-II budget per participant (s)")
    ap.add_argument("--only", choices=("cma", "nsga", "all"), default="all")
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:  # a usage error (2) or --help (0)
        return int(e.code or 0)
    names = [n for n in args.participants.split(",") if n]
    unknown = sorted(set(names) - set(PARTICIPANTS) - {"p01"})
    if unknown:
        ap.error(f"--participants: unknown {unknown}; allowed: {list(PARTICIPANTS)} and p01 (CMA stage only)")
    for name in names:
        folder = Path(args.out) / name
        folder.mkdir(parents=True, exist_ok=True)
        t0 = time.time()
        print(f"== {name}: CMA stage", flush=True)
        start = stage_cma(name, folder, args)
        if args.only in ("nsga", "all") and name in PARTICIPANTS:
            print(f"== {name}: NSGA-II stage from {start}", flush=True)
            stage_nsga(name, folder, start, args)
        print(f"== {name}: done in {time.time() - t0:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
