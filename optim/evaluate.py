"""One evaluation: parameters -> :class:`Metrics`, and one trial of a design -> :class:`Run`
(pure: no file I/O, no plotting, no clock).

:func:`evaluate` runs :func:`neuromech.runner.simulate` and measures the run with
:func:`neuromech.metrics.summarize` and :func:`neuromech.metrics.steps` -- the same measures the
command line reports, not a re-implementation.  Everything heavy is loaded once per process
and then reused: the compiled walker (``load_walker`` is memoised), the compiled body
(``load_body`` is memoised) and the parsed reference data (``load_reference`` is memoised);
:func:`warm_up` does it up front so that a worker's first evaluation costs what the others do.

Run status (``Metrics.status``): the simulation's own ``SimResult.status`` ("completed", "fell",
"blew_up", "infeasible_start", "timed_out"); "error" when the simulation or its summary raised
(the message is the cause).  The evaluation backends add "timed_out" (a hung simulation, killed) and "crashed" (the
worker died on every retry), see :mod:`optim.backends`.

Mechanism measure (:func:`mechanism_measure`, completed walks only): over the second half of
the run, ``mechanism_penalty`` (:func:`neuromech.mechanisms.mechanism_penalty`, 0 when the
paper's Fig. 2 gait cycle and mechanisms are there), ``shape_penalty``
(:func:`neuromech.mechanisms.shape_penalty`, 0 when the stance is human/paper-like) and
``mechanism = mechanism_penalty + shape_weight * shape_penalty``, the quantity the optional
mechanism constraint (:mod:`optim.problem`) bounds.

A :class:`Trial` is one simulation of a design under a robustness check's conditions (the body,
the initial speed, the step, the duration); :func:`run_trial` simulates it and returns a
:class:`Run`: its :class:`Metrics` and its records, with the measures the terms of a cost
(:mod:`optim.terms`) read, each computed once: the steady walk over the second half of the
record (speed, net COT, R), R over every stride, the mechanism and stance-shape penalties.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from neuromech import metrics as _metrics
from neuromech.outcome import STATUSES as SIMULATOR_STATUSES

#: every status a :class:`Metrics` may carry: the simulator's, then the evaluation's own
STATUSES: tuple[str, ...] = (*SIMULATOR_STATUSES, "error", "crashed")
#: metabolic models of the summary (``neuromech.metrics.MET_MODELS``), eq. 13 is the first
MET_MODELS: tuple[str, ...] = tuple(_metrics.MET_MODELS)
JOINTS: tuple[str, ...] = ("ankle", "knee", "hip")
#: the record interval of every trial (s): 5 ms whatever the step
RECORD_DT = 5e-3


@dataclass(frozen=True)
class Metrics:
    """Outcome and measures of one simulation (SI units; ``None`` where not measurable).

    ``cot``: net cost of transport (J/(N m)) per metabolic model (None below 0.1 m walked);
    ``r``: maximum cross-correlation of the right leg's mean ankle, knee and hip angle cycle
    with Winter (1991) (None with fewer than two analysed strides); ``r_mean`` their mean.
    ``mechanism``, ``mechanism_penalty``, ``shape_penalty``: the mechanism measure of a
    completed walk (module docstring; None for any other run).  ``strides``: the right-leg
    strides analysed (the summary's ``strides_analysed``, the strides R is computed over).
    """

    status: str
    cause: str
    time_walked: float
    duration: float
    distance: float
    steps: int
    speed: float | None
    cot: dict[str, float | None] = field(default_factory=lambda: dict.fromkeys(MET_MODELS))
    r: dict[str, float | None] = field(default_factory=lambda: dict.fromkeys(JOINTS))
    r_mean: float | None = None
    strides: int = 0
    mechanism: float | None = None
    mechanism_penalty: float | None = None
    shape_penalty: float | None = None

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Metrics:
        return cls(**d)

    @classmethod
    def failed(cls, status: str, cause: str, duration: float) -> Metrics:
        """Metrics of a run that produced no usable result (error, timed out, crashed)."""
        if status not in STATUSES:
            raise ValueError(f"status {status!r} not in {STATUSES}")
        return cls(status=status, cause=cause, time_walked=0.0, duration=float(duration), distance=0.0, steps=0,
                   speed=None)


def _num(v) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _guarded(f, res, t_from: float) -> float | None:
    try:
        return _num(f(res, t_from))
    except Exception:  # a measurement that fails is unmeasured, not a failed walk
        return None


def mechanism_measure(res, shape_weight: float = 0.0) -> dict[str, float | None]:
    """``{"mechanism", "mechanism_penalty", "shape_penalty"}`` of a completed run over its second
    half (from ``res.t[len(res.t) // 2]``, as the walk search measures); all None for any
    other run, and a part None where its measurement raised (the walk's other measures stand)."""
    from neuromech.mechanisms import mechanism_penalty, shape_penalty

    if str(res.status) != "completed" or len(res.t) < 2:
        return dict.fromkeys(("mechanism", "mechanism_penalty", "shape_penalty"))
    t_from = float(res.t[len(res.t) // 2])
    mech, shape = (_guarded(f, res, t_from) for f in (mechanism_penalty, shape_penalty))
    shape_term = 0.0 if shape_weight == 0 else None if shape is None else shape_weight * shape
    total = None if mech is None or shape_term is None else mech + shape_term
    return {"mechanism": total, "mechanism_penalty": mech, "shape_penalty": shape}


def angle_r_mean(correlations: dict | None) -> float | None:
    """Mean R (eq. 14) of the ankle, knee and hip angles of a :func:`neuromech.metrics.correlations`
    result; None when one is missing or not finite."""
    r = [_num((correlations or {}).get(f"angle_{j}")) for j in JOINTS]
    return None if any(v is None for v in r) else float(np.mean(r))


def user_reference(path: str | None):
    """The user's reference data of a cost's ``reference`` (parsed once per process), or None."""
    if path is None:
        return None
    from neuromech.reference_data import read_reference_csv

    if path not in _USER_REFERENCES:
        _USER_REFERENCES[path] = read_reference_csv(path)
    return _USER_REFERENCES[path]


_USER_REFERENCES: dict = {}


def r_after(res, t_from: float, reference: str | None = None) -> float | None:
    """:func:`angle_r_mean` of the right leg's strides from the heel strikes at or after ``t_from``
    (s), against the shipped data or a user's ``reference`` CSV; None without two heel strikes or
    when the correlation cannot be computed."""
    try:
        hs = _metrics.gait_events(res)["r"].heel_strike
        hs = hs[hs >= t_from]
        ref = user_reference(reference)
        return angle_r_mean(_metrics.correlations(res, hs, ref)) if hs.size >= 2 else None
    except Exception:  # a run too short or too broken to correlate has no R
        return None


def metrics_from_result(res, duration: float, shape_weight: float = 0.0, reference: str | None = None) -> Metrics:
    """:class:`Metrics` of a finished :class:`neuromech.runner.SimResult` (``shape_weight``:
    of the mechanism measure, see :func:`mechanism_measure`; ``reference``: a user's reference
    CSV for R, default the shipped data)."""
    status = str(res.status)
    if status == "infeasible_start":
        return Metrics.failed(status, str(res.cause), duration)
    s = _metrics.summarize(res, user_reference(reference))
    r = {j: _num((s.get("R") or {}).get(f"angle_{j}")) for j in JOINTS}
    r_mean = angle_r_mean(s.get("R"))
    cot = {m: _num((s.get("cot_J_per_N_m") or {}).get(m)) for m in MET_MODELS}
    return Metrics(status=str(status), cause=str(res.cause), time_walked=float(res.t_end), duration=float(duration),
                   distance=_num(s["distance_m"]) or 0.0, steps=int(_metrics.steps(res)),
                   speed=_num(s.get("speed_m_s")),
                   cot=cot, r=r, r_mean=r_mean, strides=int(s.get("strides_analysed") or 0),
                   **mechanism_measure(res, shape_weight))


def evaluate(p: np.ndarray, duration: float = 20.0, cfg=None, timeout: float | None = None,
             shape_weight: float = 0.0) -> Metrics:
    """Simulate ``duration`` s with the full parameter vector ``p`` (``neuromech.params``
    order) under ``cfg`` (a :class:`neuromech.walker.SimConfig`, default the default step) and
    measure it.  ``timeout``: the simulator's own wall-clock limit (s, checked between chunks;
    the result is then "timed_out" with what was simulated; machine-dependent, so the search
    leaves it off and relies on the backends' kill timeout for hung runs).  ``shape_weight``:
    of the mechanism measure (:func:`mechanism_measure`).  Never raises for a
    bad parameter set: a failure is an "error" status."""
    from neuromech.runner import simulate

    try:
        kw = {} if timeout is None else {"timeout": timeout}
        res = simulate(np.asarray(p, float), duration, cfg, **kw)
        return metrics_from_result(res, duration, shape_weight)
    except Exception as exc:  # a failed evaluation is a result, not a crash of the search
        return Metrics.failed("error", f"{type(exc).__name__}: {exc}", duration)


def warm_up(cfg=None) -> None:
    """Load the compiled walker and body and parse the reference data (once per process)."""
    from eom.body import load_body
    from neuromech.reference_data import load_reference
    from neuromech.walker import SimConfig, load_walker

    load_walker(cfg or SimConfig())
    load_body()
    for name in ("winter1991", "dorschky2019"):
        load_reference(name)


# ----------------------------------------------------------------------------- trials and runs


@dataclass(frozen=True)
class Trial:
    """One simulation of a design, a robustness check's conditions.

    ``body``: a shipped participant (``"WBDS01"``, ``"p01"``), a participant TOML, ``"nominal"``,
    or None for the problem's own participant; ``speed``: the initial forward speed (m/s) of
    :func:`neuromech.runner.initial_state`, or None for the simulator's checked default start;
    ``dt``: the step (s); ``duration``: simulated time (s), None for the cost's; ``pushes``:
    ``(at, duration, fx, fy)`` pushes on the trunk (s, s, N, N), ``slope_deg`` a uniform slope and
    ``ground`` the ``(x, height)`` knots (m, m) of a ground profile, e.g. a step
    (:mod:`neuromech.environment`), so a cost can count the falls of perturbed runs as the paper
    counts falls (issue 18).  Records are kept every :data:`RECORD_DT` whatever the step."""

    body: str | None = None
    speed: float | None = None
    dt: float = 5e-4
    duration: float | None = None
    pushes: tuple[tuple[float, float, float, float], ...] = ()
    slope_deg: float = 0.0
    ground: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:  # pushes and knots as tuples (a JSON round trip gives lists)
        object.__setattr__(self, "pushes", tuple(tuple(float(v) for v in u) for u in self.pushes))
        object.__setattr__(self, "ground", tuple(tuple(float(v) for v in u) for u in self.ground))

    def perturbations(self):
        """The trial's :class:`neuromech.environment.Perturbations`, or None on quiet level ground."""
        if not self.pushes and self.slope_deg == 0.0 and not self.ground:
            return None
        from neuromech.environment import Ground, Perturbations, Push

        ground = Ground(*zip(*self.ground)) if self.ground else None
        return Perturbations(pushes=tuple(Push(*u) for u in self.pushes), ground=ground, slope_deg=self.slope_deg)

    def config(self):
        """The :class:`neuromech.walker.SimConfig` of the trial."""
        from neuromech.walker import SimConfig

        return SimConfig(dt=self.dt, substeps=max(1, round(RECORD_DT / self.dt)))


class Run:
    """One finished trial: its :class:`Metrics` and, when it simulated, its records ``res`` (a
    :class:`neuromech.runner.SimResult`), with the measures of :mod:`optim.terms` computed once.

    Steady walk: the second half of the record, from ``res.t[len(res.t) // 2]`` (as the mechanism
    measure).  Every measure is None when the run has no records or cannot define it."""

    def __init__(self, trial: Trial, metrics: Metrics, res=None, reference: str | None = None) -> None:
        self.trial, self.metrics, self.res, self.reference = trial, metrics, res, reference
        self._penalties: dict = {}

    @property
    def completed(self) -> bool:
        return self.metrics.completed

    @cached_property
    def _half(self) -> int | None:
        return None if self.res is None or len(self.res.t) < 2 else len(self.res.t) // 2

    @cached_property
    def steady_from(self) -> float | None:
        """Start (s) of the steady walk."""
        return None if self._half is None else float(self.res.t[self._half])

    @cached_property
    def steady_speed(self) -> float | None:
        """Forward hip speed (m/s) over the steady walk."""
        if self._half is None:
            return None
        try:
            return _num(_metrics.speed_after(self.res, self.steady_from))
        except ValueError:  # a run of two samples: nothing after its second half's start
            return None

    @cached_property
    def steady_cot(self) -> float | None:
        """Net COT (J/(N m), eq. 13, Krishnaswamy) over the steady walk
        (:func:`neuromech.metrics.cost_of_transport`); None below its shortest distance."""
        if self._half is None:
            return None
        try:
            return _num(_metrics.cost_of_transport(self.res, MET_MODELS[0], self._half, len(self.res.t) - 1))
        except (ValueError, ZeroDivisionError, FloatingPointError):
            return None

    @cached_property
    def steady_r(self) -> float | None:
        """Mean joint-angle R over the strides of the steady walk (:func:`r_after`)."""
        return None if self._half is None else r_after(self.res, self.steady_from, self.reference)

    @cached_property
    def whole_r(self) -> float | None:
        """Mean joint-angle R over every stride of the record (:func:`r_after` from 0)."""
        return None if self.res is None else r_after(self.res, 0.0, self.reference)

    def penalty(self, name: str, **kw) -> float | None:
        """:func:`neuromech.mechanisms.mechanism_penalty` (``name = "mechanism"``),
        ``shape_penalty`` (``"shape"``) or ``human_penalty`` (``"human"``) over the steady walk, with
        keyword arguments ``kw``."""
        from neuromech import mechanisms

        key = (name, tuple(sorted((k, repr(v)) for k, v in kw.items())))
        if key not in self._penalties:
            f = {"mechanism": mechanisms.mechanism_penalty, "shape": mechanisms.shape_penalty,
                 "human": mechanisms.human_penalty}[name]
            self._penalties[key] = None if self._half is None else _guarded(lambda r, t: f(r, t, **kw), self.res,
                                                                            self.steady_from)
        return self._penalties[key]

    def human_measure(self, name: str) -> float | None:
        """One of :func:`neuromech.mechanisms.human_measures_of` over the steady walk (e.g.
        ``"peak_grf_bw"``); None where it cannot be measured."""
        from neuromech import mechanisms

        if "human_measures" not in self._penalties:
            m = None
            if self._half is not None:
                try:
                    m = mechanisms.human_measures_of(self.res, self.steady_from)
                except Exception:  # a measurement that fails is unmeasured, not a failed walk
                    m = None
            self._penalties["human_measures"] = m
        m = self._penalties["human_measures"]
        return None if m is None else _num(m.get(name))

    def summary(self) -> dict:
        """JSON-ready facts of the run (stored with the evaluation)."""
        m = self.metrics
        return {"body": self.trial.body, "speed0": self.trial.speed, "dt": self.trial.dt, "duration": m.duration,
                "status": m.status, "cause": m.cause, "time_walked": m.time_walked, "speed": m.speed,
                "cot": m.cot.get(MET_MODELS[0]), "r_mean": m.r_mean, "mechanism": m.mechanism}


def run_trial(p: np.ndarray, trial: Trial, duration: float, shape_weight: float = 0.0,
              reference: str | None = None) -> Run:
    """Simulate ``trial`` of the full parameter vector ``p`` for ``duration`` s (the trial's own
    duration when it has one) and measure it, R against ``reference`` (a user's CSV; default the
    shipped data); never raises for a bad parameter set (a failure is an "error" status without
    records)."""
    from neuromech.runner import initial_state, simulate

    duration = trial.duration or duration
    try:
        cfg = trial.config()
        x0 = None if trial.speed is None else initial_state(p, cfg, speed=trial.speed)
        res = simulate(np.asarray(p, float), duration, cfg, x0=x0, perturbations=trial.perturbations())
        return Run(trial, metrics_from_result(res, duration, shape_weight, reference), res, reference)
    except Exception as exc:  # a failed evaluation is a result, not a crash of the search
        return Run(trial, Metrics.failed("error", f"{type(exc).__name__}: {exc}", duration))
