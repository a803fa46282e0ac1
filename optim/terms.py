"""The named terms a cost is built from: each a small function of one finished trial (a
:class:`optim.evaluate.Run`: its :class:`~optim.evaluate.Metrics` and records) and the cost's
settings (:class:`optim.cost.Cost`), registered here by name.  A cost description
(:mod:`optim.cost`) weights and sums them; the scenario file names them.

Adding a term is a few lines::

    @term("peak_grf_bw")
    def peak_grf_bw(run: Run, cost: Cost) -> float:
        \"\"\"Peak vertical GRF of the right foot (body weights).\"\"\"
        ...

The paper's (Endo & Herr 2014, Section II-E; :mod:`optim.objectives`):

* ``eq12``: eq. 12, a completed walk's net COT, a fall ``FALL_BASE`` + its fall term;
* ``eq14``: eq. 14, ``1 - mean R`` of the joint angles against Winter (1991);
* ``staged_band``: the staged speed-band (and optional mechanism) constraint, ``<= 0`` feasible.

The walk search's (the steady walk: the second half of the record; see :class:`~optim.evaluate.Run`):

* ``band``: distance (m/s) of the steady speed outside the cost's band;
* ``cot``: the steady net COT (J/(N m)), at most ``COT_CAP``;
* ``one_minus_r``: ``1 - R`` over the strides of the steady walk (1 without two);
* ``mechanism``, ``shape``: :func:`neuromech.mechanisms.mechanism_penalty` and ``shape_penalty``
  over the steady walk (0 when the paper's gait cycle and the human stance shape are there; 2
  where unmeasurable), with the cost's stride range and penalty weights;
* ``human``: :func:`neuromech.mechanisms.human_penalty` over the steady walk (COT, peak GRF, trunk
  pitch, hip angle, ankle vs hip work against issue 15's human targets; 10 where unmeasurable);
* ``grf``: how far (BW) the median peak vertical GRF lies above issue 15's 1.5 body weights (3
  where unmeasurable);
* ``hip_offset``: how far (degrees) the mean hip angle lies beyond 5 degrees of Winter's (30
  where unmeasurable);
* ``hip_over_ankle``: how much more positive work per stride (J/kg) the hip does than the ankle
  (0 when the ankle propels; 3 where unmeasurable);
* ``tendon``: how far the Hill units' tendons stretch beyond the 10 % strain at F_max a human
  tendon survives (:data:`neuromech.params.TENDON_STRAIN_MAX`; 0 for human tendons);

and of a run that did not complete:

* ``short``: the fraction of the duration it did not walk, ``1 - t/T``;
* ``fall_band``: distance (m/s) of its mean speed ``d/t`` outside the band, at most 1;
* ``one_minus_r_all``: ``1 - R`` over all its strides (1 without two).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from optim import objectives as paper

if TYPE_CHECKING:
    from optim.cost import Cost
    from optim.evaluate import Run

TermFunction = Callable[["Run", "Cost"], float]

#: every term by name
TERMS: dict[str, TermFunction] = {}


def term(name: str) -> Callable[[TermFunction], TermFunction]:
    """Register ``f(run, cost) -> float`` as the term ``name``."""
    def register(f: TermFunction) -> TermFunction:
        if name in TERMS:
            raise ValueError(f"term {name!r} is registered twice")
        TERMS[name] = f
        return f
    return register


def band_distance(v: float | None, band: tuple[float, float]) -> float:
    """Distance (m/s) of speed ``v`` outside ``band`` (0 inside; the band's width plus its lower
    end for an unmeasured speed, as for standing still)."""
    if v is None or not math.isfinite(v):
        v = 0.0
    return max(0.0, band[0] - v) + max(0.0, v - band[1])


# ----------------------------------------------------------------------------- the paper's


@term("eq12")
def eq12(run: Run, cost: Cost) -> float:
    return paper.cost_eq12(run.metrics)


@term("eq14")
def eq14(run: Run, cost: Cost) -> float:
    return paper.cost_eq14(run.metrics)


@term("staged_band")
def staged_band(run: Run, cost: Cost) -> float:
    return paper.constraint(run.metrics, cost.band, cost.mechanism_max)


# ----------------------------------------------------------------------------- a completed walk's


@term("band")
def band(run: Run, cost: Cost) -> float:
    return band_distance(run.steady_speed, cost.band)


@term("cot")
def cot(run: Run, cost: Cost) -> float:
    c = run.steady_cot
    return paper.COT_CAP if c is None else min(c, paper.COT_CAP)


@term("one_minus_r")
def one_minus_r(run: Run, cost: Cost) -> float:
    return 1.0 - (run.steady_r or 0.0)


@term("mechanism")
def mechanism(run: Run, cost: Cost) -> float:
    p = run.penalty("mechanism", **({"weights": dict(cost.mechanism_weights)} if cost.mechanism_weights else {}))
    return 2.0 if p is None else p


@term("shape")
def shape(run: Run, cost: Cost) -> float:
    kw = {"weights": dict(cost.shape_weights)} if cost.shape_weights else {}
    p = run.penalty("shape", stride_s=cost.stride_s, **kw)
    return 2.0 if p is None else p


@term("human")
def human(run: Run, cost: Cost) -> float:
    """:func:`neuromech.mechanisms.human_penalty` over the steady walk: 0 when it spends energy,
    propels itself and loads the ground like a person (issue 15's targets); 10 where unmeasurable."""
    p = run.penalty("human")
    return 10.0 if p is None else p


def _beyond_human_target(run: Run, name: str, unmeasured: float) -> float:
    """:func:`neuromech.mechanisms.target_excess` of the steady walk's measure ``name``;
    ``unmeasured`` where it cannot be measured."""
    from neuromech.mechanisms import target_excess

    v = run.human_measure(name)
    return unmeasured if v is None else target_excess(name, v)


@term("grf")
def grf(run: Run, cost: Cost) -> float:
    """How far (body weights) the median peak vertical GRF per stride of the steady walk lies above
    issue 15's human limit (:data:`neuromech.mechanisms.HUMAN_TARGETS`, 1.5 BW): 0 at or below it,
    3 where unmeasurable."""
    return _beyond_human_target(run, "peak_grf_bw", 3.0)


@term("hip_offset")
def hip_offset(run: Run, cost: Cost) -> float:
    """How far (degrees) the steady walk's mean hip angle lies beyond issue 15's 5 degrees of Winter's
    mean (:data:`neuromech.mechanisms.HUMAN_TARGETS`): 0 within it, 30 where unmeasurable."""
    return _beyond_human_target(run, "hip_mean_abs_diff_deg", 30.0)


@term("hip_over_ankle")
def hip_over_ankle(run: Run, cost: Cost) -> float:
    """How much more positive work per stride (J/kg) the hip does than the ankle over the steady
    walk (issue 15: the ankle, not the hip, propels): 0 when the ankle does at least as much, 3
    where unmeasurable."""
    return _beyond_human_target(run, "hip_minus_ankle_work_J_per_kg", 3.0)


@term("tendon")
def tendon(run: Run, cost: Cost) -> float:
    """How far the Hill units' tendons stretch beyond what a human tendon survives at F_max:
    the sum over APF, HE, HF of ``strain / TENDON_STRAIN_MAX - 1`` where positive, each at most 3
    (:func:`neuromech.params.tendon_strain_at_fmax`); 0 for human tendons, 9 without records."""
    from neuromech.params import TENDON_STRAIN_MAX, tendon_strain_at_fmax

    if run.res is None:
        return 9.0
    return sum(min(3.0, max(0.0, e / TENDON_STRAIN_MAX - 1.0)) for e in tendon_strain_at_fmax(run.res.p).values())


# ----------------------------------------------------------------------------- a fall's


@term("short")
def short(run: Run, cost: Cost) -> float:
    m = run.metrics
    return 1.0 - m.time_walked / m.duration if m.duration > 0 else 1.0


@term("fall_band")
def fall_band(run: Run, cost: Cost) -> float:
    m = run.metrics
    v = m.distance / m.time_walked if m.time_walked > 0 and math.isfinite(m.distance) else 0.0
    return min(band_distance(v, cost.band), 1.0)


@term("one_minus_r_all")
def one_minus_r_all(run: Run, cost: Cost) -> float:
    return 1.0 - (run.whole_r or 0.0)
