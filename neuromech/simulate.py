"""Simulate one walk, summarise it and write timeseries.csv and summary.json into a folder.

    python -m neuromech.simulate --out DIR                         # participant 1 and its walker, 20 s
    python -m neuromech.simulate --participant WBDS01 --out DIR    # a shipped participant's own walker
    python -m neuromech.simulate --participant me.toml --params optimum.json --out DIR
    python -m neuromech.simulate --participant WBDS01 --reference my.csv --out DIR

Without --params a shipped participant walks with its committed walker
(results/<participant>/optimum.json or walker.json); a parameter file fitted for another body
gives a one-line warning.  --reference compares the joint angles (and torques and GRF when the
file has them) with your own per-cycle data (format: docs/reference-data.md).  A bad argument
or file gives exit status 2 and one line naming it, before any simulation; the folder is
replaced atomically (it holds one complete run or nothing new).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from neuromech.checks import CONFIG_LIMITS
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
from neuromech.writers import write_outputs

# the runner's names stay importable from here for older code; new code imports neuromech.runner
__all__ = ["UsageError", "main",
           "FALL_HIP_FRACTION", "FALL_PITCH", "MAX_DURATION", "RUNAWAY_SPEED", "STATUSES", "SimResult", "Status",
           "Violation", "check_initial_state", "initial_state", "load_params", "simulate", "start_state"]


class UsageError(Exception):
    """A bad command-line argument or input file (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line naming the argument and what is allowed, no usage block
        import re

        m = re.search(r"argument (--[\w-]+)", message)
        for a in self._actions if m else ():
            if m.group(1) in a.option_strings and a.help:
                message += f" ({m.group(1)}: {a.help}; write {m.group(1)}=VALUE for a value starting with '-')"
        raise UsageError(message)


def _parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="python -m neuromech.simulate", description=__doc__, formatter_class=HelpFormatter)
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
    return ap


def _cli_number(flag: str, text: str, lo: float, hi: float, lo_open: bool, unit: str) -> float:
    allowed = f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}] {unit}".rstrip()
    try:
        v = float(text)
    except ValueError:
        raise UsageError(f"{flag}: expected {allowed}, got {text!r}") from None
    if not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo):
        raise UsageError(f"{flag}: expected {allowed}, got {text!r}")
    return v


def _check_out(text: str) -> Path:
    """The output folder: may exist (as a folder) or be creatable."""
    if not text.strip():
        raise UsageError("--out: expected a folder path, got ''")
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {text!r} exists and is not a folder")
    a = out.absolute().parent
    while not a.exists():
        a = a.parent
    if not a.is_dir():
        raise UsageError(f"--out: cannot create {text!r}: {str(a)!r} is not a folder")
    if not os.access(a, os.W_OK | os.X_OK) or (out.is_dir() and not os.access(out, os.W_OK | os.X_OK)):
        raise UsageError(f"--out: cannot write {text!r}: permission denied")
    return out


def _check_inputs(args):
    """Everything the run needs, from the parsed arguments; UsageError names what is wrong."""
    duration = _cli_number("--duration", args.duration, 0.0, MAX_DURATION, True, "s")
    dt = _cli_number("--dt", args.dt, *CONFIG_LIMITS["dt"], False, "s")
    try:
        every = int(args.record_every)
    except ValueError:
        every = None
    if every is None or not 1 <= every <= 1000:
        raise UsageError(f"--record-every: expected an integer in [1, 1000], got {args.record_every!r}")
    try:
        cfg = SimConfig(dt=dt, substeps=every)
    except ValueError as e:
        raise UsageError(f"--dt: {e}") from None
    out = _check_out(args.out)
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
    return p, cfg, part, duration, out, ref


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring); returns the exit status (2: usage error)."""
    ap = _parser()
    try:
        args = ap.parse_args(argv)
        p, cfg, part, duration, out, ref = _check_inputs(args)
    except UsageError as e:
        msg = " ".join(str(e).split())
        print(f"{ap.prog}: error: {msg}", file=sys.stderr)
        return 2
    except SystemExit as e:  # --help
        return int(e.code or 0)
    res = simulate(p, duration, cfg)
    summary = write_outputs(res, out, part, plot=args.plot, reference=ref)
    print(json.dumps(summary, indent=1, allow_nan=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
