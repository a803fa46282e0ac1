"""The search problem as a pymoo ``ElementwiseProblem``: one problem for every algorithm.

Design variables: the unit cube of the 28 optimisation parameters (:mod:`optim.space`).  Every
other parameter is fixed: the nominal set (``nominal_params``) with the body segments of the
participant (or of a trial's own body), then overridden by an optional ``{name: value}`` JSON.
Objectives and constraints: those of the problem's cost description (:mod:`optim.cost`; the
paper's, :func:`optim.cost.paper_cost`, by default: eq. 12, eq. 14 and the staged speed-band
constraint of :mod:`optim.objectives`).

:func:`evaluate_point` is what an evaluation worker runs (:mod:`optim.backends`): it decodes the
design once, runs the cost's trials and returns the record the store keeps (objectives,
constraints, the first trial's metrics, every trial's facts, the decoded values).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from pymoo.core.problem import ElementwiseProblem

from optim.cost import Cost, Evaluation, evaluate_cost, paper_cost
from optim.evaluate import Metrics, Run, Trial, run_trial
from optim.space import Design, Scaling, design_scaling

# ----------------------------------------------------------------------------- problem spec


@dataclass(frozen=True)
class ProblemSpec:
    """Everything a worker needs to evaluate a design (small, picklable, hashable).

    ``participant``: a shipped name/number (``"WBDS01"``, ``"1"``), a TOML path, or None (or
    ``"nominal"``) for the nominal 80 kg body.  ``fixed``: sorted ``(name, value)`` pairs
    overriding the nominal non-optimised values (from a parameter JSON).  ``cost``: the cost
    description (default the paper's problem, 20-s trials).  ``eval_delay_s`` (tests and
    demonstrations only): sleep added to each evaluation.  ``fault``: test-only fault
    injection, see :func:`_inject_fault`.
    """

    participant: str | None = None
    fixed: tuple[tuple[str, float], ...] = ()
    cost: Cost = field(default_factory=paper_cost)
    eval_delay_s: float = 0.0
    fault: tuple[tuple[str, object], ...] = field(default=())
    design: Design = ()

    @property
    def duration(self) -> float:
        return self.cost.duration

    def scaling(self) -> Scaling:
        """The design space: the paper's 28, changed by ``design`` (:func:`optim.space.design_scaling`)."""
        return design_scaling(self.design)


def read_param_file(path: str | Path) -> dict[str, float]:
    """``{name: value}`` of a parameter JSON (as ``python -m neuromech.simulate --params``)."""
    from neuromech.inputs import read_param_json
    from neuromech.paramfile import split_meta
    from neuromech.params import PARAM_INDEX

    values = read_param_json(path)
    try:
        values = split_meta(values)[0]  # the recorded body ("_participant") is not a parameter
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    unknown = sorted(set(values) - set(PARAM_INDEX))
    if unknown:
        raise ValueError(f"{path}: unknown parameter(s) {unknown}")
    bad = sorted(k for k, v in values.items() if isinstance(v, bool) or not isinstance(v, int | float)
                 or not math.isfinite(v))
    if bad:
        raise ValueError(f"{path}: parameter(s) {bad} must be finite numbers")
    return {k: float(v) for k, v in values.items()}


def base_params(participant: str | None = None, fixed: dict[str, float] | None = None) -> np.ndarray:
    """The full parameter vector before the 28 optimised values are set: nominal values with the
    participant's body segments (:func:`neuromech.inputs.load_body`), overridden by ``fixed``;
    bounds checked."""
    from neuromech.inputs import load_body, load_params
    from neuromech.params import validate, with_values

    p = load_params(None, None if participant is None else load_body(participant))
    if fixed:
        p = with_values(p, dict(fixed))
    return validate(p)


