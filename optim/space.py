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

    def __init__(self, lower: np.ndarray | None = None, upper: np.ndarray | None = None,
                 names: tuple[str, ...] | None = None) -> None:
        from neuromech import params

        self.names: tuple[str, ...] = params.OPTIMISED if names is None else tuple(names)
        if lower is None or upper is None:
            lower, upper = table_bounds(self.names)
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

    def bounds_json(self) -> dict[str, list]:
        """The bounds as JSON (recorded with a run, see :func:`widened_bounds`); the names only
        where they are not the paper's 28."""
        from neuromech.params import OPTIMISED

        names = {} if self.names == OPTIMISED else {"names": list(self.names)}
        return {**names, "lower": self.lower.tolist(), "upper": self.upper.tolist()}

    @classmethod
    def from_json(cls, d: dict) -> Scaling:
        return cls(np.array(d["lower"], float), np.array(d["upper"], float), d.get("names"))


def table_bounds(names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The parameter table's bounds of ``names`` (:data:`neuromech.params.ALL_PARAMS`; for the
    paper's 28, :func:`neuromech.params.optimised_bounds`)."""
    from neuromech import params

    if tuple(names) == params.OPTIMISED:
        return params.optimised_bounds()
    spec = {s.name: s for s in params.ALL_PARAMS}
    return np.array([spec[n].lower for n in names], float), np.array([spec[n].upper for n in names], float)


#: a design beyond the paper's: ``(name, lower, upper)`` entries, see :func:`design_scaling`
Design = tuple[tuple[str, float, float], ...]


def design_scaling(design: Design = ()) -> Scaling:
    """The design space of the paper's 28 parameters in the table's bounds, changed by ``design``:
    an entry naming one of the 28 searches it in the bounds given, another table parameter (the
    controller laws added since, e.g. ``hip_S0_swing``, ``swing_hf_GL``, or the contact's
    ``contact_vy_max``) is added to the design.  Every bound must lie within the table's."""
    from neuromech.params import ALL_PARAMS, OPTIMISED

    table = {s.name: s for s in ALL_PARAMS}
    names = list(OPTIMISED)
    lower, upper = (list(b) for b in table_bounds(OPTIMISED))
    for name, lo, hi in design:
        if name not in table:
            raise ValueError(f"design: {name!r} is not a parameter of the table (neuromech.params)")
        t = table[name]
        if not (t.lower <= lo < hi <= t.upper):
            raise ValueError(f"design: {name} bounds [{lo}, {hi}] must satisfy {t.lower} <= lower < upper <= "
                             f"{t.upper} (the table's)")
        if name in names:
            i = names.index(name)
            lower[i], upper[i] = lo, hi
        else:
            names.append(name)
            lower.append(lo)
            upper.append(hi)
    return Scaling(np.array(lower), np.array(upper), tuple(names))


def changed_bounds(old: Scaling, new: Scaling) -> dict[str, list[float]]:
    """``{name: [old lower, old upper, new lower, new upper]}`` of every bound that differs;
    ValueError if the two name other parameters."""
    if old.names != new.names:
        raise ValueError(f"the design's parameters differ: {sorted(set(old.names) ^ set(new.names))}")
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
