"""The search problem: eq. 12 ordering, eq. 14, the staged speed-band constraint (and why the
constraint on walkers alone starves the search), the optional mechanism constraint, the
parameter scaling, the evaluation."""

import math

import numpy as np
import pytest

from optim.evaluate import JOINTS, MET_MODELS, Metrics, evaluate
from optim.objectives import COT_CAP, FALL_BASE, SPEED_BAND, constraint, cost_eq12, cost_eq14, objectives
from optim.problem import Context, ProblemSpec, WalkingProblem
from optim.space import Scaling

T = 20.0


def walk(cot=0.3, speed=1.3, r=0.9, status="completed", t=T, d=26.0, n=36, mechanism=None) -> Metrics:
    return Metrics(status=status, cause="completed" if status == "completed" else "hip too low", time_walked=t,
                   duration=T, distance=d, steps=n, speed=speed,
                   cot=dict(zip(MET_MODELS, (cot, cot, cot))), r=dict.fromkeys(JOINTS, r),
                   r_mean=None if r is None else r, strides=8, mechanism=mechanism)


def test_any_fall_costs_more_than_any_completed_walk() -> None:
    rng = np.random.default_rng(0)
    completed = [walk(cot=c, speed=s) for c, s in zip(rng.uniform(-1, 1e3, 200), rng.uniform(0, 3, 200))]
    completed += [walk(cot=None), walk(cot=float(COT_CAP) * 100)]
    falls = [walk(status=st, t=t, d=d, n=int(n)) for st, t, d, n in
             zip(rng.choice(["fell", "blew_up", "infeasible_start", "timed_out", "error", "crashed"], 200),
                 rng.uniform(0, T, 200), rng.uniform(-5, 1e3, 200), rng.integers(0, 500, 200))]
    falls.append(walk(status="fell", t=T - 1e-9, d=1e4, n=10**4))  # a fall at the very end, far, many steps
    worst_walk = max(cost_eq12(m) for m in completed)
    best_fall = min(cost_eq12(m) for m in falls)
    assert worst_walk <= COT_CAP < FALL_BASE <= best_fall
    assert max(cost_eq12(m) for m in falls) <= FALL_BASE + 1.0


def test_fall_cost_rewards_time_distance_and_steps() -> None:
    base = walk(status="fell", t=2.0, d=2.0, n=3)
    assert cost_eq12(walk(status="fell", t=4.0, d=2.0, n=3)) < cost_eq12(base)
    assert cost_eq12(walk(status="fell", t=2.0, d=4.0, n=3)) < cost_eq12(base)
    assert cost_eq12(walk(status="fell", t=2.0, d=2.0, n=6)) < cost_eq12(base)
    # a blow-up earns nothing for what it covered before
    assert cost_eq12(walk(status="blew_up", t=19.0, d=20.0, n=30)) == FALL_BASE + 1.0


def test_completed_walk_costs_its_cot_and_eq14() -> None:
    m = walk(cot=0.31, r=0.8)
    assert cost_eq12(m) == pytest.approx(0.31)
    assert cost_eq14(m) == pytest.approx(0.2)
    assert cost_eq14(walk(r=None)) == 1.0


def test_staged_constraint() -> None:
    assert constraint(walk(speed=1.25)) == 0.0
    assert constraint(walk(speed=SPEED_BAND[0])) == 0.0 and constraint(walk(speed=SPEED_BAND[1])) == 0.0
    near, far = constraint(walk(speed=1.1)), constraint(walk(speed=0.5))
    assert 0.0 < near < far < 1.0
    assert 0.0 < constraint(walk(speed=1.5)) < 1.0
    f1, f2 = constraint(walk(status="fell", t=10, d=10, n=15)), constraint(walk(status="fell", t=1, d=1, n=1))
    assert 1.0 <= f1 < f2 <= 2.0


def test_walker_constraint_alone_drops_walkers() -> None:
    """Three fallers and one walker just outside the band, two survive.  With the band as a
    constraint on completed walks only, fallers are feasible and the walker is dropped; with the
    staged constraint the walker survives (with the best faller)."""
    from pymoo.core.population import Population
    from pymoo.core.problem import Problem
    from pymoo.operators.survival.rank_and_crowding import RankAndCrowding

    ms = [walk(status="fell", t=3, d=3, n=4), walk(status="fell", t=2, d=2, n=3), walk(status="fell", t=1, d=1, n=1),
          walk(speed=1.15, cot=0.4)]

    def survivors(G):
        F = np.array([[cost_eq12(m), cost_eq14(m)] for m in ms])
        pop = Population.new(X=np.arange(len(ms), dtype=float)[:, None], F=F, G=np.array(G, float)[:, None])
        prob = Problem(n_var=1, n_obj=2, n_ieq_constr=1, xl=0.0, xu=10.0)
        out = RankAndCrowding().do(prob, pop, n_survive=2, random_state=np.random.default_rng(0))
        return sorted(int(x) for x in out.get("X")[:, 0])

    walkers_only = [0.0 if not m.completed else max(SPEED_BAND[0] - m.speed, m.speed - SPEED_BAND[1], 0) for m in ms]
    assert 3 not in survivors(walkers_only)
    assert survivors([constraint(m) for m in ms]) == [0, 3]


