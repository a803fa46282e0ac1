"""The cost description: named terms registered in one place, objectives of walks and falls,
the robustness trials (worst case, stop at the first fall), the perturbation term, the design
space's perturbations; all on fake runs (no simulation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from optim import terms
from optim.cost import Cost, Objective, Perturbation, evaluate_cost, paper_cost, walk_search_cost, weighted
from optim.evaluate import JOINTS, MET_MODELS, Metrics, Run, Trial
from optim.space import Scaling, perturbations


def metrics(status: str = "completed", t: float = 20.0, speed: float | None = 1.3, cot: float = 0.5,
            r: float | None = 0.9) -> Metrics:
    return Metrics(status=status, cause=status, time_walked=t, duration=20.0, distance=(speed or 0.0) * t, steps=30,
                   speed=speed, cot=dict.fromkeys(MET_MODELS, cot), r=dict.fromkeys(JOINTS, r), r_mean=r)


def fake_simulator(outcomes: dict[Trial, Metrics], seen: list | None = None):
    """``simulate(u, trial)``: the given outcome of each trial (a perturbed design walks)."""
    def simulate(u: np.ndarray, trial: Trial) -> Run:
        if seen is not None:
            seen.append(trial)
        return Run(trial, outcomes.get(trial, metrics()))
    return simulate


@pytest.fixture
def registered_term():
    """A term added as a user would: a few lines, then usable by name."""
    @terms.term("test_speed_squared")
    def speed_squared(run: Run, cost: Cost) -> float:
        """Square of the summary speed (m^2/s^2)."""
        return (run.metrics.speed or 0.0) ** 2

    yield "test_speed_squared"
    del terms.TERMS["test_speed_squared"]


def test_a_registered_term_is_weighted_by_name_in_an_objective(registered_term: str) -> None:
    cost = Cost(objectives=(Objective.of({"walk": {registered_term: 2.0, "eq14": 1.0}}),))
    ev = evaluate_cost(cost, np.zeros(28), fake_simulator({}))
    assert ev.F[0] == pytest.approx(2.0 * 1.3**2 + (1.0 - 0.9))
    with pytest.raises(ValueError, match="registered twice"):
        terms.term(registered_term)(lambda run, cost: 0.0)


def test_an_unknown_term_is_refused_by_name_with_the_registered_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown term\(s\) \['no_such_term'\].*eq12"):
        weighted({"no_such_term": 1.0})
    with pytest.raises(ValueError, match="walk"):
        Objective.of({"fall": {"short": 1.0}})


def test_walks_are_capped_and_falls_start_at_the_base() -> None:
    obj = Objective(walk=weighted({"eq12": 10.0}), fall=weighted({"short": 2.0}), walk_cap=2.9, fall_base=3.0)
    cost = Cost(objectives=(obj,))
    walk = Run(Trial(), metrics(cot=0.1))
    assert obj.value(walk, cost) == pytest.approx(1.0)
    assert obj.value(Run(Trial(), metrics(cot=5.0)), cost) == 2.9
    fell = Run(Trial(), metrics(status="fell", t=5.0))
    assert obj.value(fell, cost) == pytest.approx(3.0 + 2.0 * 0.75)


def test_a_term_of_weight_zero_is_not_measured() -> None:
    def boom(run, cost):
        raise AssertionError("measured")

    terms.TERMS["test_boom"] = boom
    try:
        cost = Cost(objectives=(Objective(walk=weighted({"eq14": 1.0, "test_boom": 0.0})),))
        assert evaluate_cost(cost, np.zeros(28), fake_simulator({})).F[0] == pytest.approx(0.1)
    finally:
        del terms.TERMS["test_boom"]


def test_trials_run_in_order_until_one_falls_and_each_objective_is_its_worst() -> None:
    a, b, c = Trial(speed=1.25), Trial(speed=1.4), Trial(dt=2.5e-4)
    cost = Cost(objectives=(Objective.of("eq12"), Objective.of("eq14")), trials=(a, b, c))
    seen: list = []
    ev = evaluate_cost(cost, np.zeros(28), fake_simulator({a: metrics(cot=0.4, r=0.7), b: metrics(cot=0.6, r=0.95)},
                                                          seen))
    assert seen == [a, b, c] and ev.walks
    assert ev.F[0] == pytest.approx(0.6) and ev.F[1] == pytest.approx(0.3)
    seen.clear()
    ev = evaluate_cost(cost, np.zeros(28), fake_simulator({b: metrics(status="fell", t=3.0)}, seen))
    assert seen == [a, b] and not ev.walks and ev.F[0] > 11.0


def test_perturbation_term_only_adds_cost_and_only_when_every_trial_walked() -> None:
    base = walk_search_cost()
    pert = walk_search_cost(perturb=Perturbation(sigma=0.2, n=3, weight=0.5))
    u = np.full(28, 0.5)
    calls: list = []

    def simulate(x: np.ndarray, trial: Trial) -> Run:
        calls.append(x)
        perturbed = not np.array_equal(x, u)
        return Run(trial, metrics(status="fell", t=10.0) if perturbed and len(calls) == 2 else metrics())

    ev0 = evaluate_cost(base, u, fake_simulator({}))
    ev = evaluate_cost(pert, u, simulate)
    assert len(ev.perturbed) == 3 and len(calls) == 4
    excess = np.mean([max(pert.objectives[0].value(r, pert) - ev0.F[0], 0.0) for r in ev.perturbed])
    assert excess > 0 and ev.F[0] == pytest.approx(ev0.F[0] + 0.5 * excess)
    fell = evaluate_cost(pert, u, fake_simulator({Trial(speed=1.3): metrics(status="fell", t=2.0)}))
    assert fell.perturbed == []


def test_perturbations_are_reproducible_per_design_and_differ_between_designs() -> None:
    u = Scaling().encode(Scaling().decode(np.full(28, 0.4)))
    a = perturbations(u, 0.01, 3)
    assert a.shape == (3, 28) and np.array_equal(a, perturbations(u, 0.01, 3))
    other = u.copy()
    other[0] += 1e-9
    assert not np.allclose(perturbations(other, 0.01, 3) - other, a - u)
    d = perturbations(np.full(28, 0.5), 0.01, 200) - 0.5
    assert 0.008 < d.std() < 0.012
    assert perturbations(np.zeros(28), 0.1, 5).min() >= 0.0


def test_a_cost_round_trips_through_json() -> None:
    import json

    for cost in (paper_cost(mechanism_max=0.2, shape_weight=1.0),
                 walk_search_cost(bodies=("nominal", "p01"), speeds=(1.25, 1.4), robust_dt=2.5e-4, stride_s=None,
                                  perturb=Perturbation(0.01, 2, 0.5), extra_trials=(Trial(duration=40.0),))):
        assert Cost.from_json(json.loads(json.dumps(cost.as_json()))) == cost
        assert hash(cost) == hash(Cost.from_json(cost.as_json()))


def test_the_paper_cost_is_eq12_eq14_and_the_staged_band() -> None:
    from optim.objectives import objectives

    cost = paper_cost(mechanism_max=0.2)
    for m in (metrics(), metrics(speed=1.0), metrics(status="fell", t=4.0), metrics(status="blew_up", t=1.0)):
        ev = evaluate_cost(cost, np.zeros(28), lambda u, trial, m=m: Run(trial, m))
        F, G = objectives(m, mechanism_max=0.2)
        assert list(ev.F) == list(F) and list(ev.G) == list(G)
    assert not math.isinf(cost.duration)


def test_the_penalties_part_weights_are_data_a_cost_may_override() -> None:
    from neuromech import mechanisms as M
    from neuromech.params import nominal_params, with_values
    from neuromech.runner import simulate

    # the nominal set with a lower soleus length threshold: it walks, length feedback beyond the paper's
    res = simulate(with_values(nominal_params(), {"APF_l_thr": 0.5}), 12.0)
    t_from = float(res.t[len(res.t) // 2])
    for f, defaults in ((M.mechanism_penalty, M.MECHANISM_WEIGHTS), (M.shape_penalty, M.SHAPE_WEIGHTS)):
        assert f(res, t_from, weights=dict(defaults)) == f(res, t_from) > 0
        assert f(res, t_from, weights=dict.fromkeys(defaults, 0.0)) == 0.0
        doubled = f(res, t_from, weights={k: 2 * v for k, v in defaults.items()})
        assert doubled == pytest.approx(2 * f(res, t_from))
        with pytest.raises(ValueError, match="no_such_part"):
            f(res, t_from, weights={"no_such_part": 1.0})
    run = Run(Trial(), metrics(), res)
    cost = Cost(objectives=(Objective.of("mechanism"),), mechanism_weights=(("early_force", 0.0),))
    assert terms.TERMS["mechanism"](run, cost) == run.penalty("mechanism", weights={"early_force": 0.0})


def test_a_mean_cost_runs_every_trial_and_averages_where_the_worst_stops_at_the_first_fall() -> None:
    trials = (Trial(speed=1.3), Trial(speed=1.25), Trial(speed=1.4))
    obj = Objective(walk=weighted({"eq12": 10.0}), fall=weighted({"short": 2.0}), walk_cap=2.9, fall_base=3.0)
    outcomes = {trials[0]: metrics(cot=0.1), trials[1]: metrics(status="fell", t=5.0), trials[2]: metrics(cot=0.2)}
    seen: list = []
    worst = evaluate_cost(Cost(objectives=(obj,), trials=trials), np.zeros(28), fake_simulator(outcomes, seen))
    assert seen == list(trials[:2]) and worst.F[0] == pytest.approx(3.0 + 2.0 * 0.75)
    seen.clear()
    mean_cost = Cost(objectives=(obj,), trials=trials, combine="mean")
    mean = evaluate_cost(mean_cost, np.zeros(28), fake_simulator(outcomes, seen))
    assert seen == list(trials) and not mean.walks
    assert mean.F[0] == pytest.approx((1.0 + 3.0 + 2.0 * 0.75 + 2.0) / 3)
    assert Cost.from_json(mean_cost.as_json()) == mean_cost and mean_cost.as_json()["combine"] == "mean"
    assert "combine" not in Cost(objectives=(obj,)).as_json()          # stored as before the field
    with pytest.raises(ValueError, match="combine"):
        Cost(objectives=(obj,), combine="best")
