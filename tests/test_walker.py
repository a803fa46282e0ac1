"""The closed-loop walker: compiled step = VM step, exact delays, clutch energy return,
state-machine sequences, parameter validation and blow-ups ending as falls."""

import casadi as ca
import numpy as np
import pytest

from neuromech import clutch, delay, fsm
from neuromech.params import N_PARAMS, PARAM_NAMES, nominal_params, validate, with_values
from neuromech.runner import initial_state, simulate
from neuromech.walker import SimConfig, load_walker, state_layout, step_function

CFG = SimConfig()


@pytest.fixture(scope="module")
def walker():
    return load_walker(CFG)


def _trajectory(step, x, p, n):
    xs = [x]
    for _ in range(n):
        xs.append(np.array(step(xs[-1], p)).ravel())
    return np.array(xs)


def test_compiled_step_equals_the_casadi_vm_step(walker):
    p = nominal_params()
    vm = step_function(CFG)
    assert walker["step"].is_a("External") and not vm.is_a("External")
    X = _trajectory(walker["step"], initial_state(p, CFG), p, 300)
    for x in X[::50]:
        a, b = np.array(walker["step"](x, p)).ravel(), np.array(vm(x, p)).ravel()
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def test_chunk_equals_repeated_steps(walker):
    p = nominal_params()
    x0 = initial_state(p, CFG)
    Xc, _ = walker["chunk"](x0, p)
    X = _trajectory(walker["step"], x0, p, CFG.substeps * 3)
    for k in range(3):
        np.testing.assert_allclose(np.array(Xc[:, k]).ravel(), X[CFG.substeps * (k + 1)], rtol=1e-10, atol=1e-10)


def test_shift_register_delays_a_signal_exactly_by_n_steps():
    n = 7
    buf, s = ca.SX.sym("b", n), ca.SX.sym("s")
    f = ca.Function("f", [buf, s], [delay.delayed(buf, s), delay.push(buf, s)])
    signal = np.sin(0.3 * np.arange(60)) + 0.01 * np.arange(60)
    b = np.zeros(n)
    out = []
    for v in signal:
        d, b = f(b, v)
        out.append(float(d))
        b = np.array(b).ravel()
    np.testing.assert_array_equal(np.array(out)[n:], signal[:-n])
    assert delay.delay_steps(0.02, 5e-4) == 40
    with pytest.raises(ValueError, match="multiple"):
        delay.delay_steps(0.0202, 5e-4)


def test_walker_pitch_buffer_holds_the_pitch_of_exactly_n_hip_steps_ago(walker):
    p = nominal_params()
    L = state_layout(CFG)
    X = _trajectory(walker["step"], initial_state(p, CFG), p, 40)
    n = CFG.n_hip
    pitch = X[:, L["q"].start + 2]
    delayed = X[:, L["buf_pitch"].start]
    np.testing.assert_array_equal(delayed[n:], pitch[:-n])


def test_clutch_returns_the_energy_it_stored():
    k = 5e4
    t = np.linspace(0.0, 1.0, 20001)
    length = 0.01 * np.sin(np.pi * t) ** 2 + 0.002  # stretch and return to the start
    mode, lock = clutch.FREE, 0.0
    forces, modes = [], []
    for i, l in enumerate(length):
        f = float(clutch.clutch_force(mode, lock, l, k))
        forces.append(f)
        modes.append(mode)
        m1, l1 = clutch.clutch_update(mode, lock, l, 1.0 if i == 0 else 0.0, 1.0)
        mode, lock = float(m1), float(l1)
    forces = np.array(forces)
    dl = np.diff(length)
    fmid = 0.5 * (forces[1:] + forces[:-1])
    half = len(t) // 2
    stored = np.sum(fmid[:half] * dl[:half])
    returned = -np.sum(fmid[half:] * dl[half:])
    assert stored == pytest.approx(0.5 * k * 0.01**2, rel=1e-6)
    assert returned == pytest.approx(stored, rel=1e-6)
    assert modes[1] == clutch.ENGAGED and max(modes) == clutch.LOADED and mode == clutch.FREE
    assert forces.min() >= 0.0


