"""Argument checks shared by the API and the command line: real numbers and integers in a range,
named in the error, and the field checks of a :class:`neuromech.walker.SimConfig`.  Pure (no
package imports), so that the walker and the outcome checks can both use it.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["CONFIG_LIMITS", "check_config_fields", "integer", "real_number"]


def real_number(field: str, value: object, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False, unit: str = "") -> float:
    """``value`` as a finite float (inside ``[lo, hi]``, or ``(lo, hi]`` with ``lo_open``),
    else ValueError naming ``field``; bool, str, None, complex, containers are refused."""
    rng = "" if lo is None else f" in {'(' if lo_open else '['}{lo:g}, {hi:g}]{' ' + unit if unit else ''}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{field} must be a real number{rng}, got {value!r} ({type(value).__name__})")
    v = float(value)
    if not math.isfinite(v) or (lo is not None and (v < lo or (lo_open and v == lo) or v > hi)):
        raise ValueError(f"{field} = {v!r} is outside the allowed range{rng or ' (finite numbers)'}")
    return v


def integer(field: str, value: object, lo: int, hi: int) -> int:
    """``value`` as an int in ``[lo, hi]``, else ValueError naming ``field`` (bool refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{field} must be an integer in [{lo}, {hi}], got {value!r} ({type(value).__name__})")
    v = int(value)
    if not lo <= v <= hi:
        raise ValueError(f"{field} = {v} is outside the allowed range [{lo}, {hi}]")
    return v


#: allowed ranges of the SimConfig fields (dt and the delays in s)
CONFIG_LIMITS = {"dt": (1e-5, 5e-3), "substeps": (1, 1000), "n_record": (1, 100000),
                 "delay_ankle": (0.0, 0.2), "delay_hip": (0.0, 0.2)}



def check_config_fields(cfg) -> None:
    """The field checks of :func:`neuromech.outcome.check_config` on any object with SimConfig's fields; meant to
    be called first thing in ``SimConfig.__post_init__`` so that ``SimConfig(dt="abc")`` names
    ``dt`` too (``neuromech/walker.py`` does)."""
    for f in ("dt", "delay_ankle", "delay_hip"):
        lo, hi = CONFIG_LIMITS[f]
        real_number(f"cfg.{f}", getattr(cfg, f), lo, hi, unit="s")
    for f in ("substeps", "n_record"):
        integer(f"cfg.{f}", getattr(cfg, f), *CONFIG_LIMITS[f])
