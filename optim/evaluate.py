"""One evaluation: parameters -> :class:`Metrics` (pure: no file I/O, no plotting, no clock).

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
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

#: every status a :class:`Metrics` may carry (the first five are the simulator's)
STATUSES: tuple[str, ...] = ("completed", "fell", "blew_up", "infeasible_start", "timed_out", "error", "crashed")
#: metabolic models of the summary (``neuromech.metrics.MET_MODELS``), eq. 13 is the first
MET_MODELS: tuple[str, ...] = ("krishnaswamy2011", "umberger2003", "bhargava2004")
JOINTS: tuple[str, ...] = ("ankle", "knee", "hip")


@dataclass(frozen=True)
class Metrics:
    """Outcome and measures of one simulation (SI units; ``None`` where not measurable).

    ``cot``: net cost of transport (J/(N m)) per metabolic model (None below 0.1 m walked);
    ``r``: maximum cross-correlation of the right leg's mean ankle, knee and hip angle cycle
    with Winter (1991) (None with fewer than two analysed strides); ``r_mean`` their mean.
    ``mechanism``, ``mechanism_penalty``, ``shape_penalty``: the mechanism measure of a
    completed walk (module docstring; None for any other run).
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


def metrics_from_result(res, duration: float, shape_weight: float = 0.0) -> Metrics:
    """:class:`Metrics` of a finished :class:`neuromech.runner.SimResult` (``shape_weight``:
    of the mechanism measure, see :func:`mechanism_measure`)."""
    from neuromech import metrics

    status = str(res.status)
    if status == "infeasible_start":
        return Metrics.failed(status, str(res.cause), duration)
    s = metrics.summarize(res)
    r_all = s.get("R") or {}
    r = {j: _num(r_all.get(f"angle_{j}")) for j in JOINTS}
    r_mean = float(np.mean(list(r.values()))) if all(v is not None for v in r.values()) else None
    cot = {m: _num((s.get("cot_J_per_N_m") or {}).get(m)) for m in MET_MODELS}
    return Metrics(status=str(status), cause=str(res.cause), time_walked=float(res.t_end), duration=float(duration),
                   distance=_num(s["distance_m"]) or 0.0, steps=int(metrics.steps(res)), speed=_num(s.get("speed_m_s")),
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
