"""Issue 20, item 6: the status, its time and its cause, and the summary's heel-strike counts, do
not depend on the recording interval (``SimConfig.substeps``, ``--record-every``).

The compiled step checks every step (``walker.step_check``, the state's ``check`` block) and
counts the model's heel strikes (``heel_strikes_<leg>``); the runner steps through the interval
the flag points to.  Before, only recorded samples were checked: the walk below blew up between
5-ms samples (a 4-ms spike of the left ankle's velocity) and was reported as a fall 0.12 s later
at the default recording, and a 20-s walk had no heel strikes at --record-every 1000."""

import numpy as np
import pytest

import neuromech.runner as sim
from neuromech.metrics import gait_events, heel_strike_count, summarize
from neuromech.outcome import SampleChecker
from neuromech.params import nominal_params, with_values
from neuromech.runner import initial_state, simulate
from neuromech.walker import SimConfig, load_walker, state_layout

EVERY = (1, 10, 100, 1000)

#: session 7's nominal parameters (results/previous/nominal.json) with the 28 optimised ones each
#: changed by up to +-10 % (a random draw):
#: at dt = 0.5 ms this walker's left ankle spins beyond 50 rad/s at t = 1.8115 s for a few steps,
#: between the default 5-ms records, and its hip drops below the fall height at 1.933 s
SPIKE = {
    "APF_f_max": 2588.900236263234, "APF_l_opt": 0.025403709552886337, "APF_k": 161320.90058270138, "HE_k":
    1004657.6914756405, "HF_k": 53058.87772052178, "AD_k": 99050.52659486038, "AKP_k": 9901.43347211496, "KE_k":
    88014.1199318305, "KF_k": 138.83651674208497, "KHP_k": 16559.133714058822, "KHA_k": 8900.276658997449, "lig_k":
    36.666954123617806, "lig_angle": 0.2636814361944832, "APF_G_F": 4.601547613501988, "APF_G_V":
    3.3751954936391826, "APF_G_L": 3.181006869835385, "APF_F_thr": 0.0016937305657490974, "APF_l_thr":
    0.6852389483676085, "hat_Kp": 4.389816037501782, "hat_Kd": 0.5683167288661212, "hat_ref": 0.09404600004883996,
    "thigh_Kp": 4.186864697970324, "thigh_Kd": 0.919634818628233, "thigh_ref1": 1.5722239116860215, "thigh_retract":
    1.1537562813065003, "ankle_Kp": 18.802398081860943, "ankle_ref": -0.25450521679306554, "knee_ref":
    0.9814709941342467
}


def _cfg(every: int) -> SimConfig:
    # every step recorded with the chunk length another test compiles already
    return SimConfig(substeps=every, n_record=200) if every == 1 else SimConfig(substeps=every)


@pytest.fixture(scope="module")
def spike_p():
    from neuromech.inputs import load_params
    from tests._previous import PREVIOUS_NOMINAL

    return with_values(load_params(PREVIOUS_NOMINAL), SPIKE)


@pytest.fixture(scope="module")
def spike_every_step(spike_p):
    return simulate(spike_p, 2.5, _cfg(1))


def test_the_spike_lies_between_the_default_records(spike_p, spike_every_step):
    """What the sample checks alone saw: the records every 5 ms from before the spike pass every
    check until the fall, 0.12 s later."""
    ref = spike_every_step
    assert ref.status == "blew_up" and "runaway velocity ankle_l_d" in ref.cause
    assert ref.t_end == pytest.approx(1.8115, abs=1e-9)
    cfg = _cfg(10)
    L = state_layout(cfg)
    k = int(np.searchsorted(ref.t, 1.81 - 1e-9))
    assert ref.t[k] == pytest.approx(1.81)
    x = ref.X[k].copy()
    x[L["check"]] = 0.0
    X, Y = (np.array(a).T for a in load_walker(cfg)["chunk"](x, spike_p))
    t = 1.81 + cfg.record_dt * (1 + np.arange(len(X)))
    v = SampleChecker(spike_p, cfg).first(t, X, Y, t_prev=1.81, x_prev=x)
    assert v is not None and v.status == "fell" and t[v.index] > 1.9
    assert np.all(X[:, L["check"].start][t < 1.8115] == 0) and X[-1, L["check"].start] == 1.0  # the step saw it
    assert X[-1, L["check"].start + 1] == pytest.approx(1.8115, abs=1e-9)


