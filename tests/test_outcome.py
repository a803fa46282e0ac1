"""Issue 7: every run ends with a truthful status and cause, checked on every state block and
output at the step where it happens, trimmed to the requested duration.

Bad cases are built explicitly (hand-made initial states, parameter values that cannot start,
corrupted records), never by relying on when the nominal walker falls."""

import math

import numpy as np
import pytest

import neuromech.runner as sim
from neuromech import muscle
from neuromech.outcome import FALL_PITCH, STATUSES, SampleChecker, Status, check_initial_state
from neuromech.params import PARAM_INDEX, nominal_params, with_values
from neuromech.runner import SimResult, initial_state, simulate, start_state
from neuromech.walker import SimConfig, load_walker, output_layout, state_layout

CFG = SimConfig()
L = state_layout(CFG)
YL = output_layout()


@pytest.fixture(scope="module")
def walker():
    return load_walker(CFG)


@pytest.fixture(scope="module")
def tipping_x0():
    """A hand-made start: HAT pitched 55 deg forward and rotating on at 4 rad/s, so the
    pitch passes 60 deg within a few tens of ms whatever the controller does."""
    x0 = initial_state(nominal_params(), CFG)
    x0[L["q"].start + 2] = math.radians(55.0)
    x0[L["qd"].start + 2] = 4.0
    return x0


def test_status_constants_and_fell_property():
    assert STATUSES == ("completed", "fell", "blew_up", "infeasible_start", "timed_out")
    assert sim.Status is Status and Status.FELL == "fell" and str(Status.BLEW_UP) == "blew_up"
    r = SimResult(t=np.zeros(1), X=np.zeros((1, 1)), Y=np.zeros((1, 1)), status=Status.FELL, cause="x", t_end=0.0,
                  cfg=CFG, p=nominal_params())
    assert r.fell
    r.status = "blew_up"
    assert not r.fell


def test_a_fall_is_found_at_the_step_where_it_happens(walker, tipping_x0):
    p = nominal_params()
    res = simulate(p, 1.0, CFG, x0=tipping_x0)
    assert res.status == "fell" and res.fell and "HAT pitch" in res.cause
    assert res.t_end == res.t[-1] and res.t_end < 0.5
    n = round(res.t_end / CFG.dt)
    assert res.t_end == pytest.approx(n * CFG.dt, abs=1e-12)  # on the step, not only the 5 ms grid
    # reference: one step at a time from the same start
    x, first = tipping_x0.copy(), None
    for k in range(1, n + 1):
        x = np.array(walker["step"](x, p)).ravel()
        if first is None and abs(x[L["q"].start + 2]) > FALL_PITCH:
            first = k
    assert first == n
    assert abs(res.x("pitch")[-1]) > FALL_PITCH and np.all(np.abs(res.x("pitch")[:-1]) <= FALL_PITCH)


def test_a_fall_after_the_requested_duration_is_not_a_fall(walker, tipping_x0):
    p = nominal_params()
    fell = simulate(p, 1.0, CFG, x0=tipping_x0)
    assert fell.status == "fell"
    before = fell.t_end - 3 * CFG.dt  # inside the last 5-ms sample: the old check scanned the whole chunk
    res = simulate(p, before, CFG, x0=tipping_x0)
    assert res.status == "completed" and not res.fell and res.cause == "completed"
    assert res.t_end == pytest.approx(before) and res.t[-1] <= before + 1e-12
    assert np.all(np.abs(res.x("pitch")) <= FALL_PITCH)
    again = simulate(p, fell.t_end, CFG, x0=tipping_x0)
    assert again.status == "fell" and again.t_end == pytest.approx(fell.t_end)


def test_a_short_duration_ends_exactly_at_the_duration(walker):
    res = simulate(nominal_params(), 0.001, CFG)
    assert res.status == "completed" and res.t_end == 0.001
    assert list(res.t) == pytest.approx([0.0, 0.001])


def test_parameters_without_a_feasible_start_are_an_infeasible_start(walker):
    # a hip extensor of 2 cm at its reference angle 1.5 rad is negative at any walking hip angle
    p = with_values(nominal_params(), {"HE_l_opt": 0.01, "HE_l_slack": 0.01, "r_HE_hip": 0.2, "ref_HE": 1.5})
    x, why = start_state(p, CFG)
    assert why is not None and "HE" in why
    res = simulate(p, 2.0, CFG)
    assert res.status == "infeasible_start" and not res.fell and res.t_end == 0.0 and len(res.t) == 1
    assert "HE" in res.cause


