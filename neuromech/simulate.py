"""Simulate one walk, summarise it and write timeseries.csv and summary.json into a folder.

    python -m neuromech.simulate --out DIR                         # participant 1 and its walker, 20 s
    python -m neuromech.simulate --participant WBDS01 --out DIR    # a shipped participant's own walker
    python -m neuromech.simulate --participant me.toml --params optimum.json --out DIR
    python -m neuromech.simulate --participant WBDS01 --reference my.csv --out DIR
    python -m neuromech.simulate --push 5,0.1,100 --push 9,0.1,-100 --out DIR   # pushes on the trunk
    python -m neuromech.simulate --ground steps.csv --slope 2 --out DIR          # a profile, uphill 2 deg
    python -m neuromech.simulate --participant WBDS01 --duration 3600 --summary-only --out DIR

Without --params a shipped participant walks with its committed walker
(results/<participant>/optimum.json or walker.json); a parameter file fitted for another body
gives a one-line warning.  --reference compares the joint angles (and torques and GRF when the
file has them) with your own per-cycle data (format: docs/reference-data.md).  --push, --ground
and --slope perturb the walk (neuromech/environment.py: a force on the trunk's centre of mass,
a piecewise-linear ground height under the heels and balls, tilted gravity for a slope).  A bad argument
or file gives exit status 2 and one line naming it, before any simulation; the folder is
replaced atomically (it holds one complete run or nothing new).

Long runs need bounded memory: timeseries.csv is written chunk by chunk as the walker runs
(--summary-only writes none), and only the latest 24 001 samples stay in memory (120 s at the
default 5-ms recording, 12 s at --record-every 1); the summary of a longer run covers those
samples and says so in its summary_window (distance_m, status and time walked: the whole run).
"""

from __future__ import annotations

import argparse
import sys

from neuromech.checks import CONFIG_LIMITS
from neuromech.cli import Parser, UsageError, input_file, integer, number, numbers, output_folder, run
from neuromech.inputs import PARAMS_HELP, PARTICIPANT_HELP, HelpFormatter, load_body, load_params, params_file
from neuromech.runner import (
    FALL_HIP_FRACTION,
    FALL_PITCH,
    MAX_DURATION,
    RUNAWAY_SPEED,
    STATUSES,
    SimResult,
    Status,
    Violation,
    check_initial_state,
    initial_state,
    simulate,
    start_state,
)
from neuromech.walker import SimConfig
from neuromech.writers import OUTPUT_FILES, simulate_to_folder, summary_text

# the runner's names stay importable from here for older code; new code imports neuromech.runner
__all__ = ["UsageError", "main",
           "FALL_HIP_FRACTION", "FALL_PITCH", "MAX_DURATION", "RUNAWAY_SPEED", "STATUSES", "SimResult", "Status",
           "Violation", "check_initial_state", "initial_state", "load_params", "simulate", "start_state"]


def _parser() -> argparse.ArgumentParser:
    ap = Parser(prog="python -m neuromech.simulate", description=__doc__, formatter_class=HelpFormatter)
    ap.add_argument("--participant", default="1", help=PARTICIPANT_HELP)
    ap.add_argument("--params", default=None, help=PARAMS_HELP)
    ap.add_argument("--duration", default="20", help=f"simulated time, s, in (0, {MAX_DURATION:g}]")
    ap.add_argument("--out", required=True, help="output folder (replaced atomically by the new run)")
    ap.add_argument("--reference", default=None,
                    help="your own reference data, a CSV of per-cycle mean (and SD) angles, optionally torques "
                         "and GRF (docs/reference-data.md); default: Winter 1991 and Dorschky 2019")
    ap.add_argument("--plot", action="store_true", help="also write run.png (angles, GRF, pitch)")
    ap.add_argument("--dt", default=str(SimConfig.dt),
                    help="integrator step, s, in [1e-05, 0.005]; the 20 ms and 5 ms delays must be multiples")
    ap.add_argument("--record-every", default=str(SimConfig.substeps), help="steps per recorded sample, 1-1000")
    ap.add_argument("--push", action="append", default=[], metavar="AT,DURATION,FX[,FY]",
                    help="a push on the trunk's centre of mass from AT s for DURATION s, FX N forward (and FY N "
                         "up); repeatable; within the run's duration")
    ap.add_argument("--ground", default=None, metavar="FILE",
                    help="ground profile, a CSV 'x_m,height_m' with strictly increasing x, piecewise linear, "
                         "flat beyond its ends, height 0 for x in [-1, 1] m")
    ap.add_argument("--slope", default="0", metavar="DEG", help="uniform slope, degrees, + uphill, in [-30, 30]")
    ap.add_argument("--summary-only", action="store_true",
                    help="write summary.json (and run.png) only, no timeseries.csv")
    return ap


