"""The cost description: what a design costs, as named, weighted terms (:mod:`optim.terms`) of
the trials that check its robustness.

A :class:`Cost` has

* ``objectives`` (minimised) and ``constraints`` (``<= 0`` feasible), each an :class:`Objective`:
  for a completed trial ``min(walk_cap, sum w * term(run))`` over its ``walk`` terms, for any
  other trial ``fall_base + sum w * term(run)`` over its ``fall`` terms (the walk terms when it has
  none).  The paper's problem (:func:`paper_cost`) is two objectives, ``eq12`` and ``eq14``, and
  the ``staged_band`` constraint; the walk search's (:func:`walk_search_cost`) is one objective,
  ``min(2.9, 5 band + w_c cot + w_R (1 - R) + w mechanism + w_s shape)`` for a walk and
  ``3 + 2 short + fall_band + 0.5 (1 - R_all)`` for a fall;
* ``trials`` (:class:`optim.evaluate.Trial`): the robustness checks, each a simulation of the
  design (several bodies, initial speeds, the step, the duration).  They run in order until one
  does not complete (the worse case is then known); each objective and constraint is its worst
  (largest) value over the trials run.  With ``combine = "mean"`` every trial runs and each
  objective is its mean over them (constraints stay the worst): a robust search's trials of
  pushes and steps then count how many a design survives instead of stopping at the first fall;
* ``perturb`` (:class:`Perturbation`, optional): robustness to the design's own parameters.
  When every trial completed, ``n`` copies of the design moved by a normal draw of SD ``sigma``
  in unit coordinates (:func:`optim.space.perturbations`) run the first trial, and each objective
  grows by ``weight`` times their mean excess over it;
* the settings the terms read: the speed ``band`` (m/s), ``duration`` (s, of a trial without its
  own), the shape penalty's ``stride_s`` range (s, or None), ``mechanism_max`` (the optional
  mechanism constraint of ``staged_band``), ``shape_weight`` (of the shape penalty in the
  recorded mechanism measure, :func:`optim.evaluate.mechanism_measure`), and overrides of the
  mechanism and shape penalties' part weights (:data:`neuromech.mechanisms.MECHANISM_WEIGHTS`,
  :data:`~neuromech.mechanisms.SHAPE_WEIGHTS`).

A cost is frozen and hashable (it travels to the evaluation workers inside the problem
specification) and round-trips through JSON (:meth:`Cost.as_json`, :meth:`Cost.from_json`; a
run stores it and a resume must match it).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from optim.evaluate import Run, Trial
from optim.objectives import SPEED_BAND
from optim.space import perturbations
from optim.terms import TERMS

Weighted = tuple[tuple[str, float], ...]


def weighted(terms: dict[str, float] | Weighted | Sequence[str]) -> Weighted:
    """``((name, weight), ...)`` of a mapping, pairs, or bare names (weight 1); names checked."""
    if isinstance(terms, dict):
        pairs = tuple(terms.items())
    else:
        pairs = tuple((t, 1.0) if isinstance(t, str) else tuple(t) for t in terms)
    unknown = sorted({n for n, _ in pairs} - set(TERMS))
    if unknown:
        raise ValueError(f"unknown term(s) {unknown}; registered terms: {sorted(TERMS)}")
    return tuple((str(n), float(w)) for n, w in pairs)


@dataclass(frozen=True)
class Objective:
    """One objective or constraint (module docstring).  ``walk``, ``fall``: ``(term, weight)``
    pairs (``fall`` None: the walk terms); ``walk_cap``: the largest value of a completed trial;
    ``fall_base``: added to a trial that did not complete."""

    walk: Weighted
    fall: Weighted | None = None
    walk_cap: float = math.inf
    fall_base: float = 0.0

    def value(self, run: Run, cost: Cost) -> float:
        """This objective's value for one trial."""
        if run.completed:
            return min(self.walk_cap, _sum(self.walk, run, cost))
        return _sum(self.walk if self.fall is None else self.fall, run, cost, start=self.fall_base)

    @classmethod
    def of(cls, spec: str | dict | Objective) -> Objective:
        """An objective from a term name (weight 1), a mapping with ``walk``/``fall``/``walk_cap``
        /``fall_base`` (as in a scenario file), or an objective."""
        if isinstance(spec, Objective):
            return spec
        if isinstance(spec, str):
            return cls(weighted([spec]))
        unknown = sorted(set(spec) - {"walk", "fall", "walk_cap", "fall_base"})
        if unknown or "walk" not in spec:
            raise ValueError(f"an objective needs 'walk' (terms and weights) and may have 'fall', 'walk_cap', "
                             f"'fall_base'; got {sorted(spec)}")
        return cls(walk=weighted(spec["walk"]), fall=None if spec.get("fall") is None else weighted(spec["fall"]),
                   walk_cap=float(spec.get("walk_cap", math.inf)), fall_base=float(spec.get("fall_base", 0.0)))