@pytest.mark.parametrize("every", EVERY)
def test_status_time_and_cause_do_not_depend_on_the_recording_interval(spike_p, spike_every_step, every):
    ref = spike_every_step
    res = simulate(spike_p, 2.5, _cfg(every))
    assert (res.status, res.cause) == (ref.status, ref.cause)
    assert res.t_end == ref.t_end == res.t[-1]
    assert round(res.t_end / res.cfg.dt) == 3623  # on the 0.5-ms step, not on the recording grid
    np.testing.assert_array_equal(res.X[-1], ref.X[-1])  # the failing step's state, bit for bit


@pytest.fixture(scope="module")
def nominal_runs():
    return {every: simulate(nominal_params(), 20.0, _cfg(every)) for every in EVERY}


def test_heel_strike_counts_of_a_20_s_walk_do_not_depend_on_the_recording_interval(nominal_runs):
    counts = {e: (heel_strike_count(r, "r"), heel_strike_count(r, "l")) for e, r in nominal_runs.items()}
    assert all(r.completed and r.t_end == 20.0 for r in nominal_runs.values())
    assert set(counts.values()) == {(16, 15)}, counts  # the right one includes the start's touch-down
    # the events in the recorded GRFs agree at the default interval (less the start) and miss nearly
    # all at 0.5 s (a record that happens to fall just after a touch-down catches one)
    ev = gait_events(nominal_runs[10])
    assert (len(ev["r"].heel_strike), len(ev["l"].heel_strike)) == (15, 15)
    assert len(gait_events(nominal_runs[1000])["r"].heel_strike) <= 2
    s = summarize(nominal_runs[1000])
    assert (s["heel_strikes_right"], s["heel_strikes_left"]) == (16, 15)


def test_the_step_flags_the_step_that_fails_a_check(spike_p, spike_every_step):
    """The compiled step's flag (``check_flag``, ``check_time``) is set in the state after the
    first failing one, with its time, and kept; the state before it passes."""
    ref = spike_every_step
    cfg = ref.cfg
    L = state_layout(cfg)
    step = load_walker(cfg)["step"]
    flag = L["check"].start
    ok = np.array(step(ref.X[-2], spike_p)).ravel()
    bad = np.array(step(ref.X[-1], spike_p)).ravel()
    assert ok[flag] == 0.0 and (bad[flag], bad[flag + 1]) == (1.0, ref.X[-1, L["time"].start])
    later = np.array(step(bad, spike_p)).ravel()
    assert (later[flag], later[flag + 1]) == (bad[flag], bad[flag + 1])


def _x(name, cfg):
    return state_layout(cfg).element_names.index(name)


@pytest.mark.parametrize("name,value,flag", [
    ("ankle_l_d", 50.001, 1.0), ("ankle_l_d", -49.999, 0.0), ("knee_r", 3.2, 1.0), ("lce_HE_l", -0.01, 1.0),
    ("lce_APF_r", np.nan, 1.0), ("buf_apf_v_r[39]", np.inf, 1.0), ("y", 0.5, 2.0), ("y", 6.0, 1.0),
    ("pitch", 1.1, 2.0), ("pitch", -1.0, 0.0), ("x", np.inf, 1.0)])
def test_the_step_check_has_the_checker_s_thresholds(name, value, flag):
    """Hand-made states: the step's flag says what the sample checker says (1 blew up, 2 fell)."""
    cfg = SimConfig()
    p = nominal_params()
    fns = load_walker(cfg)
    x = initial_state(p, cfg)
    x[_x(name, cfg)] = value
    got = np.array(fns["step"](x, p)).ravel()[state_layout(cfg)["check"].start]
    v = SampleChecker(p, cfg).first(np.zeros(1), x[None], np.array(fns["outputs"](x, p)).T)
    assert got == flag and (v is None if flag == 0 else v.status == ("fell" if flag == 2 else "blew_up"))


def test_a_flag_the_checker_does_not_confirm_is_cleared_and_the_run_goes_on(monkeypatch):
    """The step's checks are a superset of the checker's: a flag that the step-by-step check does
    not confirm costs a refinement of that interval, never the run."""
    cfg = SimConfig()
    real = dict(load_walker(cfg))
    flag = state_layout(cfg)["check"].start
    calls = []

    def chunk(x, p):
        X, Y = (np.array(a) for a in real["chunk"](x, p))
        if not calls:
            X[flag, 20:] = 1.0
        calls.append(1)
        return X, Y

    monkeypatch.setattr(sim, "load_walker", lambda cfg, backend="auto": {**real, "chunk": chunk})
    res = simulate(nominal_params(), 1.0, cfg)
    assert res.completed and res.t_end == 1.0 and len(res.t) == 201
    assert np.all(res.x("check_flag") == 0)
    ref = simulate(nominal_params(), 1.0, cfg)  # the real walker (load_walker is still patched: same chunks)
    np.testing.assert_array_equal(res.X, ref.X)
