"""The search problem of Endo & Herr (2014) Section II-E as a pymoo ``ElementwiseProblem``.

Design variables: the 28 optimisation parameters (:data:`neuromech.params.OPTIMISED`, bounds
:func:`neuromech.params.optimised_bounds`).  A parameter whose bounds are both positive and
span a decade or more (upper/lower >= 10: the tendon stiffnesses, APF F_max and l_opt, the hip
ligament stiffness) is searched as log10 of its value, the others linearly (:class:`Scaling`).
Every other parameter is fixed: the nominal set (``nominal_params``) with the participant's
body segments (``body_params``), then overridden by an optional ``{name: value}`` JSON.

Objectives (both minimised; :func:`objectives`):

* **eq. 12** (walk, then economy).  A completed walk costs its net metabolic COT under
  Krishnaswamy et al. 2011 (eq. 13), clipped to ``[0, COT_CAP]`` (a walk that covers less than
  0.1 m, so has no COT, costs ``COT_CAP``).  Any other run costs
  ``FALL_BASE + (3 - t/T - d/(v_ref T) - n/(T/t_step)) / 3`` with ``t`` the time walked of the
  simulated ``T``, ``d`` the distance (normalised by ``v_ref`` = 1.25 m/s over ``T``) and ``n``
  the steps (normalised by one step every ``t_step`` = 0.55 s), each term clipped to [0, 1].
  ``FALL_BASE = COT_CAP + 1``, so a fall always costs more than any completed walk, and a fall
  that walks longer, further and with more steps costs less.  Runs that blew up, raised, timed
  out or crashed cost the maximum ``FALL_BASE + 1`` (a numerical accident earns no credit).
* **eq. 14**: ``1 - mean(R_ankle, R_knee, R_hip)``, R the maximum cross-correlation of the
  right leg's mean joint-angle cycle with Winter (1991); ``1`` when there are no two strides
  to average.

As in the paper, surviving the whole simulation beats any fall, even standing still (a 20-s
stand costs ``COT_CAP``; the band constraint below then asks for speed).

The speed band 1.2-1.35 m/s (:func:`constraint`, one inequality ``G <= 0``) is a **staged
constraint**: ``G = 0`` for a completed walk inside the band; ``v_err/(v_err + 0.1 m/s)`` in
(0, 1) for a completed walk outside it (``v_err`` its distance to the band); and ``1 + (the
fall term above)`` in [1, 2] for every run that did not complete.  pymoo's NSGA-II ranks a
feasible individual before any infeasible one and infeasible ones by their violation, so:
only walkers in the band can be feasible, hence in the Pareto set; before any exists, the
survivors are the out-of-band walkers nearest the band, and before any walker exists the
fallers that walked longest, furthest and with most steps -- eq. 12's fall term, which is the
paper's rule for that stage ("the optimizer used the first objective ... to find parameters
that enabled the model to walk").  The tempting alternative, the band as a constraint on
completed walks only (fallers feasible), starves the search: a feasible faller then outranks
every infeasible walker just outside the band, so a population of fallers throws away the
first walkers it finds (``tests/test_optim_problem.py::test_walker_constraint_alone_drops_walkers``
shows pymoo's survival doing exactly that).

Optional mechanism constraint (``ProblemSpec.mechanism_max``, run configuration
``mechanism_max``; off by default, and then every value above is unchanged): with the paper's
objectives alone the search drifts from the paper's force-feedback-driven soleus to a length/
velocity-driven one.  With ``mechanism_max`` set, a completed walk whose mechanism measure
``m = mechanism_penalty + shape_weight * shape_penalty`` (:func:`optim.evaluate.mechanism_measure`,
over the second half of the run) exceeds it violates the same constraint.  For a completed walk

    a = v_err / (v_err + V_ERR_SCALE)                      (0 in the band)
    b = e / (e + M_ERR_SCALE),  e = max(m - mechanism_max, 0)  (0 without mechanism_max;
                                                            1 - 1e-9 when m is unmeasured)
    G = min(a + b - a b, 1 - 1e-9)                         (= 1 - (1 - a)(1 - b))

and fallers keep ``1 + fall term``.  So ``G = 0`` only for a conforming walk in the band; a band
walker over the limit (``G = b``) and an out-of-band walker (``G = a``) both lie in (0, 1), after
every conforming band walker and before every faller; a walk that is both out of the band and
over the limit violates more than either part alone (``G > max(a, b)``), so it ranks after a
conforming walk equally far from the band and after a band walker equally far over the limit
(not after every band walker over the limit: a walk slightly off the band and slightly over the
limit beats a band walk far over it).  Without ``mechanism_max``, ``b = 0`` and ``G = a``
exactly, bit for bit the speed-only constraint.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from pymoo.core.problem import ElementwiseProblem

from optim.evaluate import Metrics, evaluate

#: speed band of the paper (m/s): only walkers inside it survive into the Pareto set
SPEED_BAND: tuple[float, float] = (1.2, 1.35)
#: completed walks cost min(COT, COT_CAP) J/(N m); falls cost more than FALL_BASE
COT_CAP = 10.0
FALL_BASE = COT_CAP + 1.0
#: normalisation of the fall term: reference speed (m/s) and time per step (s)
V_REF = 1.25
T_STEP = 0.55
#: scale of the out-of-band speed error in the constraint (m/s)
V_ERR_SCALE = 0.1
#: scale of the mechanism measure's excess over ``mechanism_max`` in the constraint
M_ERR_SCALE = 0.1
#: the largest violation of a completed walk (fallers start at 1)
MAX_WALK_VIOLATION = 1.0 - 1e-9
#: statuses that earn no credit for time, distance and steps
NO_CREDIT = ("blew_up", "infeasible_start", "timed_out", "error", "crashed")


def fall_term(m: Metrics) -> float:
    """``(3 - t_n - d_n - s_n) / 3`` in [0, 1] (see module docstring); 1 for no-credit runs."""
    if m.status in NO_CREDIT or m.duration <= 0:
        return 1.0
    T = m.duration
    t_n = min(max(m.time_walked / T, 0.0), 1.0)
    d_n = min(max(m.distance / (V_REF * T), 0.0), 1.0)
    s_n = min(max(m.steps / (T / T_STEP), 0.0), 1.0)
    return (3.0 - t_n - d_n - s_n) / 3.0


def cost_eq12(m: Metrics) -> float:
    """Eq. 12: COT of a completed walk (clipped to [0, COT_CAP]), else FALL_BASE + fall term."""
    if m.completed:
        cot = m.cot.get("krishnaswamy2011")
        return COT_CAP if cot is None else min(max(cot, 0.0), COT_CAP)
    return FALL_BASE + fall_term(m)


def cost_eq14(m: Metrics) -> float:
    """Eq. 14: 1 - mean R of ankle, knee and hip angles (1 without two strides)."""
    return 1.0 if m.r_mean is None else 1.0 - m.r_mean


def in_band(m: Metrics, band: tuple[float, float] = SPEED_BAND) -> bool:
    return m.completed and m.speed is not None and band[0] <= m.speed <= band[1]


def speed_violation(m: Metrics, band: tuple[float, float] = SPEED_BAND) -> float:
    """``a`` of a completed walk: 0 in the band, ``v_err/(v_err + V_ERR_SCALE)`` outside it."""
    if m.speed is None or not math.isfinite(m.speed):
        return MAX_WALK_VIOLATION
    err = max(band[0] - m.speed, m.speed - band[1], 0.0)
    return err / (err + V_ERR_SCALE)


def mechanism_violation(m: Metrics, mechanism_max: float | None = None) -> float:
    """``b`` of a completed walk: 0 without a limit or within it, else ``e/(e + M_ERR_SCALE)``
    with ``e`` the mechanism measure's excess over ``mechanism_max``."""
    if mechanism_max is None:
        return 0.0
    if m.mechanism is None or not math.isfinite(m.mechanism):
        return MAX_WALK_VIOLATION
    err = max(m.mechanism - mechanism_max, 0.0)
    return err / (err + M_ERR_SCALE)


