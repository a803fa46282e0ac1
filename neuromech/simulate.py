"""The command line of a run: simulate, summarise, write the files, print the summary.

::

    python -m neuromech.simulate --participant 1 --params FILE --duration 20 --out DIR
    python -m neuromech.simulate --participant nominal --duration 20 --out DIR   # the shipped walker
    neuromech-simulate --participant 1 --params FILE --duration 20 --out DIR

Every bad argument or file gives exit status 2 and one line naming it, before any
simulation; outputs are written atomically (a folder holds one complete run or nothing new).
:func:`main` returns the exit status.

This module is the top of the package's imports (it imports the runner, the metrics and the
writers; nothing imports it).  The runner's names (``simulate``, ``SimResult``,
``initial_state``, ...) are re-exported here for code written against the former
``neuromech.simulate``; new code imports them from :mod:`neuromech.runner` (or ``neuromech``).
"""

from __future__ import annotations

import argparse
import json
import sys

from neuromech.checks import CONFIG_LIMITS
from neuromech.cli import Parser, UsageError, integer, number, output_folder, run
from neuromech.inputs import load_body, load_params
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
from neuromech.writers import write_outputs

__all__ = ["UsageError", "main",
           # re-exported for code written against the former neuromech.simulate
           "FALL_HIP_FRACTION", "FALL_PITCH", "MAX_DURATION", "RUNAWAY_SPEED", "STATUSES", "SimResult", "Status",
           "Violation", "check_initial_state", "initial_state", "load_params", "simulate", "start_state"]


def _parser() -> argparse.ArgumentParser:
    ap = Parser(prog="python -m neuromech.simulate", description=__doc__)
    ap.add_argument("--participant", default="1",
                    help="shipped participant number or name (1, WBDS01), a TOML file (*.toml), "
                         "or 'nominal' (the 80 kg body the shipped walker was found for)")
    ap.add_argument("--params", default=None, help="JSON {name: value} overriding the nominal parameters")
    ap.add_argument("--duration", default="20", help=f"simulated time, s, in (0, {MAX_DURATION:g}]")
    ap.add_argument("--out", required=True, help="output folder (replaced atomically by the new run)")
    ap.add_argument("--plot", action="store_true", help="also write run.png (angles, GRF, pitch)")
    ap.add_argument("--dt", default=str(SimConfig.dt),
                    help="integrator step, s, in [1e-05, 0.005]; the 20 ms and 5 ms delays must be multiples")
    ap.add_argument("--record-every", default=str(SimConfig.substeps), help="steps per recorded sample, 1-1000")
    return ap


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
        p = load_params(args.params, part)
    except ValueError as e:
        raise UsageError(f"--params: {e}") from None
    return p, cfg, part, duration, out


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring); returns the exit status (2: usage error)."""
    ap = _parser()

    def body() -> int:
        args = ap.parse_args(argv)
        p, cfg, part, duration, out = _check_inputs(args)
        res = simulate(p, duration, cfg)
        summary = write_outputs(res, out, part, plot=args.plot)
        print(json.dumps(summary, indent=1, allow_nan=False))
        return 0

    return run(ap.prog, body)


if __name__ == "__main__":
    sys.exit(main())
