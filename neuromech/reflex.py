"""Reflex and PD controllers (Endo & Herr 2014, Section II-C).  Stimulations are
dimensionless (0..1), torques in N m; delayed signals are passed in already delayed
(see :mod:`neuromech.delay`).  Parameter names refer to :mod:`neuromech.params`.
"""

from __future__ import annotations

import casadi as ca


def apf_feedback(force_d, v_ce_d, l_ce_d, P):
    """Soleus (APF) force, velocity and length feedback terms (eqs. 5-8, our reconstruction).

    ``force_d`` (N), ``v_ce_d`` (m/s, + lengthening), ``l_ce_d`` (m), all delayed.  Each term
    is on only while its argument is positive (unit step).  Returns (force, velocity, length)
    contributions to the stimulation.

    The velocity term acts on the *shortening* velocity ``-v_ce / (v_max l_opt)``: Endo & Herr
    (Section III-D) report that the velocity signal stays small through stance and rises at
    terminal stance, "contributing somewhat to ankle powered plantar flexion" -- when the
    soleus shortens.  (Fed by lengthening velocity, the term saturated at the lengthening of
    a pre-stimulated fibre and gave 20-ms bursts of full stimulation.)
    """
    f = P["APF_G_F"] * ca.fmax(0.0, force_d / P["APF_f_max"] - P["APF_F_thr"])
    v = P["APF_G_V"] * ca.fmax(0.0, -v_ce_d / (P["APF_v_max"] * P["APF_l_opt"]))
    l = P["APF_G_L"] * ca.fmax(0.0, l_ce_d / P["APF_l_opt"] - P["APF_l_thr"])
    return f, v, l


def clip_stim(s, P):
    return ca.fmin(1.0, ca.fmax(P["prestim"], s))


def hat_balance(pitch_d, pitch_rate_d, P, load=1.0):
    """Stance PD on HAT pitch (forward lean +): returns (S_HE, S_HF).  A forward lean or
    forward pitch rate stimulates the extensor, the opposite the flexor.

    ``load``: the leg's share of body weight (0..1).  As in Geyer & Herr 2010, the PD part is
    scaled by it, so in double support the trailing leg, unloading before toe off, no longer
    drives its hip extensor fully while the leading leg takes over the trunk."""
    u = load * (P["hat_Kp"] * (pitch_d - P["hat_ref"]) + P["hat_Kd"] * pitch_rate_d)
    return P["hip_S0"] + ca.fmax(0.0, u), P["hip_S0"] + ca.fmax(0.0, -u)


def thigh_swing(thigh_d, thigh_rate_d, ref, P, pitch_d=None, hf_lce_d=None):
    """Swing PD on the thigh's absolute angle (forward +) towards ``ref``: (S_HE, S_HF), on the
    swing base stimulation ``hip_S0_swing``.  With ``pitch_d`` (delayed HAT pitch, rad) the hip
    flexor also gets Geyer & Herr's lean term ``swing_lean_k (pitch_d - hat_ref)``, and with
    ``hf_lce_d`` (its delayed fibre length, m) their length feedback
    ``swing_hf_GL max(0, l_ce/l_opt - swing_hf_loff)``, which stretches the flexor into a burst at
    toe off and fades as the thigh swings forward.  While the thigh swings back (``thigh_rate_d <
    0``) the flexor's PD drive is scaled by ``swing_hf_back``.  ``swing_reciprocal`` (0..1) is
    reciprocal inhibition: that fraction of the drive both muscles get above the base (the smaller of
    the two) is taken from both, so at 1 only the drives' difference remains (0: Endo & Herr's)."""
    u = P["thigh_Kp"] * (ref - thigh_d) - P["thigh_Kd"] * thigh_rate_d
    lean = 0.0 if pitch_d is None else P["swing_lean_k"] * (pitch_d - P["hat_ref"])
    length = (0.0 if hf_lce_d is None else
              P["swing_hf_GL"] * ca.fmax(0.0, hf_lce_d / P["HF_l_opt"] - P["swing_hf_loff"]))
    # while the thigh swings back, the flexor's PD drive is scaled by swing_hf_back (1: Endo & Herr's)
    flex = ca.if_else(thigh_rate_d < 0.0, P["swing_hf_back"] * ca.fmax(0.0, u), ca.fmax(0.0, u))
    ext = ca.fmax(0.0, -u)
    # reciprocal inhibition: swing_reciprocal of the drive both get (the co-contraction) taken from both
    # (the sums kept in Endo & Herr's order, so that at 0 the stimulations are bit-identical)
    common = P["swing_reciprocal"] * ca.fmin(ext, ca.fmax(0.0, flex + lean + length))
    return P["hip_S0_swing"] + ext - common, P["hip_S0_swing"] + flex + lean + length - common


def ankle_swing_torque(angle, rate, P, ref=None):
    """Low-gain PD ankle torque (N m, dorsiflexion +) holding ``ref`` (rad; default
    ``ankle_ref``) in swing."""
    return P["ankle_Kp"] * ((P["ankle_ref"] if ref is None else ref) - angle) - P["ankle_Kd"] * rate


def ankle_swing_reference(ref, angle, swing, dt: float, P):
    """The swing ankle PD's reference at the next step (rad): in stance the ankle angle itself;
    in swing it relaxes from the toe-off angle towards ``ankle_ref`` with time constant
    ``ankle_swing_tau`` (s; exact exponential step), so the foot dorsiflexes over early swing as
    in human gait instead of being snapped to ``ankle_ref`` at toe off.  ``ankle_swing_tau`` = 0:
    Endo & Herr's constant reference (the PD then uses ``ankle_ref`` directly)."""
    tau = ca.fmax(P["ankle_swing_tau"], 1e-9)
    relaxed = P["ankle_ref"] + (ref - P["ankle_ref"]) * ca.exp(-dt / tau)
    return ca.if_else(swing, relaxed, angle)


def hip_ligament_torque(hip, P):
    """One-way torsional spring: a flexing torque (N m) once the hip extends beyond
    ``lig_angle`` (rad, hip flexion +)."""
    return P["lig_k"] * ca.fmax(0.0, P["lig_angle"] - hip)