def constraint(m: Metrics, band: tuple[float, float] = SPEED_BAND, mechanism_max: float | None = None) -> float:
    """Staged speed-band (and optional mechanism) constraint (``<= 0`` feasible): ``1 + fall
    term`` for a run that did not complete, else ``min(a + b - a b, 1 - 1e-9)`` with ``a``
    :func:`speed_violation` and ``b`` :func:`mechanism_violation` (see module docstring)."""
    if not m.completed:
        return 1.0 + fall_term(m)
    a, b = speed_violation(m, band), mechanism_violation(m, mechanism_max)
    return min(a + b - a * b, MAX_WALK_VIOLATION)


def objectives(m: Metrics, band: tuple[float, float] = SPEED_BAND,
               mechanism_max: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(F, G)``: the two objectives and the one constraint value of ``m``."""
    return np.array([cost_eq12(m), cost_eq14(m)]), np.array([constraint(m, band, mechanism_max)])


# ----------------------------------------------------------------------------- scaling


class Scaling:
    """Maps the 28 optimised parameters to design variables and back (log10 where
    upper/lower >= 10 with lower > 0, else linear)."""

    def __init__(self) -> None:
        from neuromech.params import OPTIMISED, optimised_bounds

        self.names = OPTIMISED
        self.lower, self.upper = optimised_bounds()
        self.log = (self.lower > 0) & (self.upper / np.where(self.lower > 0, self.lower, 1.0) >= 10.0)
        self.xl = np.where(self.log, np.log10(np.where(self.log, self.lower, 1.0)), self.lower)
        self.xu = np.where(self.log, np.log10(np.where(self.log, self.upper, 1.0)), self.upper)

    def decode(self, x: np.ndarray) -> np.ndarray:
        """Parameter values (physical units) of design vector ``x``, clipped to the bounds."""
        x = np.asarray(x, float)
        v = np.where(self.log, 10.0 ** x, x)
        return np.clip(v, self.lower, self.upper)

    def encode(self, values: np.ndarray) -> np.ndarray:
        v = np.clip(np.asarray(values, float), self.lower, self.upper)
        return np.clip(np.where(self.log, np.log10(np.where(self.log, v, 1.0)), v), self.xl, self.xu)


# ----------------------------------------------------------------------------- problem spec


@dataclass(frozen=True)
class ProblemSpec:
    """Everything a worker needs to evaluate a design vector (small, picklable, hashable).

    ``participant``: a shipped name/number (``"WBDS01"``, ``"1"``), a TOML path, or None for
    the nominal 80 kg body.  ``fixed``: sorted ``(name, value)`` pairs overriding the nominal
    non-optimised values (from a parameter JSON).  ``duration`` (s) and ``dt`` (s) of each
    simulation.  ``mechanism_max``: the optional mechanism constraint's limit (None: off) and
    ``shape_weight`` the weight of the shape penalty in the mechanism measure (module
    docstring).  ``eval_delay_s`` (tests and demonstrations only): sleep added to each
    evaluation.  ``fault``: test-only fault injection, see :func:`_inject_fault`.
    """

    participant: str | None = None
    fixed: tuple[tuple[str, float], ...] = ()
    duration: float = 20.0
    dt: float = 5e-4
    band: tuple[float, float] = SPEED_BAND
    eval_delay_s: float = 0.0
    fault: tuple[tuple[str, object], ...] = field(default=())
    mechanism_max: float | None = None
    shape_weight: float = 0.0


def read_param_file(path: str | Path) -> dict[str, float]:
    """``{name: value}`` of a parameter JSON (as ``python -m neuromech.simulate --params``)."""
    from neuromech.params import PARAM_INDEX

    values = json.loads(Path(path).read_text())
    if not isinstance(values, dict):
        raise ValueError(f"{path}: expected a JSON object of parameter names to values")
    unknown = sorted(set(values) - set(PARAM_INDEX))
    if unknown:
        raise ValueError(f"{path}: unknown parameter(s) {unknown}")
    return {k: float(v) for k, v in values.items()}


def base_params(participant: str | None = None, fixed: dict[str, float] | None = None) -> np.ndarray:
    """The full parameter vector before the 28 optimised values are set: nominal values with the
    participant's body segments, overridden by ``fixed``; bounds checked."""
    from neuromech.inputs import load_params, load_participant
    from neuromech.params import validate, with_values

    p = load_params(None, None if participant is None else load_participant(participant))
    if fixed:
        p = with_values(p, dict(fixed))
    return validate(p)


class Context:
    """A worker's loaded state for one :class:`ProblemSpec` (built once per process)."""

    def __init__(self, spec: ProblemSpec) -> None:
        from neuromech.params import PARAM_INDEX
        from neuromech.walker import SimConfig

        self.spec = spec
        self.scaling = Scaling()
        self.base = base_params(spec.participant, dict(spec.fixed))
        self.index = np.array([PARAM_INDEX[n] for n in self.scaling.names])
        self.cfg = SimConfig(dt=spec.dt)

    def params(self, x: np.ndarray) -> np.ndarray:
        p = self.base.copy()
        p[self.index] = self.scaling.decode(x)
        return p

    def warm_up(self) -> None:
        from optim.evaluate import warm_up

        warm_up(self.cfg)


@lru_cache(maxsize=4)
def context(spec: ProblemSpec) -> Context:
    """The (memoised) :class:`Context` of ``spec`` in this process."""
    return Context(spec)


def _inject_fault(spec: ProblemSpec, x: np.ndarray) -> None:
    """Test-only faults, keyed on the first design variable being below ``below``:
    ``("kind", "hang")`` sleeps for an hour; ``("kind", "die")`` kills the process; with
    ``("marker", path)`` a "die" happens only while ``path`` does not exist (it is created
    first, so the retry succeeds)."""
    if not spec.fault:
        return
    import os

    f = dict(spec.fault)
    if not x[0] < float(f.get("below", math.inf)):
        return
    if f.get("kind") == "hang":
        time.sleep(3600)
    elif f.get("kind") == "die":
        marker = f.get("marker")
        if marker is not None:
            if Path(str(marker)).exists():
                return
            Path(str(marker)).touch()
        os._exit(17)


def evaluate_point(spec: ProblemSpec, x: np.ndarray) -> dict:
    """Evaluate design vector ``x``: ``{"F", "G", "metrics"}`` (metrics as a plain dict)."""
    ctx = context(spec)
    x = np.asarray(x, float)
    _inject_fault(spec, x)
    if spec.eval_delay_s > 0:
        time.sleep(spec.eval_delay_s)
    m = evaluate(ctx.params(x), spec.duration, ctx.cfg, shape_weight=spec.shape_weight)
    F, G = objectives(m, spec.band, spec.mechanism_max)
    return {"F": F, "G": G, "metrics": m.as_dict()}


def record_for_failure(spec: ProblemSpec, status: str, cause: str) -> dict:
    """What :func:`evaluate_point` would return for a run that never finished (timed out,
    crashed worker)."""
    m = Metrics.failed(status, cause, spec.duration)
    F, G = objectives(m, spec.band, spec.mechanism_max)
    return {"F": F, "G": G, "metrics": m.as_dict()}


class WalkingProblem(ElementwiseProblem):
    """pymoo problem: 28 variables (:class:`Scaling`), 2 objectives (eqs. 12, 14), 1 staged
    speed-band (and optional mechanism) constraint.  Works with any pymoo algorithm; with the default runner it
    evaluates in this process, or pass ``elementwise_runner`` (e.g. an :mod:`optim.backends`
    backend) to spread the evaluations."""

    def __init__(self, spec: ProblemSpec, **kwargs) -> None:
        self.spec = spec
        self.scaling = Scaling()
        super().__init__(n_var=len(self.scaling.names), n_obj=2, n_ieq_constr=1, xl=self.scaling.xl,
                         xu=self.scaling.xu, **kwargs)

    def _evaluate(self, x, out, *args, **kwargs):
        rec = evaluate_point(self.spec, x)
        out["F"], out["G"] = rec["F"], rec["G"]

    def encode_params(self, values: dict[str, float]) -> np.ndarray:
        """Design vector of a ``{name: value}`` set (missing names: the spec's base values)."""
        ctx = context(self.spec)
        p = ctx.base.copy()
        from neuromech.params import PARAM_INDEX

        for k, v in values.items():
            p[PARAM_INDEX[k]] = v
        return self.scaling.encode(p[ctx.index])