def test_the_design_space_is_the_unit_cube_log_scaled_where_a_decade_or_more() -> None:
    from neuromech.params import OPTIMISED, optimised_bounds

    s = Scaling()
    lo, hi = optimised_bounds()
    logged = {n for n, flag in zip(OPTIMISED, s.log) if flag}
    assert {"APF_k", "HE_k", "HF_k", "AD_k", "AKP_k", "KE_k", "KF_k", "KHP_k", "KHA_k", "lig_k",
            "APF_f_max", "APF_l_opt"} == logged
    assert np.array_equal(s.xl, np.zeros(28)) and np.array_equal(s.xu, np.ones(28))
    assert np.allclose(s.decode(s.xl), lo) and np.allclose(s.decode(s.xu), hi)
    x = np.random.default_rng(1).uniform(s.xl, s.xu)
    assert np.allclose(s.encode(s.decode(x)), x)
    k = OPTIMISED.index("APF_k")  # log-scaled: the geometric mean of the bounds sits at 0.5
    assert s.decode(np.full(28, 0.5))[k] == pytest.approx(np.sqrt(lo[k] * hi[k]))
    assert len(OPTIMISED) == WalkingProblem(ProblemSpec()).n_var == 28


def test_participant_and_fixed_values_enter_the_base() -> None:
    from eom.participant import body_params, load_participant, participant_file
    from neuromech.params import PARAM_INDEX

    ctx = Context(ProblemSpec(participant="WBDS18", fixed=(("ankle_Kd", 0.7),)))
    body = body_params(load_participant(participant_file("WBDS18")))
    assert np.array_equal(ctx.base[: len(body)], body)
    assert ctx.base[PARAM_INDEX["ankle_Kd"]] == 0.7
    x = ctx.scaling.encode(ctx.base[ctx.index])
    assert np.allclose(ctx.params(x), ctx.base)


def test_evaluate_is_a_pure_measurement() -> None:
    from neuromech.params import nominal_params

    p = nominal_params()
    a, b = evaluate(p, 0.6), evaluate(p, 0.6)
    assert a == b
    assert a.status in ("completed", "fell") and a.duration == 0.6 and 0 < a.time_walked <= 0.6
    assert set(a.cot) == set(MET_MODELS) and set(a.r) == set(JOINTS)
    F, G = objectives(a)
    assert F.shape == (2,) and G.shape == (1,) and all(math.isfinite(v) for v in (*F, *G))
    bad = evaluate(np.zeros(3), 0.6)
    assert bad.status == "error" and "shape" in bad.cause


def test_metrics_are_the_reports_measures() -> None:
    from neuromech import metrics
    from neuromech.params import nominal_params
    from neuromech.runner import simulate
    from optim.evaluate import metrics_from_result

    res = simulate(nominal_params(), 0.6)
    s = metrics.summarize(res)
    m = metrics_from_result(res, 0.6)
    assert m.status == str(res.status) and m.cause == res.cause and m.time_walked == res.t_end
    assert m.distance == s["distance_m"] and m.speed == s["speed_m_s"] and m.steps == metrics.steps(res)
    assert m.cot == {k: s["cot_J_per_N_m"][k] for k in MET_MODELS}


def _speed_only_constraint(m: Metrics) -> float:
    """The staged constraint as it was before the mechanism constraint existed (a copy)."""
    from optim.objectives import fall_term

    if not m.completed:
        return 1.0 + fall_term(m)
    if m.speed is None or not math.isfinite(m.speed):
        return 1.0 - 1e-9
    err = max(SPEED_BAND[0] - m.speed, m.speed - SPEED_BAND[1], 0.0)
    return err / (err + 0.1)


def _population(n: int = 300, seed: int = 0) -> list[Metrics]:
    rng = np.random.default_rng(seed)
    ms = [walk(speed=float(v), mechanism=float(mm)) for v, mm in zip(rng.uniform(0.0, 3.0, n), rng.uniform(0, 3, n))]
    ms += [walk(speed=float(v), mechanism=float(mm))
           for v, mm in zip(rng.uniform(*SPEED_BAND, n), rng.uniform(0, 1, n))]
    ms += [walk(speed=None, mechanism=0.0), walk(speed=1.25, mechanism=None), walk(speed=None, mechanism=None),
           walk(speed=1.25, mechanism=1e12), walk(speed=1e6, mechanism=1e12)]
    ms += [walk(status=st, t=float(t), d=float(d), n=int(k), mechanism=None) for st, t, d, k in
           zip(rng.choice(["fell", "blew_up", "timed_out", "error", "crashed"], n), rng.uniform(0, T, n),
               rng.uniform(0, 30, n), rng.integers(0, 40, n))]
    return ms


