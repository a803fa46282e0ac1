"""The one argument-checking path of every command (``python -m ...`` and the console scripts).

A command builds its parser with :class:`Parser`, checks every argument and file with the
helpers below (each raises :class:`UsageError` naming the argument and what is allowed) before
any work, and runs inside :func:`run`, which turns a :class:`UsageError` into exit status 2 and
one line ``<prog>: error: <message>`` on stderr, and a closed stdout (``| head -1``) into a
quiet exit.  The helpers create nothing: a refused input leaves no file or folder behind.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

__all__ = ["Parser", "UsageError", "choices", "existing_folder", "input_file", "integer", "name_stem",
           "json_file", "number", "numbers", "output_file", "output_folder", "run", "text_file"]

#: longest path and path component accepted for an output (most file systems: 4096 and 255 bytes)
PATH_MAX, NAME_MAX = 4096, 255
#: a file name stem: letters, digits, ``_``, ``-``, ``.`` (no separator, not ``.`` or ``..``)
_STEM = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


class UsageError(Exception):
    """A bad command-line argument or input file (exit status 2); the message names it."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are :class:`UsageError` (one line naming the argument and,
    from its help, what is allowed) instead of argparse's usage block and ``SystemExit(2)``."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # noqa: D102 -- argparse's hook
        m = re.search(r"argument (--[\w-]+)", message)
        for a in self._actions if m else ():
            if m.group(1) in a.option_strings and a.help:
                message += f" ({m.group(1)}: {a.help}; write {m.group(1)}=VALUE for a value starting with '-')"
        raise UsageError(message)


def run(prog: str, body: Callable[[], int | None]) -> int:
    """``body()``'s exit status (None: 0); 2 and one line ``<prog>: error: ...`` for a
    :class:`UsageError`; ``--help``'s status; a closed stdout ends the command quietly (0)."""
    try:
        return int(body() or 0)
    except UsageError as e:
        msg = " ".join(str(e).split())
        print(f"{prog}: error: {msg}", file=sys.stderr)
        return 2
    except SystemExit as e:  # --help, --version
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    except BrokenPipeError:  # the reader went away (| head -1): no traceback
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):  # no real file descriptor behind stdout
            pass
        return 0


# ----------------------------------------------------------------------------- values