def test_the_issue_example_is_not_reported_as_a_fall_or_a_walk_with_a_hidden_muscle_state(walker):
    # issue 7: {"r_HE_hip": 0.18, "ref_HE": 1.42} started the HE fibre at -0.10 m and was "a fall"
    p = with_values(nominal_params(), {"r_HE_hip": 0.18, "ref_HE": 1.42})
    x0, why = start_state(p, CFG)
    res = simulate(p, 2.0, CFG)
    if why is not None:
        assert res.status == "infeasible_start" and res.cause == why
    else:  # the initial pose changed and the start is feasible: then every sample is checked
        assert res.status in STATUSES
    if res.status in ("completed", "fell"):
        ok = res if res.status == "completed" else SimResult(**{**res.__dict__, "t": res.t[:-1], "X": res.X[:-1],
                                                                "Y": res.Y[:-1]})
        assert SampleChecker(p, CFG).first(ok.t, ok.X, ok.Y) is None


@pytest.mark.parametrize("block,k,value,words", [
    ("lce_r", 1, -0.1, "negative fibre length lce_HE_r"),
    ("lce_l", 0, 1.0, "fibre length lce_APF_l"),
    ("act_l", 2, 1.5, "activation act_HF_l"),
    ("q", 4, np.nan, "non-finite"),
])
def test_a_hand_made_initial_state_with_an_impossible_value_is_an_infeasible_start(walker, block, k, value, words):
    p = nominal_params()
    x0 = initial_state(p, CFG)
    x0[L[block].start + k] = value
    assert check_initial_state(x0, p, CFG, equilibrium=False) is not None
    res = simulate(p, 1.0, CFG, x0=x0)
    assert res.status == "infeasible_start" and words in res.cause and res.t_end == 0.0


def test_the_nominal_start_is_feasible_and_in_isometric_equilibrium():
    p = nominal_params()
    x, why = start_state(p, CFG)
    assert why is None
    assert check_initial_state(x, p, CFG) is None
    # out of equilibrium: a fibre 20 % longer than its isometric length
    x[L["lce_r"].start] *= 1.2
    assert "equilibrium" in check_initial_state(x, p, CFG)
    assert check_initial_state(x, p, CFG, equilibrium=False) is None


# --- every state block and output is checked, at the sample where it goes wrong --------------

@pytest.fixture(scope="module")
def short_run(walker):
    res = simulate(nominal_params(), 0.2, CFG)
    assert res.status == "completed"
    return res


def _x(name):
    return "x", L.element_names.index(name)


def _y(name):
    return "y", YL.element_names.index(name)


CORRUPTIONS = [
    (_x("lce_HE_r"), -0.05, "negative fibre length lce_HE_r"),
    (_x("lce_APF_l"), 10.0, "fibre length lce_APF_l"),
    (_x("act_HF_r"), 1.2, "activation act_HF_r"),
    (_x("act_APF_l"), -0.3, "activation act_APF_l"),
    (_x("clutch_mode_KE_r"), 3.0, "clutch_mode_KE_r"),
    (_x("fsm_knee_l"), 7.0, "fsm_knee_l"),
    (_x("foot_loaded_r"), 0.5, "foot_loaded_r"),
    (_x("anchor_heel_r"), np.inf, "non-finite state anchor_heel_r"),
    (_x("knee_l_d"), 80.0, "runaway velocity knee_l_d"),
    (_x("knee_r"), 4.0, "joint angle knee_r"),
    (_x("y"), 50.0, "runaway hip height"),
    (_x("E_met_kr_APF_r"), 3e292, "runaway energy accumulator E_met_kr_APF_r"),
    (_y("vce_HE_r"), 1e295, "runaway fibre velocity vce_HE_r"),
    (_y("force_HF_l"), 7e54, "runaway force force_HF_l"),
    (_y("grf_ball_y_r"), np.nan, "non-finite output grf_ball_y_r"),
    (_y("stim_APF_r"), 1.5, "stimulation stim_APF_r"),
    (_y("lmtu_HE_l"), -0.01, "negative muscle-tendon length lmtu_HE_l"),
    (_y("tau_knee_r"), 1e9, "runaway torque tau_knee_r"),
    (_y("P_met_um"), 3e292, "runaway power P_met_um"),
    (_y("E_kinetic"), 1e12, "runaway energy E_kinetic"),
    (_x("y"), 0.1, "hip too low"),
    (_x("pitch"), 1.2, "HAT pitch beyond 60 deg"),
]


