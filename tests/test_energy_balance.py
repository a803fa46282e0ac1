"""The walker's energy budget closes: over steady strides, the work of the muscle fibres (at
their actual velocities), the swing ankle PD, the joint limits and the ground contact equals the
change of the body's mechanical energy and of the elastic energy stored in tendons, clutch
springs and the hip ligament (issue 15, item 2).  The residual is the first-order integrator's
error; a fibre work computed from another velocity than the fibre's actual motion (the
force-velocity rule's, before issue 15) left a residual of several per cent."""

import numpy as np
import pytest

from neuromech import metrics


def _balance(res):
    strides = metrics.analysed_strides(metrics.gait_events(res)["r"].heel_strike)
    return metrics.energy_balance(res, strides)


def test_energy_budget_of_the_nominal_walk_closes_within_one_percent_of_its_flows(nominal_walk):
    eb = _balance(nominal_walk)
    assert abs(eb["residual_fraction"]) < 0.01, eb


def test_fibres_are_the_net_source_of_a_steady_walk(nominal_walk):
    """Muscle fibres are the walker's only energy source besides the small ankle PD: over whole
    strides their net work is positive and pays for what contact and joint limits dissipate."""
    eb = _balance(nominal_walk)
    w = eb["works_J_per_stride"]
    assert eb["fibre_net_J_per_stride"] > 0
    assert w["contact"] < 0 and w["joint_limits"] <= 0
    assert abs(eb["stored_change_J_per_stride"]) < 0.05 * w["fibre_pos"]


def test_recorded_fibre_velocity_is_the_fibres_actual_motion(nominal_walk):
    """``vce_*`` is (l_next - l)/dt of the step: integrating it over a sample interval gives the
    recorded change of the fibre length (the records hold every 10th step, so compare the mean
    of the interval's velocity, which the sampled value approximates, to the length change only
    where the fibre moves smoothly)."""
    res = nominal_walk
    lce, v, t = res.x("lce_HE_r"), res.y("vce_HE_r"), res.t
    # the walker's record holds x after each sample and y computed at that state: y's fibre
    # velocity is the one of the step that starts there, so its step's length change is v dt
    from neuromech.walker import SimConfig, load_walker

    cfg = SimConfig()
    f = load_walker(cfg)["step"]
    k = int(np.searchsorted(t, 10.0))
    x1 = np.array(f(res.X[k], res.p)).ravel()
    i = res.x_names.index("lce_HE_r")
    assert x1[i] - lce[k] == pytest.approx(v[k] * cfg.dt, rel=1e-9, abs=1e-15)


def test_energy_budget_residual_is_the_integrators_first_order_error(nominal_walk):
    """The residual shrinks with the step like a first-order error (it is the integrator's, not a
    missing source or sink): from 0.25 to 0.1 ms to less than 0.6 of itself (first order: 0.4).
    Measured in session 9 on the shipped set (12-s walks): 0.21, 0.14, 0.068, 0.032 J per stride
    at 0.5, 0.25, 0.1, 0.05 ms -- the coarsest halving is not yet in the asymptotic range."""
    from neuromech.runner import simulate
    from neuromech.walker import SimConfig

    mid, fine = (simulate(nominal_walk.p, 12.0, SimConfig(dt=dt, substeps=round(5e-3 / dt))) for dt in (2.5e-4, 1e-4))
    r0, r1 = (abs(_balance(r)["residual_J_per_stride"]) for r in (mid, fine))
    assert r1 < 0.6 * r0, (r0, r1)


def test_a_committed_optimum_closes_its_energy_budget():
    from neuromech.inputs import load_params, load_participant
    from neuromech.runner import simulate

    p = load_params("results/WBDS04/optimum.json", load_participant("WBDS04"))
    eb = _balance(simulate(p, 20.0))
    assert abs(eb["residual_fraction"]) < 0.01 and eb["fibre_net_J_per_stride"] > 0, eb


