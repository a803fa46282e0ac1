"""The design space: the 28 optimisation parameters as the unit cube, for every algorithm.

A design is a vector ``u`` in [0, 1]^28, one coordinate per parameter of
:data:`neuromech.params.OPTIMISED`: 0 at the lower bound, 1 at the upper
(:func:`neuromech.params.optimised_bounds`).  A parameter whose bounds are both positive and span
a decade or more (upper/lower >= 10: the tendon stiffnesses, APF F_max and l_opt, the hip
ligament stiffness) is log-scaled, ``u = ln(v/lo) / ln(hi/lo)``, the others linearly,
``u = (v - lo) / (hi - lo)`` (:class:`Scaling`).  NSGA-II's operators (SBX, polynomial mutation)
are affine-invariant, so searching the unit cube is the same search as searching the log10 /
linear values; CMA-ES needs one scale for all coordinates, which the unit cube is (its step size
``sigma`` is in unit coordinates).

The paper's rule for bounds (Section II-E: a bound the optimisation reached is expanded and the
optimisation rerun): :func:`widened_bounds` says which bounds the code has widened since a run
started (and refuses narrowed ones), and :func:`reencode` moves designs from the old unit cube to
the new one, so that a resumed population keeps its parameter values.

:func:`perturbations` draws the perturbed copies of a design that the robustness term of a cost
and the diagnostics (:mod:`optim.bound_check`) use.
"""

from __future__ import annotations

import numpy as np


class BoundsNarrowed(ValueError):
    """Bounds narrower than when a run started: its designs could lie outside them."""


class Scaling:
    """Unit coordinates <-> parameter values (physical units) of the optimisation parameters.

    ``lower``, ``upper``: the bounds (default: the code's, :func:`neuromech.params.optimised_bounds`);
    ``log``: which coordinates are log-scaled; ``xl``, ``xu``: the design bounds (0 and 1)."""

    def __init__(self, lower: np.ndarray | None = None, upper: np.ndarray | None = None) -> None:
        from neuromech import params

        self.names: tuple[str, ...] = params.OPTIMISED
        if lower is None or upper is None:
            lower, upper = params.optimised_bounds()
        self.lower = np.asarray(lower, float).copy()
        self.upper = np.asarray(upper, float).copy()
        if self.lower.shape != (len(self.names),) or self.upper.shape != self.lower.shape:
            raise ValueError(f"bounds must have {len(self.names)} entries each")
        self.log = (self.lower > 0) & (self.upper / np.where(self.lower > 0, self.lower, 1.0) >= 10.0)
        self.xl = np.zeros(len(self.names))
        self.xu = np.ones(len(self.names))

    def decode(self, u: np.ndarray) -> np.ndarray:
        """Parameter values of design ``u`` (clipped to the unit cube, the values to the bounds)."""
        lo, hi = self.lower, self.upper
        u = np.clip(np.asarray(u, float), 0.0, 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):  # the log branch is taken only where lo > 0
            v = np.where(self.log, lo * np.exp(u * np.log(hi / lo)), lo + u * (hi - lo))
        return np.clip(v, lo, hi)

    def encode(self, values: np.ndarray) -> np.ndarray:
        """Unit coordinates of parameter ``values`` (clipped to the bounds)."""
        lo, hi = self.lower, self.upper
        v = np.clip(np.asarray(values, float), lo, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.log, np.log(v / lo) / np.log(hi / lo), (v - lo) / (hi - lo))

    def values(self, u: np.ndarray) -> dict[str, float]:
        """``{name: value}`` of design ``u``."""
        return dict(zip(self.names, map(float, self.decode(u))))

    def bounds_json(self) -> dict[str, list[float]]:
        """The bounds as JSON (recorded with a run, see :func:`widened_bounds`)."""
        return {"lower": self.lower.tolist(), "upper": self.upper.tolist()}

    @classmethod
    def from_json(cls, d: dict) -> Scaling:
        return cls(np.array(d["lower"], float), np.array(d["upper"], float))


def changed_bounds(old: Scaling, new: Scaling) -> dict[str, list[float]]:
    """``{name: [old lower, old upper, new lower, new upper]}`` of every bound that differs."""
    return {n: [float(a), float(b), float(c), float(d)]
            for n, a, b, c, d in zip(new.names, old.lower, old.upper, new.lower, new.upper) if (a, b) != (c, d)}


def widened_bounds(old: Scaling, new: Scaling) -> dict[str, list[float]]:
    """:func:`changed_bounds`, all of them widened; :class:`BoundsNarrowed` naming any that is
    narrower in ``new`` (a design found in ``old`` could lie outside it)."""
    changed = changed_bounds(old, new)
    narrowed = sorted(n for n, (a, b, c, d) in changed.items() if c > a or d < b)
    if narrowed:
        raise BoundsNarrowed(f"the bounds of {narrowed} are narrower than when the run started; a resumed run "
                             "may only widen them (start a new run for narrower bounds)")
    return changed


def reencode(u: np.ndarray, old: Scaling, new: Scaling) -> np.ndarray:
    """Designs ``u`` of the unit cube of ``old`` in the unit cube of ``new`` (same values)."""
    return np.atleast_2d(new.encode(old.decode(np.atleast_2d(u))))


def perturbations(u: np.ndarray, sigma: float, n: int) -> np.ndarray:
    """``n`` copies of design ``u`` with independent normal perturbations of SD ``sigma`` (unit
    coordinates; clipped to [0, 1]).  The draw is seeded by the bytes of ``u``, so the copies of
    one design are reproducible while different designs see different perturbations."""
    rng = np.random.default_rng(np.frombuffer(np.asarray(u, np.float64).tobytes(), np.uint64))
    return np.clip(u + sigma * rng.standard_normal((n, len(u))), 0.0, 1.0)
