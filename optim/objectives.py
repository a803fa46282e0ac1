"""The objectives and constraint of Endo & Herr (2014) Section II-E, functions of one run's
:class:`optim.evaluate.Metrics` (the terms ``eq12``, ``eq14`` and ``staged_band`` of
:mod:`optim.terms`; :func:`optim.cost.paper_cost` is the paper's problem).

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

Optional mechanism constraint (``Cost.mechanism_max``, run configuration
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

import math

import numpy as np

from optim.evaluate import Metrics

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