def test_the_peak_vertical_grf_is_every_steps_not_only_the_records():
    """The summary's per-stride GRF peak (a running peak in the state) equals the peak over every
    step, which a record of every step shows, and exceeds what the 5-ms records show."""
    from neuromech.params import nominal_params
    from neuromech.runner import simulate
    from neuromech.walker import SimConfig

    p = nominal_params()
    coarse = simulate(p, 6.0)
    fine = simulate(p, 6.0, SimConfig(substeps=1, n_record=1000))
    strides = metrics.analysed_strides(metrics.gait_events(coarse)["r"].heel_strike)
    weight = metrics.body_weight(p)
    peak = metrics.human_measures(coarse, strides)["peak_grf_bw"]
    fy_fine = fine.y("grf_heel_y_r") + fine.y("grf_ball_y_r")
    fy_coarse = coarse.y("grf_heel_y_r") + coarse.y("grf_ball_y_r")
    per_stride_fine, per_stride_coarse = [], []
    for a, b in zip(strides[:-1], strides[1:]):
        per_stride_fine.append(fy_fine[(fine.t > a - 0.01) & (fine.t < b - 0.05)].max() / weight)
        per_stride_coarse.append(fy_coarse[(coarse.t > a - 0.01) & (coarse.t < b - 0.05)].max() / weight)
    assert peak == pytest.approx(float(np.median(per_stride_fine)), rel=1e-6)
    assert peak > float(np.median(per_stride_coarse))


def test_metabolic_energy_by_phase_adds_up_to_each_muscles_accumulated_energy_per_stride(nominal_walk):
    from neuromech import metrics

    res = nominal_walk
    ev = metrics.gait_events(res)
    strides = metrics.analysed_strides(ev["r"].heel_strike)
    by = metrics.metabolic_by_phase(res, strides)
    assert set(by) == {"APF", "HE", "HF", "AD", "AKP", "KE", "KF", "KHP", "KHA"}
    i0, i1 = (int(np.searchsorted(res.t, s)) for s in (strides[0], strides[-1]))
    n = len(strides) - 1
    for unit, row in by.items():
        total = (res.x(f"E_met_kr_{unit}_r")[i1] - res.x(f"E_met_kr_{unit}_r")[i0]) / n
        assert row["stance_J"] + row["swing_J"] == pytest.approx(total, rel=1e-9, abs=1e-9)
        assert row["stance_J"] >= 0 and row["swing_J"] >= 0
    # the soleus works in stance: its stance stimulation is well above its swing prestimulation
    assert by["APF"]["stance_stim"] > 5 * by["APF"]["swing_stim"]
    assert by["APF"]["stance_J"] > by["APF"]["swing_J"]
    assert 0.0 <= by["HF"]["saturated_fraction"] <= 1.0


# --- the environment's work (issue 18): a push's work and a slope's potential energy -----------


def _optimum(name="WBDS05"):
    """A walker that survives a 20 N s push and 20 s on a 2-degree slope: the optimum published
    until session 9 (results/previous/; the fits published since are more fragile, issue 18)."""
    from neuromech.inputs import load_params, load_participant

    return load_params(f"results/previous/{name}/optimum.json", load_participant(name))


def _hat_com(res, i):
    """The HAT's centre of mass (m) at sample ``i``."""
    from eom.body import load_body
    from eom.params import N_BODY_PARAMS
    from neuromech.walker import state_layout

    L = state_layout(res.cfg)
    pos, _, _, _ = load_body()["segment_kinematics"](res.X[i, L["q"]], res.X[i, L["qd"]], res.p[:N_BODY_PARAMS])
    return np.array(pos).ravel()[:2]


def _residual(res):
    """Sources minus stores (J) at every sample since the start: the budget's running residual."""
    from neuromech.walker import OTHER_WORKS

    prefixes = ("W_ce_pos_", "W_ce_neg_", "W_clutch_fibre_", *(f"W_{k}" for k in OTHER_WORKS))
    w = res.X[:, [k for k, n in enumerate(res.x_names) if n.startswith(prefixes)]].sum(axis=1)
    return w - (res.y("E_kinetic") + res.y("E_potential") + res.y("E_elastic"))


