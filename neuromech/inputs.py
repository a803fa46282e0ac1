"""Inputs of a run: a participant (shipped number or name, or a TOML file) and parameters (the
nominal set on a body, overridden by a JSON file ``{"name": value, ...}``).  Every bad input
raises ValueError naming what is wrong and what is allowed; :func:`simulate_from_cli` is the
start every simulating command line shares (parse, load, report a bad input, simulate).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from neuromech.params import nominal_params, validate

if TYPE_CHECKING:
    from neuromech.runner import SimResult

__all__ = ["NOMINAL", "RESULTS", "committed_walker", "load_body", "load_params", "load_participant", "params_file",
           "sim_inputs", "sim_parser", "simulate_from_cli"]

#: the committed results, ``results/<participant>/`` (a source checkout; an installed package ships none)
RESULTS = Path(__file__).resolve().parents[1] / "results"
#: a shipped participant's own walker, first file found in ``results/<participant>/``
WALKER_FILES = ("optimum.json", "walker.json")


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
        path = _existing_file(src, "a TOML file with a [participant] table")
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


def committed_walker(which: int | str | Path) -> Path | None:
    """The committed walker of a shipped participant (``1`` or ``"p01"``: ``results/p01/walker.json``;
    ``"WBDS01"``: ``results/WBDS01/optimum.json``), or None (a TOML file, ``"nominal"``, a
    participant without one, or no ``results/`` folder)."""
    from eom.participant import participant_file

    src = str(which).strip()
    if not src or src.lower() == NOMINAL or isinstance(which, Path) or src.endswith(".toml") or "/" in src:
        return None
    try:
        stem = participant_file(which).stem
    except (FileNotFoundError, OSError, ValueError):
        return None
    for name in WALKER_FILES:
        if (RESULTS / stem / name).is_file():
            return RESULTS / stem / name
    return None


def params_file(participant: int | str | Path, params: str | Path | None) -> Path | None:
    """The parameter file a command uses: ``params`` when given, else the participant's
    :func:`committed_walker` (None: the nominal values)."""
    return Path(params) if params is not None else committed_walker(participant)


def _reject_duplicates(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"parameter {k!r} is given twice")
        out[k] = v
    return out


def _existing_file(path: str | Path, expected: str) -> Path:
    """``path`` as a Path if it is a regular file, else a ValueError naming it (``expected``
    says what the file should be)."""
    p = Path(path)
    if not p.exists():
        raise ValueError(f"{path}: no such file")
    if not p.is_file():
        raise ValueError(f"{path}: is not a file ({expected} is expected)")
    return p


def read_param_json(path: str | Path) -> dict:
    """The JSON object of a parameter file (names to values, and the recorded body
    ``"_participant"``), read as :func:`load_params` and ``optim`` read it: duplicate names, a
    missing file, bad text or JSON and a non-object refused by a ValueError naming the file; NaN
    and Infinity read as floats so that the caller names their field."""
    path = _existing_file(path, "a JSON object of parameter names to values")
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
    return values


def load_params(path: str | Path | None, body=None, warn: bool = True) -> np.ndarray:
    """Parameters: nominal (with ``body`` segments: a body parameter vector or a participant of
    :func:`load_participant`), overridden by a JSON file ``{"name": value, ...}``; a missing
    file, a folder, invalid JSON, unknown or repeated names, values that are not numbers and
    out-of-bounds values raise ValueError naming them.

    The file may record the body it was fitted for (``"_participant"``, see
    :mod:`neuromech.paramfile`); when ``body`` is a participant (or None, the nominal body) and
    the file names another, one warning line naming both is printed on stderr (``warn``)."""
    from neuromech.paramfile import body_mismatch, split_meta
    from neuromech.params import with_values

    participant = body
    if body is not None and hasattr(body, "body_mass_kg"):  # a participant
        from eom.participant import body_params

        body = body_params(body)
    p = nominal_params(body)
    if path is not None:
        path = Path(path)
        values = read_param_json(path)
        try:
            values, meta = split_meta(values)
            p = with_values(p, values)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None
        if warn and (participant is None or hasattr(participant, "body_mass_kg")):
            line = body_mismatch(meta, participant, str(path))
            if line is not None:
                print(line, file=sys.stderr)
    return validate(p)


class _WithDefaults(argparse.HelpFormatter):
    """Every option's help ends with its default (``(default: 20.0)``) unless it has none."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "%(default)" in text or action.default in (None, False, argparse.SUPPRESS) or action.required:
            return text
        return text + " (default: %(default)s)"


class HelpFormatter(argparse.RawDescriptionHelpFormatter, _WithDefaults):
    """``--help``: the description as written, every option with its default."""


class WrappedHelpFormatter(_WithDefaults):
    """``--help``: the description re-wrapped, every option with its default."""


def plain_text(doc: str) -> str:
    """A docstring as plain text for ``--help``: RST roles (``:func:`x```) and literals
    (````x````) unwrapped, ``::`` blocks introduced by ``:``."""
    import re

    doc = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", doc)
    doc = re.sub(r"``([^`]+)``", r"\1", doc)
    doc = re.sub(r"\s*::\s*$", ":", doc, flags=re.M)
    return doc.strip()


PARTICIPANT_HELP = ("shipped participant number or name (1 = p01, Dorschky et al.'s P01; WBDS01 ...), "
                    "a TOML file with a [participant] table, or 'nominal' (the 80 kg body)")
PARAMS_HELP = ("JSON file {name: value} overriding the nominal parameters; default: the participant's "
               "committed walker (results/<participant>/optimum.json or walker.json), else the nominal values")


def sim_parser(prog: str, description: str | None, duration: float = 20.0,
               raw_description: bool = True) -> argparse.ArgumentParser:
    """An argument parser (:class:`neuromech.cli.Parser`: its errors are one-line usage errors)
    with the options :func:`sim_inputs` reads: ``--participant`` (default 1), ``--params``
    (default: the participant's :func:`committed_walker`) and ``--duration`` (s, default
    ``duration``); ``description`` is shown as :func:`plain_text`."""
    from neuromech.cli import Parser

    text = None if description is None else plain_text(description)
    cls = HelpFormatter if raw_description else WrappedHelpFormatter
    ap = Parser(prog=prog, description=text, formatter_class=cls)
    ap.add_argument("--participant", default="1", help=PARTICIPANT_HELP)
    ap.add_argument("--params", default=None, help=PARAMS_HELP)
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
        p = load_params(params_file(args.participant, args.params), load_body(args.participant))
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
