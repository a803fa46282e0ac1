"""The controller laws of :mod:`neuromech.reflex` in isolation: the swing ankle reference's
exponential relaxation and the foot-placement term (issue 15), against hand computations."""

import math

import casadi as ca
import pytest

from neuromech import reflex
from neuromech.params import PARAM_NAMES, nominal_params


def _P(**over) -> dict:
    P = dict(zip(PARAM_NAMES, nominal_params().tolist()))
    P.update(over)
    return P


def _num(v) -> float:
    return float(ca.DM(v))


def test_the_swing_ankle_reference_follows_the_ankle_in_stance_and_relaxes_to_ankle_ref_in_swing():
    P = _P(ankle_ref=-0.05, ankle_swing_tau=0.1)
    assert _num(reflex.ankle_swing_reference(0.3, -0.2, 0.0, 5e-4, P)) == -0.2       # stance: the angle
    r, dt = -0.3, 5e-4                                                                   # toe off at -0.3 rad
    for _ in range(200):                                                                 # 0.1 s = one tau
        r = _num(reflex.ankle_swing_reference(r, 0.0, 1.0, dt, P))
    assert r == pytest.approx(-0.05 + (-0.3 + 0.05) * math.exp(-1.0), rel=1e-12)
    assert _num(reflex.ankle_swing_torque(-0.3, 0.0, P, r)) == pytest.approx(P["ankle_Kp"] * (r + 0.3))
    assert _num(reflex.ankle_swing_torque(-0.3, 0.0, P)) == pytest.approx(P["ankle_Kp"] * (-0.05 + 0.3))


def test_the_foot_placement_term_is_off_at_zero_gains():
    # (the shipped nominal set uses it since session 8; the table's literature values are 0)
    from neuromech import walker

    P = _P(swing_fp_kv=0.0, swing_fp_kd=0.0)
    fp = walker.foot_placement([1.0, 0.9], [2.0, 0.0], 0.5, P)
    assert _num(fp) == 0.0
    fp = walker.foot_placement([1.0, 0.9], [1.5, 0.0], 0.6, _P(swing_fp_kv=0.3, swing_fp_kd=0.2, swing_fp_v0=1.3))
    assert _num(fp) == pytest.approx(0.3 * 0.2 + 0.2 * 0.4)


def test_reciprocal_inhibition_removes_the_swing_co_contraction_and_keeps_the_difference():
    # thigh behind its reference but swinging forward fast: the PD's damping drives the extensor
    # (u < 0) while the lean term drives the flexor, as in the candidates' early swing
    base = dict(thigh_Kp=1.0, thigh_Kd=0.5, hip_S0_swing=0.05, swing_lean_k=2.0, hat_ref=0.0, swing_hf_GL=0.0,
                swing_late_dref=0.0)
    args = (0.2, 2.0, 0.6)                                 # thigh 0.2 rad, 2 rad/s, reference 0.6 rad
    u = 1.0 * (0.6 - 0.2) - 0.5 * 2.0                      # -0.6: the extensor's drive
    lean = 2.0 * 0.1                                       # pitch 0.1 rad: the flexor's
    he0, hf0 = (_num(v) for v in reflex.thigh_swing(*args, _P(**base, swing_reciprocal=0.0), pitch_d=0.1))
    assert (he0, hf0) == pytest.approx((0.05 + 0.6, 0.05 + lean))  # off at 0
    for r in (0.5, 1.0):
        he, hf = (_num(v) for v in reflex.thigh_swing(*args, _P(**base, swing_reciprocal=r), pitch_d=0.1))
        assert he == pytest.approx(0.05 + 0.6 - r * lean) and hf == pytest.approx(0.05 + lean - r * lean)
        assert he - hf == pytest.approx(he0 - hf0)         # the net drive is the same
    assert -u == pytest.approx(0.6)