def test_the_plain_walker_books_no_push_work(nominal_walk):
    assert np.all(nominal_walk.x("W_push") == 0.0)


def test_a_push_books_its_work_and_the_budget_of_the_pushed_walk_closes():
    """A 20 N s push (100 N for 0.2 s) on the trunk of a walking optimum: ``W_push`` is the force
    times the HAT's displacement while it acts, the budget of the push's 0.2 s moves by less than
    1 % of that work more than the unpushed walk's, and the whole pushed walk closes within 1 %
    of its flows.  Without the push's work it would move by the whole work."""
    from neuromech.environment import Perturbations, Push
    from neuromech.runner import simulate

    p = _optimum()
    push = Push(5.0, 0.2, 100.0)
    pushed = simulate(p, 20.0, perturbations=push)
    plain = simulate(p, 20.0, perturbations=Perturbations())  # the same walker, unpushed
    assert pushed.completed and plain.completed
    i0, i1 = (int(np.searchsorted(pushed.t, t - 1e-9)) for t in (push.at, push.at + push.duration))
    w = pushed.x("W_push")
    assert w[i0] == 0.0 and np.all(w[i1:] == w[i1])  # only while it acts
    expected = push.fx * (_hat_com(pushed, i1)[0] - _hat_com(pushed, i0)[0])
    assert w[i1] == pytest.approx(expected, rel=0.01)
    r_pushed, r_plain = _residual(pushed), _residual(plain)
    assert abs((r_pushed[i1] - r_pushed[i0]) - (r_plain[i1] - r_plain[i0])) < 0.01 * abs(w[i1])
    eb = _balance(pushed)
    assert eb["works_J_per_stride"]["push"] > 0
    assert abs(eb["residual_fraction"]) < 0.01, eb


def test_a_push_in_flight_is_the_bodys_whole_energy_change():
    """In flight only gravity and a push act: the kinetic and potential energy change by the
    push's work more than in the free flight (to the integrator's error)."""
    from neuromech.environment import Perturbations, Push
    from neuromech.params import nominal_params
    from neuromech.runner import initial_state, simulate
    from neuromech.walker import SimConfig

    p, cfg = nominal_params(), SimConfig(push_slots=4, ground_knots=16)
    x0 = initial_state(p, cfg)
    x0[1] += 0.5
    free = simulate(p, 0.15, cfg, x0=x0, perturbations=Perturbations())
    pushed = simulate(p, 0.15, cfg, x0=x0, perturbations=Push(0.02, 0.1, 100.0, 60.0))
    gain = (_residual(pushed)[-1] - _residual(pushed)[0]) - (_residual(free)[-1] - _residual(free)[0])
    assert pushed.x("W_push")[-1] > 5.0
    assert abs(gain) < 0.01 * pushed.x("W_push")[-1]


@pytest.mark.parametrize("slope", [2.0, -2.0])
def test_the_budget_closes_on_a_2_degree_slope(slope):
    """Walking 20 s up or down 2 degrees (tilted gravity): the potential energy is the true
    gravity's, so per stride the stores change by about m g sin(a) x the stride length (the
    fibres pay for the climb, or absorb the descent) and the budget closes within 1 %."""
    from neuromech.environment import Perturbations
    from neuromech.runner import simulate

    p = _optimum()
    res = simulate(p, 20.0, perturbations=Perturbations(slope_deg=slope))
    assert res.completed, res
    eb = _balance(res)
    assert abs(eb["residual_fraction"]) < 0.01, eb
    strides = metrics.analysed_strides(metrics.gait_events(res)["r"].heel_strike)
    x0, x1 = np.interp([strides[0], strides[-1]], res.t, res.x("x"))
    climb = metrics.body_weight(p) * np.sin(np.radians(slope)) * (x1 - x0) / (len(strides) - 1)
    assert eb["stored_change_J_per_stride"] == pytest.approx(climb, rel=0.05)