class Context:
    """A worker's loaded state for one :class:`ProblemSpec` (built once per process): the
    design space and the base parameter vector of every body the trials use."""

    def __init__(self, spec: ProblemSpec) -> None:
        from neuromech.params import PARAM_INDEX

        self.spec = spec
        self.scaling = spec.scaling()
        self.index = np.array([PARAM_INDEX[n] for n in self.scaling.names])
        self._bases: dict[str | None, np.ndarray] = {}
        self.base = self.base_of(None)

    def base_of(self, body: str | None) -> np.ndarray:
        """Base parameters of a trial's ``body`` (None: the participant's)."""
        if body not in self._bases:
            self._bases[body] = base_params(self.spec.participant if body is None else body, dict(self.spec.fixed))
        return self._bases[body]

    def params(self, x: np.ndarray, body: str | None = None) -> np.ndarray:
        """The full parameter vector of design ``x`` on ``body``."""
        p = self.base_of(body).copy()
        p[self.index] = self.scaling.decode(x)
        return p

    def run(self, x: np.ndarray, trial: Trial) -> Run:
        """Simulate ``trial`` of design ``x`` (:func:`optim.evaluate.run_trial`)."""
        cost = self.spec.cost
        kw = {} if cost.reference is None else {"reference": cost.reference}
        return run_trial(self.params(x, trial.body), trial, cost.duration, cost.shape_weight, **kw)

    def warm_up(self) -> None:
        from optim.evaluate import warm_up

        for trial in self.spec.cost.trials:
            self.base_of(trial.body)
            warm_up(trial.config())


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


def record(spec: ProblemSpec, ev: Evaluation, values: dict[str, float]) -> dict:
    """The record of one evaluation (what the store keeps): ``F``, ``G``, the first trial's
    ``metrics`` (a plain dict), ``trials`` and ``perturbed`` (each run's facts), ``walker`` (every
    trial completed inside the cost's band) and the decoded ``values``."""
    return {"F": ev.F, "G": ev.G, "metrics": ev.runs[0].metrics.as_dict(), "trials": [r.summary() for r in ev.runs],
            "perturbed": [r.summary() for r in ev.perturbed], "walker": ev.in_band(spec.cost.band), "values": values}


def evaluate_point(spec: ProblemSpec, x: np.ndarray) -> dict:
    """Evaluate design ``x`` under the spec's cost: its :func:`record`."""
    ctx = context(spec)
    x = np.asarray(x, float)
    _inject_fault(spec, x)
    if spec.eval_delay_s > 0:
        time.sleep(spec.eval_delay_s)
    return record(spec, evaluate_cost(spec.cost, x, ctx.run), ctx.scaling.values(x))


def record_for_failure(spec: ProblemSpec, status: str, cause: str, x: np.ndarray | None = None) -> dict:
    """What :func:`evaluate_point` would return for a design ``x`` whose evaluation never
    finished (timed out, crashed worker): its first trial failed with ``status``."""
    def failed(u: np.ndarray, trial: Trial) -> Run:
        return Run(trial, Metrics.failed(status, cause, trial.duration or spec.cost.duration))

    values = {} if x is None else spec.scaling().values(x)
    return record(spec, evaluate_cost(spec.cost, np.zeros(0) if x is None else x, failed, n_trials=1), values)


class WalkingProblem(ElementwiseProblem):
    """pymoo problem: the 28 unit coordinates (:mod:`optim.space`), the objectives and
    constraints of the spec's cost (:mod:`optim.cost`; the paper's: eqs. 12 and 14, the staged
    speed-band constraint).  Works with any pymoo algorithm; with the default runner it evaluates
    in this process, or pass ``elementwise_runner`` (:class:`optim.search.StoreRunner`) to spread the
    evaluations over a backend and store them."""

    def __init__(self, spec: ProblemSpec, **kwargs) -> None:
        self.spec = spec
        self.scaling = spec.scaling()
        super().__init__(n_var=len(self.scaling.names), n_obj=len(spec.cost.objectives),
                         n_ieq_constr=len(spec.cost.constraints), xl=self.scaling.xl, xu=self.scaling.xu, **kwargs)

    def _evaluate(self, x, out, *args, **kwargs):
        rec = evaluate_point(self.spec, x)
        out["F"] = rec["F"]
        if self.n_ieq_constr:
            out["G"] = rec["G"]

    def encode_params(self, values: dict[str, float]) -> np.ndarray:
        """Design vector of a ``{name: value}`` set (missing names: the spec's base values)."""
        ctx = context(self.spec)
        p = ctx.base.copy()
        from neuromech.params import PARAM_INDEX

        for k, v in values.items():
            p[PARAM_INDEX[k]] = v
        return self.scaling.encode(p[ctx.index])