def _perturbations(args, duration: float):
    """The --push, --ground and --slope arguments as Perturbations (None when none is given)."""
    from neuromech.environment import Perturbations, Push, read_ground_csv

    pushes = []
    for text in args.push:
        v = numbers("--push", text)
        if len(v) not in (3, 4):
            raise UsageError(f"--push: expected AT,DURATION,FX[,FY] (s, s, N, N), got {text!r}")
        try:
            pushes.append(Push(*v))
        except ValueError as e:
            raise UsageError(f"--push {text}: {e}") from None
    ground = None
    if args.ground is not None:
        try:
            ground = read_ground_csv(input_file("--ground", args.ground))
        except ValueError as e:
            raise UsageError(f"--ground: {e}") from None
    slope = number("--slope", args.slope, -30.0, 30.0, unit="degrees")
    if not pushes and ground is None and slope == 0.0:
        return None
    pert = Perturbations(tuple(pushes), ground, slope)
    try:
        pert.check(duration)
    except ValueError as e:
        raise UsageError(f"--push: {e}") from None
    return pert


def _check_inputs(args):
    """Everything the run needs, from the parsed arguments; UsageError names what is wrong."""
    duration = number("--duration", args.duration, 0.0, MAX_DURATION, True, "s")
    dt = number("--dt", args.dt, *CONFIG_LIMITS["dt"], unit="s")
    every = integer("--record-every", args.record_every, 1, 1000)
    if duration < dt:
        raise UsageError(f"--duration: {args.duration} s is shorter than one step (--dt {dt:g} s); "
                         f"allowed: a duration in [{dt:g}, {MAX_DURATION:g}] s")
    try:
        cfg = SimConfig(dt=dt, substeps=every)
    except ValueError as e:
        raise UsageError(f"--dt: {e}") from None
    out = output_folder("--out", args.out)
    try:
        part = load_body(args.participant)
    except ValueError as e:
        raise UsageError(f"--participant: {e}") from None
    try:
        p = load_params(params_file(args.participant, args.params), part)
    except ValueError as e:
        raise UsageError(f"--params: {e}") from None
    ref = None
    if args.reference is not None:
        from neuromech.reference_data import read_reference_csv

        try:
            ref = read_reference_csv(args.reference)
        except ValueError as e:
            raise UsageError(f"--reference: {e}") from None
    return p, cfg, part, duration, out, ref, _perturbations(args, duration)


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring); returns the exit status (2: usage error)."""
    ap = _parser()

    def body() -> int:
        args = ap.parse_args(argv)
        p, cfg, part, duration, out, ref, pert = _check_inputs(args)
        summary = simulate_to_folder(p, duration, cfg, out, part, plot=args.plot, reference=ref,
                                     summary_only=args.summary_only, perturbations=pert)
        print(summary_text(summary))
        files = [f for f in OUTPUT_FILES if (out / f).is_file()]
        print(f"wrote {', '.join(files)} in {out} (summary.json: every measure)")
        return 0

    return run(ap.prog, body)


if __name__ == "__main__":
    sys.exit(main())
