"""The report's energetics: the works integrated every step inside the compiled model agree
with the same works computed afterwards from power traces recorded every step (two
independent implementations of the power formulas: walker.mechanical_powers in the step vs
metrics.unit_powers), exactly with the same quadrature and within 5 % with the piecewise-linear
quadrature of gait.cycle_work; the accumulated metabolic energy against the trapezoid rule on the
recorded metabolic powers (the cross-checks of the one implementation of COT and Table III in
neuromech.metrics)."""

import numpy as np
import pytest

from neuromech import gait, metrics
from neuromech.params import nominal_params
from neuromech.runner import simulate
from neuromech.walker import SimConfig

STRIDES = np.array([0.2, 0.7, 1.2, 1.7])


@pytest.fixture(scope="module")
def every_step():
    # record every step so the traces resolve the spiky spring power
    return simulate(nominal_params(), 1.8, SimConfig(substeps=1, n_record=200))


def test_fibre_and_elastic_work_match_between_step_accumulators_and_traces(every_step):
    r = every_step
    e = metrics.energetics(r, STRIDES)
    fibre, elastic, _ = metrics.unit_powers(r)
    w = e["fibre_work"]
    assert w["FibPos_J"] > 1.0 and w["ElaPos_J"] > 1.0  # the walker really does work in these windows
    # the same quadrature (rectangles, one per step) on the traces: the power formulas agree
    i0, i1 = (int(np.searchsorted(r.t, s)) for s in (STRIDES[0], STRIDES[-1]))
    n, dt = len(STRIDES) - 1, r.cfg.dt

    def rect(traces, sign):
        return sum(float(np.sum(np.clip(sign * p[i0:i1], 0, None))) for p in traces.values()) * dt / n

    assert w["FibPos_J"] == pytest.approx(rect(fibre, 1), rel=1e-9)
    assert w["FibNeg_J"] == pytest.approx(-rect(fibre, -1), rel=1e-9)
    assert w["ElaPos_J"] == pytest.approx(rect(elastic, 1), rel=1e-9)
    # and the piecewise-linear quadrature (zero crossings located) on the traces is close
    fib = [gait.cycle_work(r.t, p, STRIDES) for p in fibre.values()]
    ela = [gait.cycle_work(r.t, p, STRIDES) for p in elastic.values()]
    assert w["FibPos_J"] == pytest.approx(sum(c[0] for c in fib), rel=0.05)
    assert w["FibNeg_J"] == pytest.approx(sum(c[1] for c in fib), rel=0.05)
    assert w["ElaPos_J"] == pytest.approx(sum(c[0] for c in ela), rel=0.05)
    assert w["FibNet"] == pytest.approx(w["FibPos"] + w["FibNeg"], rel=1e-12)
    assert 0.0 <= e["recovery_percent"] <= 100.0
    assert set(e["energy_transfer"]) == {"AKP->knee", "KHP->hip", "KHA->hip"}
    assert e["efficiency"]["eta20"] > 0


def test_metabolic_energy_paths_agree_for_the_papers_model(every_step):
    r = every_step
    i1 = len(r.t) - 1
    acc = metrics.metabolic_energy(r, "krishnaswamy2011", 0, i1)
    p = sum(r.y(n) for n in r.y_names if n.startswith("P_met_kr_"))
    trap = float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(r.t)))
    assert acc == pytest.approx(trap, rel=0.01)
    assert metrics.metabolic_energy(r, "umberger2003", 0, i1) > 0


def test_cost_of_transport_of_the_summary_against_the_trapezoid_rule_on_recorded_power(nominal_walk):
    """The one COT implementation (accumulated every step) against the former second one (the
    trapezoid rule on the metabolic power recorded every 5 ms), over the summary's strides."""
    r = nominal_walk
    cot = metrics.summarize(r)["cot_J_per_N_m"]["krishnaswamy2011"]
    hs = metrics.gait_events(r)["r"].heel_strike[2:]
    i0, i1 = (int(np.searchsorted(r.t, t)) for t in (hs[0], hs[-1]))
    assert cot == metrics.cost_of_transport(r, "krishnaswamy2011", i0, i1)
    p = sum(r.y(n) for n in r.y_names if n.startswith("P_met_kr_"))
    x = r.x("x")
    trap = float(np.trapezoid(p[i0:i1 + 1], r.t[i0:i1 + 1])) / (metrics.body_weight(r.p) * (x[i1] - x[i0]))
    assert cot == pytest.approx(trap, rel=0.01)
    with pytest.raises(ValueError, match="distance"):
        metrics.cost_of_transport(r, "krishnaswamy2011", i0, i0)
