"""Joint work per stride of the shipped human data (neuromech.reference_data.joint_work_per_stride):
an analytic check, and issue 15's targets against participant 1's own data."""

from __future__ import annotations

import numpy as np
import pytest

from neuromech.reference_data import ReferenceData, joint_work_per_stride, load_reference


def _sine_reference(a_deg: float, b: float, phase: float) -> ReferenceData:
    pct = np.arange(100.0)
    w = 2 * np.pi * pct / 100.0
    mean = {"ankle_dorsiflexion_deg": a_deg * np.sin(w), "ankle_plantarflexor_moment_Nm_per_kg": b * np.cos(w + phase)}
    return ReferenceData(name="sine", gait_cycle_pct=pct, mean=mean, sd={k: np.zeros(100) for k in mean},
                         model_sign={k: 1 for k in mean}, units={k: "" for k in mean})


def test_a_moment_in_phase_with_the_velocity_does_pi_a_b_of_positive_work_and_none_negative():
    a = np.deg2rad(20.0)
    pos, neg = joint_work_per_stride(_sine_reference(20.0, -1.5, 0.0), "ankle", stride_time_s=1.1)
    # power = 1.5 a w cos^2: its integral over the cycle is pi a 1.5, whatever the stride time
    assert pos == pytest.approx(np.pi * a * 1.5, rel=1e-3) and neg == pytest.approx(0.0, abs=1e-12)


def test_a_moment_in_quadrature_with_the_velocity_does_equal_positive_and_negative_work():
    pos, neg = joint_work_per_stride(_sine_reference(20.0, 1.0, np.pi / 2), "ankle", stride_time_s=1.0)
    assert pos > 0.1 and pos == pytest.approx(-neg, rel=1e-9)


def test_participant_1_propels_with_the_ankle_as_issue_15s_targets_ask():
    # Dorschky et al. 2019, P01 at 1.29 m/s: ankle +0.55 / -0.19, hip +0.13 J/kg per stride
    ref = load_reference("dorschky2019")
    ankle_pos, ankle_neg = joint_work_per_stride(ref, "ankle")
    hip_pos, _ = joint_work_per_stride(ref, "hip")
    knee_pos, knee_neg = joint_work_per_stride(ref, "knee")
    assert 0.45 <= ankle_pos <= 0.65 and -0.3 <= ankle_neg <= -0.1
    assert ankle_pos >= 0.35 and ankle_pos > hip_pos and hip_pos <= 0.25  # mechanisms.HUMAN_TARGETS
    assert knee_pos + knee_neg < 0  # the knee absorbs net energy (Winter 1983; the paper's corollary)


def test_work_of_a_data_set_without_moments_is_refused_by_name():
    with pytest.raises(ValueError, match="winter1991_normal_cadence has no hip_extensor_moment"):
        joint_work_per_stride(load_reference("winter1991"), "hip")
    with pytest.raises(ValueError, match="joint = 'elbow'"):
        joint_work_per_stride(load_reference("dorschky2019"), "elbow")
    with pytest.raises(ValueError, match="stride_time_s"):
        joint_work_per_stride(load_reference("dorschky2019"), "ankle", stride_time_s=-1.0)


def test_participant_1s_push_off_is_late_stance_ankle_work_and_the_phases_add_up():
    """The phases (early stance < 30 %, late stance to toe off, swing) split the stride's work
    exactly; participant 1's positive ankle work is almost all late stance (the push-off), and its
    hip's positive work is small in early stance (Dorschky et al. 2019, 1.29 m/s)."""
    from neuromech.reference_data import joint_work_by_phase, toe_off_pct

    ref = load_reference("dorschky2019")
    assert 55.0 <= toe_off_pct(ref) <= 68.0
    for joint in ("hip", "knee", "ankle"):
        phases = joint_work_by_phase(ref, joint)
        total = joint_work_per_stride(ref, joint)
        assert sum(p for p, _ in phases.values()) == pytest.approx(total[0], rel=1e-12)
        assert sum(n for _, n in phases.values()) == pytest.approx(total[1], rel=1e-12)
    ankle, hip = joint_work_by_phase(ref, "ankle"), joint_work_by_phase(ref, "hip")
    assert ankle["late_stance"][0] > 0.9 * joint_work_per_stride(ref, "ankle")[0]
    assert hip["early_stance"][0] < 0.05


def test_the_models_phase_work_adds_up_to_its_stride_work():
    """neuromech.metrics.joint_work_by_phase splits the per-step accumulators' work per stride
    exactly as human_measures reports it, on a 20-s walk of WBDS11's session-10 optimum."""
    import neuromech as nm
    from neuromech import metrics
    from neuromech.inputs import load_participant

    p = nm.load_params("results/human_nsga_fit/WBDS11/optimum.json", load_participant("WBDS11"))
    res = nm.run(p, 20.0)
    strides = metrics.analysed_strides(metrics.gait_events(res)["r"].heel_strike)
    phases, whole = metrics.joint_work_by_phase(res, strides), metrics.human_measures(res, strides)
    for joint in ("hip", "knee", "ankle"):
        for k, sign in enumerate(("pos", "neg")):
            assert sum(v[k] for v in phases[joint].values()) == pytest.approx(whole[f"{joint}_work_{sign}_J_per_kg"],
                                                                               rel=1e-9, abs=1e-12)
    assert phases["ankle"]["late_stance"][0] > phases["ankle"]["early_stance"][0]