def test_clutch_engaged_but_never_stretched_is_released_with_its_state():
    m, lk = clutch.clutch_update(clutch.FREE, 0.0, 0.05, 1.0, 1.0)
    assert float(m) == clutch.ENGAGED and float(lk) == 0.05
    m2, _ = clutch.clutch_update(float(m), float(lk), 0.04, 0.0, 0.0)  # shortened, state over
    assert float(m2) == clutch.FREE


def _run_fsm(events):
    a, k, h, flexed = 3.0, 4.0, 2.0, 0.0
    contact = 0.0
    seq = []
    for ev in events:
        e = {"hs": 0, "ff": 0, "to": 0, "mf": 0, "me": 0, "below": 0, **ev}
        contact = 1.0 if e["hs"] else (0.0 if e["to"] else contact)
        a = float(fsm.ankle_next(a, e["hs"], e["ff"], e["to"]))
        k, flexed = (float(v) for v in fsm.knee_next(k, flexed, e["hs"], e["to"], e["mf"], e["me"], e["below"],
                                                     contact))
        h = float(fsm.hip_next(h, e["ff"], e["to"]))
        seq.append((a, k, h))
    return seq


def test_state_machines_follow_the_gait_cycle_of_fig2():
    seq = _run_fsm([{"hs": 1}, {"ff": 1}, {"mf": 1}, {"to": 1}, {"mf": 1}, {"below": 1}, {"me": 1}, {"hs": 1}])
    assert seq == [(1, 1, 2), (2, 1, 1), (2, 2, 1), (3, 3, 2), (3, 3, 2), (3, 4, 2), (3, 1, 2), (1, 1, 2)]


def test_knee_stance_flexion_event_needs_foot_contact():
    # knee back in state 1 after maximum swing extension, foot still in the air: a knee that
    # flexes and extends again (a "maximum flexion") must not engage AKP (state 2)
    seq = _run_fsm([{"hs": 1}, {"ff": 1}, {"mf": 1}, {"to": 1}, {"mf": 1}, {"below": 1}, {"me": 1}, {"mf": 1}])
    assert seq[-1] == (3, 1, 2)
    seq = _run_fsm([{"hs": 1}, {"mf": 1}])
    assert seq[-1][1] == 2


def test_early_swing_touchdown_is_a_scuff_not_a_heel_strike():
    dt, debounce, swing_min = 5e-4, 0.02, 0.2
    loaded, off, swing = 1.0, 0.0, 0.0
    # stance, toe off, a 10 ms scuff 0.1 s into swing, the landing 0.45 s into swing
    raw = [1] * 100 + [0] * 200 + [1] * 20 + [0] * 680 + [1] * 50
    hs_steps, to_steps = [], []
    for k, r in enumerate(raw):
        hs, to, loaded, off, swing = (float(v) for v in fsm.foot_contact(loaded, off, swing, r > 0, dt, debounce,
                                                                        swing_min))
        if hs:
            hs_steps.append(k)
        if to:
            to_steps.append(k)
    assert to_steps == [100 + round(debounce / dt) - 1]
    assert hs_steps == [1000]


def test_touchdown_still_loaded_when_the_minimum_swing_ends_is_a_heel_strike():
    dt = 5e-4
    loaded, off, swing = 0.0, 1.0, 0.0
    hs_steps = []
    for k in range(600):
        hs, _, loaded, off, swing = (float(v) for v in fsm.foot_contact(loaded, off, swing, k >= 300, dt, 0.02, 0.2))
        if hs:
            hs_steps.append(k)
    assert hs_steps == [400]


def test_clutch_force_is_capped_at_f_max_and_releases_without_a_jump():
    k, f_max = 1e5, 800.0
    m, lk = clutch.clutch_update(clutch.FREE, 0.0, 0.0, 1.0, 1.0, k, f_max)
    # stretched 2 cm: k x 2 cm = 2000 N > f_max; the fibre yields, the spring holds f_max
    m, lk = clutch.clutch_update(float(m), float(lk), 0.02, 0.0, 1.0, k, f_max)
    assert float(clutch.clutch_force(m, lk, 0.02, k, f_max)) == pytest.approx(f_max)
    assert float(lk) == pytest.approx(0.02 - f_max / k)
    # shortening by f_max / k unloads it completely and releases it
    f = float(clutch.clutch_force(m, lk, 0.02 - f_max / k, k, f_max))
    assert f == pytest.approx(0.0, abs=1e-9)
    m2, _ = clutch.clutch_update(float(m), float(lk), 0.02 - f_max / k - 1e-6, 0.0, 1.0, k, f_max)
    assert float(m2) == clutch.FREE
    # engaged, stretched less than the load threshold, state over: released at <= 0.5 % f_max
    m, lk = clutch.clutch_update(clutch.FREE, 0.0, 0.0, 1.0, 1.0, k, f_max)
    m, lk = clutch.clutch_update(float(m), float(lk), 3e-5, 0.0, 1.0, k, f_max)
    assert float(m) == clutch.ENGAGED
    assert float(clutch.clutch_force(m, lk, 3e-5, k, f_max)) <= clutch.LOAD_EPS_FMAX * f_max
    m, lk = clutch.clutch_update(float(m), float(lk), 5e-5, 0.0, 1.0, k, f_max)
    assert float(m) == clutch.LOADED