def test_without_mechanism_max_the_constraint_is_unchanged() -> None:
    """mechanism_max unset: every G equals the speed-only staged constraint bit for bit, whatever
    the recorded mechanism measure, through constraint(), objectives() and the known values."""
    for m in _population():
        old = _speed_only_constraint(m)
        assert constraint(m) == old and constraint(m, SPEED_BAND, None) == old
        assert objectives(m)[1][0] == old and objectives(m, SPEED_BAND, None)[1][0] == old
    assert constraint(walk(speed=1.1, mechanism=5.0)) == pytest.approx(0.5)
    assert constraint(walk(speed=1.25, mechanism=5.0)) == 0.0
    assert constraint(walk(speed=None)) == 1.0 - 1e-9


def test_band_walk_over_the_mechanism_limit_violates_in_the_open_unit_interval() -> None:
    from optim.objectives import M_ERR_SCALE

    lim = 0.2
    assert constraint(walk(speed=1.25, mechanism=0.1), mechanism_max=lim) == 0.0
    assert constraint(walk(speed=1.25, mechanism=lim), mechanism_max=lim) == 0.0
    over = [constraint(walk(speed=1.25, mechanism=lim + e), mechanism_max=lim) for e in (1e-3, 0.05, 0.3, 2.0, 1e6)]
    assert all(0.0 < g < 1.0 for g in over) and over == sorted(over) and len(set(over)) == len(over)
    assert over[2] == pytest.approx(0.3 / (0.3 + M_ERR_SCALE))
    assert 0.0 < constraint(walk(speed=1.25, mechanism=None), mechanism_max=lim) < 1.0   # unmeasured
    assert constraint(walk(speed=1.25, mechanism=0.0), mechanism_max=0.0) == 0.0
    # the exact formula: G = a + b - a b for a walk outside the band and over the limit
    a = constraint(walk(speed=1.1, mechanism=0.0), mechanism_max=lim)
    b = constraint(walk(speed=1.25, mechanism=0.5), mechanism_max=lim)
    both = constraint(walk(speed=1.1, mechanism=0.5), mechanism_max=lim)
    assert a == pytest.approx(0.5) and both == pytest.approx(a + b - a * b) and max(a, b) < both < 1.0


def test_mechanism_constraint_ranks_conforming_then_any_violation_then_fallers() -> None:
    lim = 0.3
    ms = _population(seed=1)
    G = [constraint(m, mechanism_max=lim) for m in ms]
    for m, g in zip(ms, G):
        conforming = m.completed and m.speed is not None and SPEED_BAND[0] <= m.speed <= SPEED_BAND[1] \
            and m.mechanism is not None and m.mechanism <= lim
        if conforming:
            assert g == 0.0
        elif m.completed:
            assert 0.0 < g < 1.0, m
            assert g >= _speed_only_constraint(m)  # a mechanism violation never helps
        else:
            assert 1.0 <= g <= 2.0 and g == _speed_only_constraint(m)
    assert max(g for m, g in zip(ms, G) if m.completed) < min(g for m, g in zip(ms, G) if not m.completed)


def test_mechanism_measure_recorded_for_completed_walks_only(nominal_walk) -> None:
    import dataclasses

    from neuromech.mechanisms import mechanism_penalty, shape_penalty
    from optim.evaluate import metrics_from_result

    res = nominal_walk
    t_from = res.t[len(res.t) // 2]
    mech, shape = mechanism_penalty(res, t_from), shape_penalty(res, t_from)
    m = metrics_from_result(res, 20.0, shape_weight=0.5)
    assert m.mechanism_penalty == mech and m.shape_penalty == shape
    assert m.mechanism == pytest.approx(mech + 0.5 * shape)
    assert metrics_from_result(res, 20.0).mechanism == mech
    fell = metrics_from_result(dataclasses.replace(res, status="fell"), 20.0)
    assert fell.mechanism is None and fell.mechanism_penalty is None and fell.shape_penalty is None
    assert Metrics.failed("crashed", "x", 20.0).mechanism is None
    assert Metrics.from_dict(m.as_dict()) == m


def test_spec_mechanism_fields_reach_the_evaluation(monkeypatch) -> None:
    """evaluate_point passes shape_weight to the evaluation and mechanism_max to the constraint;
    record_for_failure keeps a failure a faller."""
    import optim.problem as problem
    from optim.cost import paper_cost
    from optim.evaluate import Run

    seen = {}

    def fake(p, trial, duration, shape_weight=0.0):
        seen["shape_weight"] = shape_weight
        return Run(trial, walk(speed=1.25, mechanism=0.5))

    monkeypatch.setattr(problem, "run_trial", fake)
    x = Scaling().xl
    off = problem.evaluate_point(ProblemSpec(cost=paper_cost(duration=1.0)), x)
    assert off["G"][0] == 0.0 and off["metrics"]["mechanism"] == 0.5 and seen["shape_weight"] == 0.0
    on = problem.evaluate_point(ProblemSpec(cost=paper_cost(duration=1.0, mechanism_max=0.2, shape_weight=2.0)), x)
    assert 0.0 < on["G"][0] < 1.0 and seen["shape_weight"] == 2.0
    failed = problem.record_for_failure(ProblemSpec(cost=paper_cost(duration=1.0, mechanism_max=0.2)), "crashed", "x")
    assert failed["G"][0] == 2.0 and failed["metrics"]["mechanism"] is None
