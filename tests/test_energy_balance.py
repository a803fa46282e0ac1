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
    """Halving the step roughly halves the residual (it is the integrator's, not a missing
    source or sink)."""
    from neuromech.runner import simulate
    from neuromech.walker import SimConfig

    fine = simulate(nominal_walk.p, 12.0, SimConfig(dt=2.5e-4, substeps=20))
    r0, r1 = (abs(_balance(r)["residual_J_per_stride"]) for r in (nominal_walk, fine))
    assert r1 < 0.7 * r0, (r0, r1)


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