@pytest.mark.parametrize("where,value,words", CORRUPTIONS, ids=[c[2] for c in CORRUPTIONS])
def test_the_checker_finds_a_bad_value_in_any_block_at_its_sample(short_run, where, value, words):
    which, col = where
    X, Y = short_run.X.copy(), short_run.Y.copy()
    i = 23
    (X if which == "x" else Y)[i:, col] = value
    checker = SampleChecker(short_run.p, CFG)
    assert checker.first(short_run.t, short_run.X, short_run.Y) is None
    v = checker.first(short_run.t, X, Y)
    assert v is not None and v.index == i and words in v.cause
    assert v.status == ("fell" if words.startswith(("hip too low", "HAT")) else "blew_up")


def test_a_blow_up_inside_a_chunk_ends_the_run_at_that_sample(walker, monkeypatch):
    """The chunk is corrupted after 0.1 s (a hidden muscle state): the run is blew_up at that
    sample, not a fall later, and its cause names the state."""
    real = dict(walker)
    col = L.element_names.index("lce_HE_l")

    def chunk(x, p):
        X, Y = (np.array(a) for a in real["chunk"](x, p))
        if X[L["time"].start, 0] < 0.05:
            X[col, 20:] = -0.1
        return X, Y

    monkeypatch.setattr(sim, "load_walker", lambda cfg, backend="auto": {**real, "chunk": chunk})
    res = simulate(nominal_params(), 2.0, CFG)
    assert res.status == "blew_up" and not res.fell and "lce_HE_l" in res.cause
    assert res.t_end == pytest.approx(21 * CFG.record_dt) and res.t[-1] == res.t_end
    assert res.x("lce_HE_l")[-1] == -0.1 and np.all(res.x("lce_HE_l")[:-1] > 0)


def test_a_wall_clock_limit_ends_the_run_as_timed_out(walker):
    res = simulate(nominal_params(), 20.0, CFG, timeout=1e-9)
    assert res.status == "timed_out" and "wall-clock" in res.cause and res.t_end == res.t[-1] < 20.0


def test_records_stay_inside_the_duration_and_time_increases(walker):
    for d in (0.0123, 0.5, 0.731):
        res = simulate(nominal_params(), d, CFG)
        assert res.t[-1] <= d + 1e-12 and np.all(np.diff(res.t) > 0)
        if res.status == "completed":
            assert res.t_end == d or res.t_end == pytest.approx(d, abs=CFG.dt)


def test_simulate_names_every_wrong_argument():
    p = nominal_params()
    for bad in ("1.0", None, [1.0], {"d": 1}, 1j, True, math.nan, math.inf, 0.0, -1.0, 1e9):
        with pytest.raises(ValueError, match="duration"):
            simulate(p, bad)
    for bad in ("x", -1.0, math.nan, [1]):
        with pytest.raises(ValueError, match="timeout"):
            simulate(p, 1.0, timeout=bad)
    with pytest.raises(ValueError, match="backend"):
        simulate(p, 1.0, backend="gpu")
    with pytest.raises(ValueError, match="cfg"):
        simulate(p, 1.0, cfg={"dt": 1e-3})
    with pytest.raises(ValueError, match="x0"):
        simulate(p, 1.0, x0=["a"] * L.size)
    with pytest.raises(ValueError, match="x0"):
        simulate(p, 1.0, x0=np.zeros(3))
    q = list(p)
    q[PARAM_INDEX["hat_Kp"]] = "abc"
    with pytest.raises(ValueError, match="hat_Kp"):
        simulate(q, 1.0)


def test_muscle_range_constants_used_by_the_checks_match_the_fibre_step():
    # the checker's fibre range is the clamp of the integrator's fibre step
    hp = muscle.HillParams(f_max=1000.0, l_opt=0.1, v_max=10.0, l_slack=0.2, k_se=1e5)
    assert muscle.fibre_length_step(0.001, 0.5, 0.25, 5e-4, hp) >= muscle.L_NORM_MIN * 0.1 - 1e-12
    assert muscle.fibre_length_step(1.0, 0.5, 0.25, 5e-4, hp) <= muscle.L_NORM_MAX * 0.1 + 1e-12