def _sum(terms: Weighted, run: Run, cost: Cost, start: float = 0.0) -> float:
    total = start
    for name, w in terms:
        if w != 0.0:  # a term of weight 0 is not measured
            total += w * TERMS[name](run, cost)
    return total


#: the ways a cost combines its trials (:attr:`Cost.combine`)
COMBINE = ("worst", "mean")


@dataclass(frozen=True)
class Perturbation:
    """``n`` perturbed copies of SD ``sigma`` (unit coordinates), weighted by ``weight``."""

    sigma: float
    n: int
    weight: float


@dataclass(frozen=True)
class Cost:
    """A cost description (module docstring)."""

    objectives: tuple[Objective, ...]
    constraints: tuple[Objective, ...] = ()
    trials: tuple[Trial, ...] = (Trial(),)
    perturb: Perturbation | None = None
    duration: float = 20.0
    band: tuple[float, float] = SPEED_BAND
    stride_s: tuple[float, float] | None = (1.0, 1.25)
    mechanism_max: float | None = None
    shape_weight: float = 0.0
    mechanism_weights: tuple[tuple[str, float], ...] = field(default=())
    shape_weights: tuple[tuple[str, float], ...] = field(default=())
    #: a user's reference data (CSV, docs/reference-data.md) for R of eq. 14; None: Winter 1991
    reference: str | None = None
    #: how the trials' objective values combine: "worst" (the largest; the trials stop at the first
    #: that does not complete) or "mean" (every trial runs; a robust search's graded count of the
    #: perturbations a design survives)
    combine: str = "worst"

    def __post_init__(self) -> None:
        if not self.objectives:
            raise ValueError("a cost needs at least one objective")
        if not self.trials:
            raise ValueError("a cost needs at least one trial")
        if self.combine not in COMBINE:
            raise ValueError(f"combine = {self.combine!r}: must be one of {list(COMBINE)}")

    def as_json(self) -> dict:
        d = asdict(self)
        if d["reference"] is None:  # the shipped data: stored as before the field existed
            del d["reference"]
        if d["combine"] == "worst":  # as stored before the field existed
            del d["combine"]
        for t in d["trials"]:  # level ground: stored as before the ground field existed
            if not t["ground"]:
                del t["ground"]
        return d

    @classmethod
    def from_json(cls, d: dict) -> Cost:
        def obj(o: dict) -> Objective:
            return Objective(walk=weighted(o["walk"]), fall=None if o["fall"] is None else weighted(o["fall"]),
                             walk_cap=float(o["walk_cap"]), fall_base=float(o["fall_base"]))

        return cls(objectives=tuple(obj(o) for o in d["objectives"]),
                   constraints=tuple(obj(o) for o in d.get("constraints", ())),
                   trials=tuple(Trial(**t) for t in d["trials"]),
                   perturb=None if d.get("perturb") is None else Perturbation(**d["perturb"]),
                   duration=float(d["duration"]), band=tuple(d["band"]),
                   stride_s=None if d.get("stride_s") is None else tuple(d["stride_s"]),
                   mechanism_max=d.get("mechanism_max"), shape_weight=float(d.get("shape_weight", 0.0)),
                   mechanism_weights=tuple(tuple(p) for p in d.get("mechanism_weights", ())),
                   shape_weights=tuple(tuple(p) for p in d.get("shape_weights", ())),
                   reference=d.get("reference"), combine=d.get("combine", "worst"))


# ----------------------------------------------------------------------------- evaluation


@dataclass
class Evaluation:
    """The cost of one design: objectives ``F``, constraints ``G``, the trial runs and the
    perturbed runs."""

    F: np.ndarray
    G: np.ndarray
    runs: list[Run]
    perturbed: list[Run]

    @property
    def walks(self) -> bool:
        """Every trial completed."""
        return all(r.completed for r in self.runs) and len(self.runs) > 0

    def in_band(self, band: tuple[float, float]) -> bool:
        """Every trial completed at a speed (its summary's) inside ``band``."""
        return self.walks and all(r.metrics.speed is not None and band[0] <= r.metrics.speed <= band[1]
                                  for r in self.runs)