def test_initial_state_starts_at_the_requested_speed_with_the_trailing_ball_at_rest():
    from eom.body import load_body
    from eom.params import N_BODY_PARAMS

    p = nominal_params()
    L = state_layout(CFG)
    body = load_body()
    for v in (1.0, 1.3, 1.6):
        x = initial_state(p, CFG, speed=v)
        q, qd = x[L["q"]], x[L["qd"]]
        assert qd[0] == pytest.approx(v)
        _, cvel = body["contact_points"](q, qd, p[:N_BODY_PARAMS])
        assert float(np.array(cvel).ravel()[6]) == pytest.approx(0.0, abs=1e-9)


def test_knee_waits_for_maximum_swing_flexion_before_state_4():
    seq = _run_fsm([{"hs": 1}, {"ff": 1}, {"mf": 1}, {"to": 1}, {"below": 1}])
    assert seq[-1][1] == 3


def test_bad_parameters_are_rejected_with_their_names():
    p = nominal_params()
    with pytest.raises(ValueError, match="shape"):
        validate(p[:-1])
    bad = with_values(p, {"APF_G_F": 7.0, "m_hat": -1.0})
    with pytest.raises(ValueError, match="APF_G_F.*allowed \\[0.0, 5.0\\]"):
        validate(bad)
    with pytest.raises(ValueError, match="m_hat"):
        validate(bad)
    with pytest.raises(ValueError, match="not_a_param"):
        with_values(p, {"not_a_param": 1.0})
    nan = p.copy()
    nan[PARAM_NAMES.index("hat_Kp")] = np.nan
    with pytest.raises(ValueError, match="hat_Kp"):
        simulate(nan, 1.0, CFG)
    assert len(p) == N_PARAMS


@pytest.mark.parametrize("field,value,cause", [("qd", 1e3, "runaway"), ("qd", np.nan, "non-finite")])
def test_a_blown_up_initial_state_is_an_infeasible_start_with_cause(walker, field, value, cause):
    p = nominal_params()
    x0 = initial_state(p, CFG)
    x0[state_layout(CFG)[field].start + 5] = value
    res = simulate(p, 2.0, CFG, x0=x0)
    assert res.status == "infeasible_start" and not res.fell and cause in res.cause
    assert res.t_end == 0.0


def test_metabolic_accumulator_matches_the_integral_of_recorded_power(walker):
    p = nominal_params()
    res = simulate(p, 0.5, CFG)
    total = sum(res.x(n) for n in res.x_names if n.startswith("E_met_kr_"))
    power = sum(res.y(n) for n in res.y_names if n.startswith("P_met_kr_"))
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(res.t))])
    assert total[-1] > 1.0
    assert integral[-1] == pytest.approx(total[-1], rel=0.05)


def test_foot_contact_ignores_bounces_shorter_than_the_debounce_time():
    dt, debounce = 5e-4, 0.02
    loaded, off, swing = 0.0, 1.0, 1.0
    raw = [0] * 10 + [1] * 100 + [0] * 20 + [1] * 100 + [0] * 60 + [1] * 10  # a 10 ms bounce, then a swing
    hs_steps, to_steps = [], []
    for k, r in enumerate(raw):
        hs, to, loaded, off, swing = (float(v) for v in fsm.foot_contact(loaded, off, swing, r > 0, dt, debounce))
        if hs:
            hs_steps.append(k)
        if to:
            to_steps.append(k)
    assert hs_steps == [10, 290]
    assert to_steps == [230 + round(debounce / dt) - 1]
