"""Inputs of a run: a participant (shipped number or name, or a TOML file) and parameters (the
nominal set on a body, overridden by a JSON file ``{"name": value, ...}``).  Every bad input
raises ValueError naming what is wrong and what is allowed; :func:`simulate_from_cli` is the
start every simulating command line shares (parse, load, report a bad input, simulate).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from neuromech.params import nominal_params, validate

if TYPE_CHECKING:
    from neuromech.runner import SimResult

__all__ = ["NOMINAL", "load_body", "load_params", "load_participant", "sim_inputs", "sim_parser", "simulate_from_cli"]


def load_participant(which: int | str | Path):
    """A participant (:class:`eom.participant.Participant`): a shipped number or name (``1``,
    ``"WBDS01"``) or a TOML file with a ``[participant]`` table; its body parameters are
    ``eom.participant.body_params(participant)``."""
    from eom.participant import load_participant as _load
    from eom.participant import participant_file

    src = str(which)
    if not src.strip():
        raise ValueError("expected a shipped participant number or name (1, WBDS01) or a TOML file, got ''")
    if isinstance(which, Path) or src.endswith(".toml") or "/" in src or Path(src).is_file():
        path = Path(src)
        if not path.exists():
            raise ValueError(f"{src}: no such file")
        if not path.is_file():
            raise ValueError(f"{src}: is not a file (a TOML file with a [participant] table is expected)")
    else:
        try:
            path = participant_file(which)
        except (FileNotFoundError, OSError) as e:
            raise ValueError(str(e)) from None
    try:
        return _load(path)
    except (ValueError, OSError) as e:
        msg = str(e)
        raise ValueError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None


#: the ``--participant`` value for the nominal body (Geyer & Herr's 80 kg model, ``eom/params.py``)
NOMINAL = "nominal"


def load_body(which: int | str | Path):
    """:func:`load_participant`, or None for ``"nominal"`` (the nominal 80 kg body, whose
    parameters ``nominal_params()`` are): what ``--participant`` names."""
    return None if str(which).strip().lower() == NOMINAL else load_participant(which)


def _reject_duplicates(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"parameter {k!r} is given twice")
        out[k] = v
    return out


def load_params(path: str | Path | None, body=None) -> np.ndarray:
    """Parameters: nominal (with ``body`` segments: a body parameter vector or a participant of
    :func:`load_participant`), overridden by a JSON file ``{"name": value, ...}``; a missing
    file, a folder, invalid JSON, unknown or repeated names, values that are not numbers and
    out-of-bounds values raise ValueError naming them."""
    from neuromech.params import with_values

    if body is not None and hasattr(body, "body_mass_kg"):  # a participant
        from eom.participant import body_params

        body = body_params(body)
    p = nominal_params(body)
    if path is not None:
        path = Path(path)
        if not path.exists():
            raise ValueError(f"{path}: no such file")
        if not path.is_file():
            raise ValueError(f"{path}: is not a file (a JSON object of parameter names to values is expected)")
        try:
            # NaN and Infinity are read as floats so that with_values names their field
            values = json.loads(path.read_text(encoding="utf-8"), object_pairs_hook=_reject_duplicates,
                                parse_constant=float)
        except UnicodeDecodeError as e:
            raise ValueError(f"{path}: not UTF-8 text ({e.reason})") from None
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}: invalid JSON: {e.msg} at line {e.lineno} column {e.colno}") from None
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None
        except RecursionError:
            raise ValueError(f"{path}: invalid JSON: nested too deeply") from None
        except OSError as e:
            raise ValueError(f"{path}: cannot read: {e.strerror}") from None
        if not isinstance(values, dict):
            raise ValueError(f"{path}: expected a JSON object of parameter names to values, "
                             f"got {type(values).__name__}")
        try:
            p = with_values(p, values)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None
    return validate(p)


def sim_parser(prog: str, description: str | None, duration: float = 20.0,
               raw_description: bool = True) -> argparse.ArgumentParser:
    """An argument parser (:class:`neuromech.cli.Parser`: its errors are one-line usage errors)
    with the options :func:`sim_inputs` reads: ``--participant`` (default 1), ``--params`` and
    ``--duration`` (s, default ``duration``)."""
    from neuromech.cli import Parser

    kw = {} if raw_description else {"formatter_class": argparse.HelpFormatter}
    ap = Parser(prog=prog, description=description, **kw)
    ap.add_argument("--participant", default="1",
                    help="shipped participant number/name, a TOML file, or 'nominal' (the 80 kg body)")
    ap.add_argument("--params", default=None, help="JSON {name: value} overriding the nominal parameters")
    ap.add_argument("--duration", type=float, default=duration, help="simulated time, s")
    return ap


def sim_inputs(args: argparse.Namespace) -> np.ndarray:
    """The parameter vector of ``--participant`` and ``--params``, with ``--duration`` checked
    (finite, at least one integration step, at most the runner's limit); a
    :class:`neuromech.cli.UsageError` naming the argument otherwise."""
    from neuromech.cli import UsageError
    from neuromech.runner import MAX_DURATION
    from neuromech.walker import SimConfig

    try:
        p = load_params(args.params, load_body(args.participant))
    except ValueError as e:
        raise UsageError(str(e)) from None
    d = args.duration
    if not (math.isfinite(d) and SimConfig.dt <= d <= MAX_DURATION):
        raise UsageError(f"--duration {d}: must be a finite number of seconds in [{SimConfig.dt:g}, "
                         f"{MAX_DURATION:g}] (at least one step)")
    return p


def simulate_from_cli(ap: argparse.ArgumentParser, argv: Sequence[str] | None,
                      check: Callable[[argparse.Namespace], None] | None = None,
                      ) -> tuple[argparse.Namespace, SimResult] | int:
    """Parse ``argv`` with ``ap`` (which defines ``--participant``, ``--params`` and
    ``--duration``, as :func:`sim_parser` makes it), load the parameters (:func:`sim_inputs`),
    run ``check(args)`` (raising ValueError or UsageError on a bad argument), then simulate
    ``--duration`` s.

    Returns ``(args, result)``, or the exit status: 0 after ``--help``, 2 on a usage error,
    printed on stderr as one line ``<prog>: error: <message>``.  Errors of the simulation itself
    propagate.
    """
    from neuromech.cli import UsageError, run

    got: list = []

    def body() -> int:
        args = ap.parse_args(argv)
        p = sim_inputs(args)
        if check is not None:
            try:
                check(args)
            except ValueError as e:
                raise UsageError(str(e)) from None
        got.append((args, p))
        return 0

    status = run(ap.prog, body)
    if not got:
        return status
    from neuromech.runner import simulate

    args, p = got[0]
    return args, simulate(p, args.duration)