def evaluate_cost(cost: Cost, u: np.ndarray, simulate: Callable[[np.ndarray, Trial], Run],
                  n_trials: int | None = None) -> Evaluation:
    """The cost of design ``u`` (unit coordinates): ``simulate(u, trial)`` runs one trial (of a
    possibly perturbed design).  Every trial is run in order until one does not complete
    (``n_trials``: at most that many, for failures evaluated without simulating)."""
    u = np.asarray(u, float)
    runs: list[Run] = []
    mean = cost.combine == "mean"
    for trial in cost.trials[:n_trials]:
        runs.append(simulate(u, trial))
        if not runs[-1].completed and not mean:
            break
    agg = np.mean if mean else max
    F = np.array([agg([o.value(r, cost) for r in runs]) for o in cost.objectives])
    G = np.array([max(c.value(r, cost) for r in runs) for c in cost.constraints])
    perturbed: list[Run] = []
    p = cost.perturb
    ran = runs[:1] if mean else runs  # "mean": the copies run once the first trial walked
    if p is not None and p.n > 0 and p.sigma > 0 and len(runs) == len(cost.trials) and all(r.completed for r in ran):
        perturbed = [simulate(up, cost.trials[0]) for up in perturbations(u, p.sigma, p.n)]
        excess = [np.mean([max(o.value(r, cost) - f, 0.0) for r in perturbed]) for o, f in zip(cost.objectives, F)]
        F = F + p.weight * np.array(excess)
    return Evaluation(F, G, runs, perturbed)


# ----------------------------------------------------------------------------- presets


def paper_cost(duration: float = 20.0, dt: float = 5e-4, band: tuple[float, float] = SPEED_BAND,
               mechanism_max: float | None = None, shape_weight: float = 0.0) -> Cost:
    """The paper's problem (Section II-E): eq. 12 and eq. 14, the staged speed-band constraint
    (with the optional mechanism limit), one trial at step ``dt`` (s) from the default start."""
    return Cost(objectives=(Objective.of("eq12"), Objective.of("eq14")), constraints=(Objective.of("staged_band"),),
                trials=(Trial(dt=dt),), duration=duration, band=tuple(band), mechanism_max=mechanism_max,
                shape_weight=shape_weight)


#: the walk search's weights (``studies/walk_search.py`` until it moved here): a walk
WALK_TERMS = {"band": 5.0, "cot": 0.1, "one_minus_r": 0.5, "mechanism": 0.5, "shape": 0.0}
#: ... and a fall: 3 + 2 (1 - t/T) + min(band(d/t), 1) + 0.5 (1 - R_all); a walk costs at most 2.9
FALL_TERMS = {"short": 2.0, "fall_band": 1.0, "one_minus_r_all": 0.5}
WALK_CAP, FALL_BASE = 2.9, 3.0


def walk_search_cost(bodies: Sequence[str | None] = (None,), speeds: Sequence[float] = (1.3,),
                     robust_dt: float = 0.0, duration: float = 20.0, weights: dict[str, float] | None = None,
                     stride_s: tuple[float, float] | None = (1.0, 1.25), extra_trials: Sequence[Trial] = (),
                     perturb: Perturbation | None = None) -> Cost:
    """The walk search's scalar cost (module docstring): the worst of each body at each initial
    speed (m/s), then of each body at the step ``robust_dt`` (s; 0: none) from 1.3 m/s, then of
    ``extra_trials``; ``weights`` override :data:`WALK_TERMS` by name."""
    walk = {**WALK_TERMS, **(weights or {})}
    trials = [Trial(body=b, speed=float(s)) for b in bodies for s in speeds]
    trials += [Trial(body=b, speed=1.3, dt=robust_dt) for b in bodies] if robust_dt else []
    objective = Objective(walk=weighted(walk), fall=weighted(FALL_TERMS), walk_cap=WALK_CAP, fall_base=FALL_BASE)
    return Cost(objectives=(objective,), trials=(*trials, *extra_trials), perturb=perturb, duration=duration,
                stride_s=stride_s)


def with_trials(cost: Cost, trials: Sequence[Trial]) -> Cost:
    """``cost`` with other trials."""
    return replace(cost, trials=tuple(trials))