def number(flag: str, text: object, lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False,
           unit: str = "") -> float:
    """``text`` as a finite float in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""
    allowed = ("a finite number" if lo == -math.inf and hi == math.inf else
               f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}]") + (f" {unit}" if unit else "")
    try:
        v = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise UsageError(f"{flag}: expected {allowed}, got {text!r}") from None
    if not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo):
        raise UsageError(f"{flag}: expected {allowed}, got {text!r}")
    return v


def integer(flag: str, text: object, lo: int, hi: int) -> int:
    """``text`` as an integer in ``[lo, hi]``."""
    try:
        v = int(str(text).strip())
    except ValueError:
        v = None
    if v is None or not lo <= v <= hi:
        raise UsageError(f"{flag}: expected an integer in [{lo}, {hi}], got {text!r}")
    return v


def numbers(flag: str, text: str, lo: float = -math.inf, hi: float = math.inf, count: int | None = None
            ) -> list[float]:
    """A comma-separated list of numbers in ``[lo, hi]`` (``count`` of them when given)."""
    parts = [s.strip() for s in str(text).split(",")]
    if not parts or any(not s for s in parts) or (count is not None and len(parts) != count):
        n = "" if count is None else f"{count} "
        raise UsageError(f"{flag}: expected {n}comma-separated numbers, got {text!r}")
    return [number(flag, s, lo, hi) for s in parts]


def choices(flag: str, text: str, allowed: Iterable[str]) -> list[str]:
    """A non-empty comma-separated list of names, each one of ``allowed``."""
    allowed = list(allowed)
    names = [s.strip() for s in str(text).split(",") if s.strip()]
    bad = [n for n in names if n not in allowed]
    if bad or not names:
        raise UsageError(f"{flag}: unknown {bad or repr(text)}; allowed: {', '.join(allowed)}")
    return names


def name_stem(flag: str, text: str, identifier: bool = False) -> str:
    """A file name stem confined to its folder: letters, digits, ``_ - .``, no path separator,
    not ``.``/``..``; with ``identifier`` a C identifier (letters, digits, ``_``)."""
    pattern = re.compile(r"[A-Za-z_][A-Za-z0-9_]*") if identifier else _STEM
    if not pattern.fullmatch(text or "") or len(text) > 200:
        what = ("a C identifier (letters, digits, '_', not starting with a digit)" if identifier else
                "a file name stem (letters, digits, '_', '-', '.'; no '/' or '..')")
        raise UsageError(f"{flag}: expected {what} of at most 200 characters, got {text!r}")
    return text


# ----------------------------------------------------------------------------- paths


def _path_length(flag: str, text: str) -> Path:
    if not text or not text.strip() or "\0" in text:
        raise UsageError(f"{flag}: expected a path, got {text!r}")
    if len(os.fsencode(text)) > PATH_MAX or any(len(os.fsencode(c)) > NAME_MAX for c in Path(text).parts):
        raise UsageError(f"{flag}: path too long (at most {PATH_MAX} bytes, {NAME_MAX} per name), "
                         f"got {len(text)} characters")
    return Path(text)


def _creatable(flag: str, out: Path, what: str) -> None:
    a = out.absolute().parent
    while not a.exists():
        a = a.parent
    if not a.is_dir():
        raise UsageError(f"{flag}: cannot create {str(out)!r}: {str(a)!r} is not a folder")
    if not os.access(a, os.W_OK | os.X_OK):
        raise UsageError(f"{flag}: cannot write {what} {str(out)!r}: permission denied")


def output_folder(flag: str, text: str) -> Path:
    """An output folder: an existing writable folder, or one that can be created (nothing is)."""
    out = _path_length(flag, text)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{flag}: {text!r} exists and is not a folder (a folder is expected)")
    if out.is_dir() and not os.access(out, os.W_OK | os.X_OK):
        raise UsageError(f"{flag}: cannot write into {text!r}: permission denied")
    _creatable(flag, out, "folder")
    return out


def output_file(flag: str, text: str, suffixes: Iterable[str]) -> Path:
    """An output file with one of ``suffixes`` (``.gif``): not a folder, in a creatable folder."""
    out = _path_length(flag, text)
    suffixes = tuple(suffixes)
    if out.suffix.lower() not in suffixes:
        raise UsageError(f"{flag}: expected a file ending in {' or '.join(suffixes)}, got {text!r}")
    if out.is_dir():
        raise UsageError(f"{flag}: {text!r} is a folder (a file is expected)")
    if out.exists() and not os.access(out, os.W_OK):
        raise UsageError(f"{flag}: cannot write {text!r}: permission denied")
    _creatable(flag, out, "file")
    return out


def input_file(flag: str, text: str, what: str = "file") -> Path:
    """An existing readable regular file."""
    p = _path_length(flag, text)
    if not p.exists():
        raise UsageError(f"{flag}: {text!r}: no such {what}")
    if not p.is_file():
        raise UsageError(f"{flag}: {text!r} is not a file (a {what} is expected)")
    if not os.access(p, os.R_OK):
        raise UsageError(f"{flag}: cannot read {text!r}: permission denied")
    return p


def existing_folder(flag: str, text: str, what: str = "folder") -> Path:
    """An existing readable folder."""
    p = _path_length(flag, text)
    if not p.is_dir():
        raise UsageError(f"{flag}: {text!r}: no such {what}" if not p.exists() else
                         f"{flag}: {text!r} is not a folder (a {what} is expected)")
    return p


def text_file(flag: str, path: Path, limit: int = 50_000_000) -> str:
    """The UTF-8 text of ``path`` (checked with :func:`input_file`), at most ``limit`` bytes."""
    if path.stat().st_size > limit:
        raise UsageError(f"{flag}: {str(path)!r} is larger than {limit} bytes")
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise UsageError(f"{flag}: {str(path)!r} is not UTF-8 text ({e.reason})") from None
    except OSError as e:
        raise UsageError(f"{flag}: cannot read {str(path)!r}: {e.strerror}") from None


def json_file(flag: str, text: str):
    """The parsed JSON of a file (any nesting depth refused by name, not by a traceback)."""
    import json

    path = input_file(flag, text, "JSON file")
    src = text_file(flag, path)
    try:
        return json.loads(src)
    except json.JSONDecodeError as e:
        raise UsageError(f"{flag}: {text!r}: invalid JSON: {e.msg} at line {e.lineno} column {e.colno}") from None
    except RecursionError:
        raise UsageError(f"{flag}: {text!r}: JSON nested too deeply") from None
