"""The walker's parameter vector: body segments (:mod:`eom.params`) followed by the
neuromechanical parameters below, all in one named vector with unit, nominal value, bounds
and source.  Both legs share every value (the model is left/right symmetric).

Endo & Herr's 28 optimisation parameters (Section II-E) are flagged ``optimised``:
10 tendon stiffnesses (6 clutch springs, the 3 Hill-muscle tendons and the hip ligament),
the hip-ligament engagement angle, soleus (APF) F_max and l_opt, 10 control parameters and
5 reference angles.  The paper names these groups but its symbols were lost in extraction,
so *which* 10 control parameters is our reconstruction: the APF force, velocity and length
gains and their force and length thresholds, the stance HAT PD gains, the swing thigh PD
gains and the swing ankle PD gain.  Bounds follow the paper's rules where it states them
(stiffnesses and APF F_max/l_opt 0.1-5x nominal, gains 0-5, F_thr 0-5 F_max, l_thr 0-2 l_opt).

Sources (author, year and title in :data:`SOURCES`, printed below the table in
``docs/parameters.md``): "G&H" = Geyer & Herr 2010 values from H. Geyer's 2006 model scripts;
"est." = our estimate with the paper's method (joint-moment change / joint-angle change while
the unit is active, Winter 1991 data for an 80 kg walker, divided by the squared moment arm;
see ``docs`` in :data:`STIFFNESS_ESTIMATES`);
"[M]" = literature value recalled from memory, not verified against the source; "assumed" =
no source, our choice.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from eom.params import BODY_PARAMS, ParamSpec

DEG = math.pi / 180.0
#: Minimum stimulation of the Hill muscles (Geyer's pre-stimulation, 0.01, in ``nms_model_MechInit.m``
#: and ``nms_model.mdl``): the lower bound of ``prestim``, the floor of :func:`neuromech.muscle.activation_step`
#: and the activation floor of the fibre-velocity rule (:data:`neuromech.muscle.ACTIVATION_FLOOR`).
#: A ``prestim`` below it would be overridden by those floors, so the table does not allow one.
STIM_MIN = 0.01
_GH = "G&H 2010 (Geyer's 2006 model scripts)"
_EH = "Endo & Herr 2014 Section II-E bounds rule"


def _k(name: str, nominal: float, desc: str, src: str, lower: float = 0.1) -> ParamSpec:
    """A tendon stiffness, bounded 0.1-5x nominal as in the paper (``lower``: a lower bound
    expanded by the paper's rule after a search reached it)."""
    return ParamSpec(name, "N/m", desc, nominal, lower * nominal, 5.0 * nominal, src, optimised=True)


#: the paper's rule (Section II-E): "when the optimization reached an extreme value, the bound was
#: expanded and the optimization was rerun".  Bounds expanded so, after the walk search reached them
_WIDENED = "; lower bound 0.01x (0.1x was reached by the walk search, run s7, expanded by " + _EH + ")"
_WIDENED12 = ("; lower bound 0.01x (0.1x was nearly reached by the walk search, runs s12 and p01, expanded by "
              + _EH + ")")


def _p(name, unit, desc, nominal, lower, upper, src, optimised=False) -> ParamSpec:
    return ParamSpec(name, unit, desc, nominal, lower, upper, src, optimised)


#: How the clutch-spring nominal stiffnesses were estimated: (joint moment change N m,
#: joint angle change rad, moment arm m) while the unit is engaged; k = dM / (r^2 dtheta).
STIFFNESS_ESTIMATES = {
    "AD": (16.0, 0.10, 0.04, "heel strike to foot flat: dorsiflexor moment ~0.2 N m/kg, ~6 deg plantarflexion"),
    "AKP": (40.0, 0.17, 0.05, "mid/late stance: gastrocnemius share of the plantarflexor moment, ~10 deg"),
    "KE": (56.0, 0.26, 0.06, "loading response: knee extensor moment ~0.7 N m/kg, ~15 deg knee flexion"),
    "KF": (24.0, 0.70, 0.05, "late swing: knee flexor moment ~0.3 N m/kg over ~40 deg extension"),
    "KHP": (40.0, 0.70, 0.05, "late swing: hamstring moment ~0.5 N m/kg over ~40 deg knee extension"),
    "KHA": (16.0, 0.35, 0.06, "early swing: rectus femoris knee extensor moment ~0.2 N m/kg, ~20 deg"),
}


def _est_k(unit: str) -> float:
    dm, dth, r, _ = STIFFNESS_ESTIMATES[unit]
    return round(dm / (r * r * dth), -2)


_EST = "est. from Winter 1991 moments (STIFFNESS_ESTIMATES)"
_HIP_LOPT = ("G&H 0.11 m / rho with G&H's rho = 0.5: G&H lengthen the hip MTUs by rho r dtheta but apply r F; "
             "one arm r for length and torque (F dl = -tau dtheta) with l_opt / rho keeps their fibre excursion "
             "per radian (0.45 l_opt/rad), torque capacity and joint-velocity range")

NEURO_PARAMS: tuple[ParamSpec, ...] = (
    # --- Hill-type muscles: soleus (APF), gluteus (HE), hip flexors (HF) ---------------
    _p("APF_f_max", "N", "soleus maximum isometric force", 4000.0, 400.0, 20000.0, _GH + "; " + _EH, True),
    _p("APF_l_opt", "m", "soleus optimal fibre length", 0.04, 0.004, 0.2, _GH + "; " + _EH, True),
    _p("APF_v_max", "l_opt/s", "soleus maximum shortening velocity", 6.0, 1.0, 20.0, _GH),
    _p("APF_l_slack", "m", "soleus tendon slack length", 0.26, 0.05, 0.6, _GH),
    _k("APF_k", 4000.0 / (0.04 * 0.26), "soleus tendon stiffness (F_max at 4 % strain)", _GH + " eps_ref = 0.04"),
    _p("HE_f_max", "N", "hip extensor maximum isometric force", 1500.0, 100.0, 10000.0, _GH + " (GLU)"),
    _p("HE_l_opt", "m", "hip extensor optimal fibre length", 0.22, 0.01, 0.5, _HIP_LOPT),
    _p("HE_v_max", "l_opt/s", "hip extensor maximum shortening velocity", 12.0, 1.0, 30.0, _GH + " (GLU)"),
    _p("HE_l_slack", "m", "hip extensor tendon slack length", 0.13, 0.01, 0.5, _GH + " (GLU)"),
    _k("HE_k", 1500.0 / (0.04 * 0.13), "hip extensor tendon stiffness", _GH + " eps_ref = 0.04"),
    _p("HF_f_max", "N", "hip flexor maximum isometric force", 2000.0, 100.0, 10000.0, _GH + " (HFL)"),
    _p("HF_l_opt", "m", "hip flexor optimal fibre length", 0.22, 0.01, 0.5, _HIP_LOPT),
    _p("HF_v_max", "l_opt/s", "hip flexor maximum shortening velocity", 12.0, 1.0, 30.0, _GH + " (HFL)"),
    _p("HF_l_slack", "m", "hip flexor tendon slack length", 0.10, 0.01, 0.5, _GH + " (HFL)"),
    _k("HF_k", 2000.0 / (0.04 * 0.10), "hip flexor tendon stiffness", _GH + " eps_ref = 0.04" + _WIDENED12, 0.01),
    _p("muscle_w", "l_opt", "force-length width", 0.56, 0.1, 1.5, _GH),
    _p("muscle_c", "-", "force-length value at 1 +- w", 0.05, 0.001, 0.5, _GH),
    _p("muscle_K", "-", "force-velocity curvature", 5.0, 1.0, 20.0, _GH),
    _p("muscle_N", "F_max", "eccentric force plateau", 1.5, 1.05, 2.5,
       _GH + "; lower bound above 1: the inverse force-velocity curve divides by N - 1"),
    _p("tau_act", "s", "excitation-contraction time constant", 0.01, 0.001, 0.1, _GH),
    _p("prestim", "-", "pre-stimulation (minimum stimulation) of the Hill muscles", 0.01, STIM_MIN, 0.2,
       _GH + "; lower bound STIM_MIN: the muscle model floors stimulation and activation there"),
    # --- clutch springs (isometric muscle + linear tendon) ---------------------------
    _k("AD_k", _est_k("AD"), "ankle dorsiflexor (tibialis anterior) tendon stiffness", _EST),
    _k("AKP_k", _est_k("AKP"), "ankle-knee posterior (gastrocnemius) tendon stiffness",
       _EST + "; lower bound 0.001x (0.1x and then 0.01x were nearly reached by the walk search, runs s12 and "
       "s16, expanded by " + _EH + ")", 0.001),
    _k("KE_k", _est_k("KE"), "knee extensor (vasti) tendon stiffness", _EST),
    _k("KF_k", _est_k("KF"), "knee flexor (biceps femoris short head) tendon stiffness",
       _EST + "; lower bound 0.001x (0.1x and then 0.01x were reached by the walk search, runs s7 and s12, "
       "expanded by " + _EH + ")", 0.001),
    _k("KHP_k", _est_k("KHP"), "knee-hip posterior (hamstrings) tendon stiffness", _EST),
    _k("KHA_k", _est_k("KHA"), "knee-hip anterior (rectus femoris) tendon stiffness", _EST + _WIDENED, 0.01),
    # maximum isometric force and fibre properties of the clutch units: only used for their
    # metabolic cost (activation = force / F_max at zero fibre velocity)
    _p("AD_f_max", "N", "ankle dorsiflexor F_max (metabolics)", 800.0, 50.0, 5000.0, _GH + " (TA)"),
    _p("AKP_f_max", "N", "ankle-knee posterior F_max (metabolics)", 1500.0, 50.0, 8000.0, _GH + " (GAS)"),
    _p("KE_f_max", "N", "knee extensor F_max (metabolics)", 6000.0, 50.0, 20000.0, _GH + " (VAS)"),
    _p("KF_f_max", "N", "knee flexor F_max (metabolics)", 700.0, 50.0, 5000.0, "[M] biceps short head"),
    _p("KHP_f_max", "N", "knee-hip posterior F_max (metabolics)", 3000.0, 50.0, 10000.0, _GH + " (HAM)"),
    _p("KHA_f_max", "N", "knee-hip anterior F_max (metabolics)", 1200.0, 50.0, 8000.0, "[M] rectus femoris"),
    _p("AD_l_opt", "m", "ankle dorsiflexor optimal fibre length (metabolics)", 0.06, 0.01, 0.3, _GH + " (TA)"),
    _p("AKP_l_opt", "m", "ankle-knee posterior optimal fibre length (metabolics)", 0.05, 0.01, 0.3, _GH + " (GAS)"),
    _p("KE_l_opt", "m", "knee extensor optimal fibre length (metabolics)", 0.08, 0.01, 0.3, _GH + " (VAS)"),
    _p("KF_l_opt", "m", "knee flexor optimal fibre length (metabolics)", 0.11, 0.01, 0.3, "[M] biceps short head"),
    _p("KHP_l_opt", "m", "knee-hip posterior optimal fibre length (metabolics)", 0.10, 0.01, 0.3, _GH + " (HAM)"),
    _p("KHA_l_opt", "m", "knee-hip anterior optimal fibre length (metabolics)", 0.08, 0.01, 0.3, "[M] rectus femoris"),
    _p("clutch_v_max", "l_opt/s", "maximum fibre velocity of the clutch units (metabolic scale)", 12.0, 1.0, 30.0,
       _GH + " (all but SOL)"),
    # --- hip ligament --------------------------------------------------------------
    _p("lig_k", "N m/rad", "hip ligament torsional stiffness (flexing moment)", 280.0, 28.0, 1400.0,
       "est.: ~48 N m hip flexion moment over ~10 deg extension (Winter 1991); " + _EH, True),
    _p("lig_angle", "rad", "hip flexion angle below which the ligament engages", 0.0, -0.6, 0.6,
       "assumed", True),
    # --- moment arms (constant; sign: + where the joint's + rotation lengthens the unit) --
    _p("r_APF_ankle", "m", "soleus moment arm at the ankle", 0.05, 0.01, 0.2, _GH),
    _p("r_AD_ankle", "m", "tibialis anterior moment arm at the ankle", 0.04, 0.01, 0.2, _GH),
    _p("r_AKP_ankle", "m", "gastrocnemius moment arm at the ankle", 0.05, 0.01, 0.2, _GH),
    _p("r_AKP_knee", "m", "gastrocnemius moment arm at the knee", 0.05, 0.01, 0.2, _GH),
    _p("r_KE_knee", "m", "vasti moment arm at the knee", 0.06, 0.01, 0.2, _GH),
    _p("r_KF_knee", "m", "biceps short head moment arm at the knee", 0.05, 0.01, 0.2, "assumed = G&H HAM knee"),
    _p("r_KHP_knee", "m", "hamstrings moment arm at the knee", 0.05, 0.01, 0.2, _GH),
    _p("r_KHP_hip", "m", "hamstrings moment arm at the hip", 0.08, 0.01, 0.2, _GH),
    _p("r_KHA_knee", "m", "rectus femoris moment arm at the knee", 0.06, 0.01, 0.2, "[M] Song & Geyer 2015"),
    _p("r_KHA_hip", "m", "rectus femoris moment arm at the hip", 0.08, 0.01, 0.2, "[M] Song & Geyer 2015"),
    _p("r_HE_hip", "m", "hip extensor moment arm", 0.10, 0.01, 0.2, _GH),
    _p("r_HF_hip", "m", "hip flexor moment arm", 0.10, 0.01, 0.2, _GH),
    _p("ref_APF", "rad", "ankle angle at which the soleus MTU length is l_opt + l_slack", 10 * DEG, -1.0, 1.0,
       _GH + ": 80 deg internal angle"),
    _p("ref_HE", "rad", "hip angle at which the HE MTU length is l_opt + l_slack", 30 * DEG, -1.0, 1.5,
       _GH + ": 150 deg internal angle (with l_opt / rho, see HE_l_opt)"),
    _p("ref_HF", "rad", "hip angle at which the HF MTU length is l_opt + l_slack", 0.0, -1.0, 1.5,
       _GH + ": 180 deg"),
    # --- control: soleus (APF) feedback in stance (ankle state 2) --------------------------
    _p("APF_G_F", "-", "APF force feedback gain (on F/F_max)", 1.2, 0.0, 5.0, _GH + " G_SOL; " + _EH, True),
    _p("APF_G_V", "-", "APF velocity feedback gain (on shortening v/v_max)", 0.5, 0.0, 5.0, "assumed; " + _EH, True),
    _p("APF_G_L", "-", "APF length feedback gain (on l/l_opt)", 0.5, 0.0, 5.0, "assumed; " + _EH, True),
    _p("APF_F_thr", "F_max", "APF force threshold", 0.0, 0.0, 5.0,
       "assumed; " + _EH + "; the lower bound 0 is physical (G&H use none; a negative threshold would be a "
       "constant stimulation, which prestim is)", True),
    _p("APF_l_thr", "l_opt", "APF length threshold", 1.0, 0.0, 2.0, "assumed; " + _EH, True),
    _p("APF_speed_gain", "s/m", "push-off speed regulation: the soleus feedback is scaled by max(0, 1 + this x "
       "(APF_speed_ref - COM forward velocity))", 0.0, 0.0, 5.0,
       "ours (issue 18): the step-to-step transition's push-off sets the walking speed (Kuo, Donelan & Ruina "
       "2005 [M]), so a slowed walker pushes off harder and a sped-up one softer; nominal 0 (off) keeps the "
       "walkers found before"),
    _p("APF_speed_ref", "m/s", "push-off speed regulation: the COM forward velocity at which the soleus "
       "feedback is unscaled", 1.25, 0.5, 2.0, "ours: the middle of the speed band 1.2-1.35 m/s, rounded down"),
    # --- control: hip, stance (HAT balance) -------------------------------------------------
    _p("hat_Kp", "1/rad", "stance HAT pitch P gain (stimulation per rad)", 1.91, 0.0, 10.0,
       _GH + " k_p; " + _EH + "; upper bound 10 (the paper's 5 was reached by the walk search, run s16, "
       "expanded by its rule)", True),
    _p("hat_Kd", "s/rad", "stance HAT pitch D gain", 0.2, 0.0, 5.0, _GH + " k_d; " + _EH, True),
    _p("hat_ref", "rad", "HAT pitch reference (forward lean +)", 0.105, -0.1, 0.4,
       _GH + " theta_ref; bounds: 6 deg back to 23 deg forward lean covers human walking trunk pitch", True),
    _p("hip_S0", "-", "hip muscle base stimulation in stance", 0.05, 0.0, 0.5, _GH + " S0 (stance hip PD)"),
    _p("hip_S0_swing", "-", "hip muscle base stimulation in swing", 0.05, STIM_MIN, 0.5,
       "G&H's swing hip laws use S0 = 0.01 (Geyer's 2006 model scripts); nominal 0.05 (= hip_S0) keeps the walkers "
       "found before issue 15, which used the stance base in swing too"),
    _p("swing_hf_GL", "-", "swing hip flexor length feedback gain (on l_ce/l_opt - swing_hf_loff)", 0.0, 0.0, 5.0,
       "G&H G_HFL = 0.35-0.5 (Geyer's 2006 scripts 0.5, SCONE's ControllerGH2010 0.35); nominal 0 (off) keeps "
       "the walkers found before issue 15; "
       "bounds ours (the paper's gain rule 0-5)"),
    _p("swing_hf_loff", "l_opt", "swing hip flexor length feedback offset", 0.65, 0.3, 1.5,
       "G&H l_off,HFL = 0.60-0.65 (Geyer's 2006 scripts 0.65, SCONE's ControllerGH2010 0.60)"),
    _p("swing_hf_back", "-", "factor on the swing hip flexor's thigh-PD drive while the thigh swings back", 1.0, 0.0,
       1.0, "ours (issue 15): Endo & Herr's thigh PD keeps pulling the thigh towards a reference it passed or cannot "
       "reach while it swings back in late swing, against the retraction; 0 lets it swing back (as Geyer & Herr's "
       "hip flexor, whose length feedback fades as the leg extends); nominal 1 keeps the walkers found before"),
    _p("swing_lean_k", "1/rad", "lean term on the swing hip flexor: + k (pitch - hat_ref)", 0.0, -5.0, 5.0,
       "G&H k_lean = 1.15 rad^-1 (SCONE's ControllerGH2010; Geyer's 2006 scripts: '2 %/deg'); nominal 0 (off) "
       "keeps the walkers found "
       "before issue 15; bounds ours"),
    _p("swing_reciprocal", "-", "reciprocal inhibition of the swing hip muscles: the fraction of their common drive "
       "above hip_S0_swing removed from both", 0.0, 0.0, 1.0,
       "ours (issue 15), after spinal reciprocal (Ia) inhibition of antagonists (Sherrington 1906; as Geyer & Herr's "
       "HAM -> HFL inhibition in swing): Endo & Herr's swing laws drive the flexor (length, lean, PD) and the "
       "extensor (the PD's damping) at once, 500-800 N each in early swing against each other.  1 keeps only "
       "their difference; nominal 0 keeps the walkers found before"),
    # --- control: hip, swing (thigh PD, two references switched at max knee extension) -----
    _p("thigh_Kp", "1/rad", "swing thigh angle P gain", 2.0, 0.0, 5.0, "assumed; " + _EH, True),
    _p("thigh_Kd", "s/rad", "swing thigh angle D gain", 0.3, 0.0, 5.0, "assumed; " + _EH, True),
    _p("thigh_ref1", "rad", "thigh angle reference before max knee extension (forward +)", 0.45, -1.0, 2.0,
       "assumed: Winter 1991 peak thigh flexion; upper bound 2.0 rad (~115 deg, about the hip's flexion range; "
       "1.5 was reached by the walk search, run s12, expanded by " + _EH + ")", True),
    _p("swing_late_dref", "rad", "late swing (knee state 4): thigh reference thigh_ref1 - this", 0.0, 0.0, 2.5,
       "ours (issue 15): Endo & Herr's single protraction reference, when beyond reach, keeps the hip flexor "
       "saturated through late swing against the knee-hip posterior clutch; a lower late reference lets it hold "
       "the thigh where it is.  Nominal 0 keeps the walkers found before"),
    _p("swing_fp_kv", "rad s/m", "foot placement: swing thigh references + this x (COM velocity - swing_fp_v0)", 0.0,
       -2.0, 2.0, "SIMBICON (c_v 0.2-0.5 rad s/m on the swing hip target [M]); ours "
       "(issue 15): a balance law for the swing leg, so that walkers are less fragile to their parameters; "
       "nominal 0 (off) keeps the walkers found before"),
    _p("swing_fp_v0", "m/s", "foot placement: the COM velocity that needs no correction", 1.3, 0.5, 2.0,
       "ours: the middle of the speed band"),
    _p("swing_fp_kd", "rad/m", "foot placement: swing thigh references + this x (COM x - stance foot x)", 0.0, -5.0,
       5.0, "SIMBICON c_d 0-0.5 rad/m [M]; ours (issue 15); nominal 0 (off)"),
    _p("thigh_retract", "rad", "swing retraction after max knee extension: reference thigh_ref1 - this", 0.1,
       0.0, 2.5, "assumed; the paper's second reference angle, written as a difference so it is the smaller; "
       "upper bound 2.5 (1.0 and then 1.5 were reached by the walk search, runs s7 and p01, expanded by "
       + _EH + ")", True),
    # --- control: ankle in swing (low-gain PD torque) ------------------------------------
    _p("ankle_Kp", "N m/rad", "swing ankle PD stiffness", 5.0, 0.0, 50.0,
       "assumed; gain bound 0-50 N m/rad (the paper's 0-5 is for dimensionless gains)", True),
    _p("ankle_swing_tau", "s", "swing ankle reference: relaxes from the toe-off angle to ankle_ref with this time "
       "constant (0: ankle_ref from toe off)", 0.0, 0.0, 0.5,
       "ours (issue 15): Winter 1991's swing ankle dorsiflexes from about -20 deg at toe off (62 %) to 0 by "
       "mid swing (~75 %, a time constant of ~0.05-0.1 s); Endo & Herr's PD holds ankle_ref from toe off, which "
       "snaps the foot up and costs the ankle angle's R; nominal 0 keeps the walkers found before"),
    _p("ankle_Kd", "N m s/rad", "swing ankle PD damping", 0.5, 0.0, 10.0, "assumed"),
    _p("ankle_ref", "rad", "swing ankle reference angle (dorsiflexion +)", 0.0, -0.6, 0.3,
       "assumed; bounds inside the ankle's soft limits (-40 to +20 deg)", True),
    # --- knee state machine --------------------------------------------------------------
    _p("knee_ref", "rad", "knee angle at which knee state 3 -> 4 in swing extension", 0.6, 0.0, 1.5,
       "assumed; optimised in the paper", True),
    # --- ground contact (G&H) and soft joint limits (G&H) -----------------------------------
    _p("contact_ky_bw", "1/m", "vertical contact stiffness per body weight (k_y = M g x this)", 100.0, 1.0, 1e4,
       _GH + " k_y = M g / 0.01 m"),
    _p("contact_vy_max", "m/s", "vertical damping velocity", 0.03, 0.001, 10.0, _GH),
    _p("contact_kx_bw", "1/m", "horizontal stick stiffness per body weight", 10.0, 0.1, 1e4,
       _GH + " k_x = M g / 0.1 m"),
    _p("contact_vx_max", "m/s", "horizontal damping velocity", 0.03, 0.001, 10.0, _GH),
    _p("contact_cy_max", "N s/m", "cap on the vertical contact damping k pen / v_max", 3000.0, 1.0, 1e9,
       "ours: Geyer's damping reaches ~26 kN s/m at 1 cm; with the step's implicit damping it is stable, "
       "but its switching at the clamp (force 0 once the point rises faster than v_max) made the light "
       "foot chatter; 3000 keeps the body's vertical mode near critical damping (zeta ~ 0.85 on two points)"),
    _p("contact_cx_max", "N s/m", "cap on the horizontal contact damping", 3000.0, 1.0, 1e9, "ours, as contact_cy_max"),
    _p("mu_stick", "-", "static friction coefficient", 0.9, 0.0, 3.0, _GH),
    _p("mu_slide", "-", "sliding friction coefficient", 0.8, 0.0, 3.0, _GH),
    _p("v_stick", "m/s", "sliding speed below which a point sticks again", 0.01, 1e-5, 1.0, _GH),
    _p("limit_k", "N m/rad", "soft joint limit stiffness", 5.0 / DEG, 0.0, 1e4,
       "[M] passive joint moments near end of range, ~5 N m/deg (Riener & Edrich 1999); G&H's 0.3 N m/deg "
       "relies on their uncapped limit damping (1 deg/s), which we cap (limit_c_max): with it a loaded knee "
       "hyperextended to -100 deg"),
    _p("limit_w_max", "rad/s", "soft joint limit damping velocity", 1.0 * DEG, 1e-4, 100.0, _GH + " 1 deg/s"),
    _p("limit_c_max", "N m s/rad", "cap on the joint-limit damping k d / w_max", 20.0, 0.01, 1e9,
       "ours, as contact_cy_max"),
    _p("load_thr_bw", "BW", "foot-point load that counts as contact for gait events", 0.01, 0.0, 0.5, "assumed"),
    _p("event_debounce", "s", "continuous unloading that counts as toe off (foot bounces are ignored)", 0.02,
       0.0, 0.2, "assumed"),
    _p("knee_refractory", "s", "time in a knee state before its velocity events can fire", 0.05, 0.0, 0.5,
       "assumed"),
    _p("swing_min", "s", "swing time before a touchdown counts as heel strike (earlier ones are scuffs)", 0.2,
       0.0, 0.4, "assumed: about half of a human swing (0.4-0.45 s at 1.25 m/s, Winter 1991)"),
)


#: Nominal values of the walker's parameters that differ from the literature/assumed values of the
#: table: the shipped nominal walker (since session 9, issue 15), found by CMA-ES searches and the
#: paper's NSGA-II through ``python -m optim.fit`` for a walker that spends energy, propels itself
#: and loads the ground like a person: human Hill tendons (<= 10 % strain at F_max), a human soleus
#: fibre (3 cm), reciprocal inhibition of the swing hip muscles, a soleus driven by force feedback.
#: The chain of scenarios (``optim/scenarios/``): human_stiff_hf -> human_physical -> human_soleus ->
#: human_paper -> human_paper_force (stage gl05: the set shipped in session 8,
#: ``results/human_candidates/human_force.json``) -> human_nsga_force (the paper's NSGA-II with the
#: tendons held human; its second stage runs every design at dt = 0.5, 0.25 and 0.1 ms: the lowest
#: COT of its feasible designs after 18 generations, ``results/human_candidates/human_nsga.json``),
#: about 42,000 evaluations (and ~20,000 in sessions 5-6 before them) from the paper-replication set
#: shipped until session 7 (``results/previous/nominal.json``: COT 0.82, heel strikes of 9 BW).  On
#: the nominal body it walks 20 s at 1.227 m/s (COT 0.264), 60 s, and at dt = 0.25 and 0.1 ms in the
#: band; docs/energetics.md has its measures.  The value each replaces is kept in the source string.
#: Full precision: the outcome of a walker is sensitive to the last digits.
TUNED: dict[str, float] = {
    "APF_f_max": 4656.742637827917,  # was 4000
    "APF_l_opt": 0.03000138681773637,  # was 0.04
    "APF_k": 180335.78622130145,  # was 384600
    "HE_k": 132083.11190335252,  # was 288500
    "HF_k": 201901.3995617101,  # was 500000
    "AD_k": 127922.26346704258,  # was 100000
    "AKP_k": 7970.949053475201,  # was 94100
    "KE_k": 56295.140596394995,  # was 59800
    "KF_k": 16.347533545309584,  # was 13700
    "KHP_k": 21539.687557665526,  # was 22900
    "KHA_k": 227.82970200164837,  # was 12700
    "lig_k": 196.87937007770392,  # was 280
    "lig_angle": -0.16848464413408426,  # was 0
    "APF_G_F": 3.967317459604776,  # was 1.2
    "APF_G_V": 1.4931249049356041,  # was 0.5
    "APF_G_L": 0.6036977563203492,  # was 0.5
    "APF_F_thr": 0.05723025231327014,  # was 0
    "APF_l_thr": 0.6308396269245178,  # was 1
    "hat_Kp": 3.508395128157018,  # was 1.91
    "hat_Kd": 0.6307227032905642,  # was 0.2
    "hat_ref": -0.03968689429418397,  # was 0.105
    "hip_S0": 0.010559179126440596,  # was 0.05
    "hip_S0_swing": 0.016682473595602064,  # was 0.05
    "swing_hf_GL": 1.3160581571970722,  # was 0
    "swing_hf_loff": 0.743326962873154,  # was 0.65
    "swing_hf_back": 0.7231019077185475,  # was 1
    "swing_lean_k": 0.7080754795840809,  # was 0
    "swing_reciprocal": 0.9984004225296738,  # was 0
    "thigh_Kp": 0.8956929415366138,  # was 2
    "thigh_Kd": 0.2553942101986873,  # was 0.3
    "thigh_ref1": 0.7124105526496258,  # was 0.45
    "swing_late_dref": 0.5785483029289089,  # was 0
    "swing_fp_kv": -0.13002061558083655,  # was 0
    "swing_fp_kd": 0.6387071937889135,  # was 0
    "thigh_retract": 0.6361101481098091,  # was 0.1
    "ankle_Kp": 5.473264061862938,  # was 5
    "ankle_swing_tau": 0.3029013615875817,  # was 0
    "ankle_ref": 0.2455423572180515,  # was 0
    "knee_ref": 0.7188898368241775,  # was 0.6
    "contact_vy_max": 0.03332910073529226,  # was 0.03
    "contact_cy_max": 547.3803994351731,  # was 3000
}
_TUNED_NOTE = ("the human-energetics searches (optim/scenarios/human_*.toml, issue 15) chose the nominal "
               "value so the nominal body walks like a person")


def _tuned(spec: ParamSpec) -> ParamSpec:
    if spec.name not in TUNED:
        return spec
    return dataclasses.replace(spec, nominal=TUNED[spec.name],
                               source=f"{spec.source}; literature/assumed value {spec.nominal:.4g}, replaced: "
                                      f"{_TUNED_NOTE}")


NEURO_PARAMS = tuple(_tuned(s) for s in NEURO_PARAMS)

ALL_PARAMS: tuple[ParamSpec, ...] = BODY_PARAMS + NEURO_PARAMS
PARAM_NAMES: tuple[str, ...] = tuple(s.name for s in ALL_PARAMS)
PARAM_INDEX: dict[str, int] = {n: i for i, n in enumerate(PARAM_NAMES)}
_NOMINAL: dict[str, float] = {s.name: s.nominal for s in ALL_PARAMS}
N_PARAMS = len(ALL_PARAMS)
OPTIMISED: tuple[str, ...] = tuple(s.name for s in ALL_PARAMS if s.optimised)
assert len(PARAM_NAMES) == len(PARAM_INDEX), "duplicate parameter name"
assert len(OPTIMISED) == 28, f"expected the paper's 28 optimisation parameters, got {len(OPTIMISED)}"


def nominal_params(body: np.ndarray | None = None) -> np.ndarray:
    """Nominal walker parameter vector; ``body`` replaces the first 21 (segment) entries."""
    p = np.array([s.nominal for s in ALL_PARAMS], dtype=float)
    if body is not None:
        body = np.asarray(body, dtype=float).ravel()
        if body.shape != (len(BODY_PARAMS),):
            raise ValueError(f"body parameters must have {len(BODY_PARAMS)} entries, got {body.shape}")
        p[: len(BODY_PARAMS)] = body
    return p


def nominal(name: str) -> float:
    """The table's nominal value of parameter ``name`` (the defaults of
    :class:`neuromech.muscle.HillParams`, :class:`neuromech.contact.ContactParams`, ... come from
    here, so every constant has one place)."""
    return _NOMINAL[name]


def validate(p: np.ndarray) -> np.ndarray:
    """Check type, shape, finiteness and bounds; raise ValueError naming every offending
    parameter (a :class:`eom.params.FieldTypeError`, also a TypeError, for entries that are not
    real numbers: str, None, bool, complex, containers)."""
    from eom.params import real_vector

    p = real_vector(p, PARAM_NAMES)
    bad = [f"{s.name} = {float(v)!r} {s.unit} (allowed [{s.lower}, {s.upper}])"
           for s, v in zip(ALL_PARAMS, p) if not (np.isfinite(v) and s.lower <= v <= s.upper)]
    if bad:
        raise ValueError("parameter(s) out of bounds: " + "; ".join(bad))
    return p


def with_values(p: np.ndarray, values: dict[str, float]) -> np.ndarray:
    """Copy of ``p`` with named entries replaced; unknown names and non-finite values raise
    ValueError, values that are not real numbers (str, None, bool, complex, lists, dicts) a
    :class:`eom.params.FieldTypeError` (a TypeError and a ValueError), each naming the field.
    Bounds are checked by :func:`validate`."""
    from collections.abc import Mapping

    from eom.params import FieldTypeError, real_field, real_vector

    if not isinstance(values, Mapping):
        raise FieldTypeError(f"values must be a mapping of parameter names to numbers, got {type(values).__name__}")
    odd = [k for k in values if not isinstance(k, str)]
    if odd:
        raise FieldTypeError(f"parameter names must be strings, got {odd!r}")
    unknown = sorted(set(values) - set(PARAM_INDEX))
    if unknown:
        raise ValueError(f"unknown parameter(s) {unknown}")
    out = real_vector(p, PARAM_NAMES).copy()
    for k, v in values.items():
        x = real_field(f"parameter {k!r}", v)
        if not math.isfinite(x):
            raise ValueError(f"parameter {k!r} = {x!r} is not a finite number")
        out[PARAM_INDEX[k]] = x
    return out


def optimised_bounds() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of the 28 optimisation parameters, ordered as OPTIMISED."""
    specs = [s for s in ALL_PARAMS if s.optimised]
    return np.array([s.lower for s in specs]), np.array([s.upper for s in specs])


#: The published sources the table's source column names (author, year, title; code by repository and file).
SOURCES: tuple[tuple[str, str], ...] = (
    ("Endo & Herr 2014", "Endo K, Herr H (2014) A model of muscle-tendon function in human walking at self-selected "
                         "speed. IEEE Trans Neural Syst Rehabil Eng 22(2):352-362, doi:10.1109/TNSRE.2013.2291903"),
    ("G&H 2010", "Geyer H, Herr H (2010) A muscle-reflex model that encodes principles of legged mechanics produces "
                 "human walking dynamics and muscle activities. IEEE Trans Neural Syst Rehabil Eng 18(3):263-273, "
                 "doi:10.1109/TNSRE.2010.2047592"),
    ("Geyer's 2006 model scripts", "H. Geyer, nms_model_MechInit.m and nms_model_ControlInit.m (headers 'H.Geyer, "
                                   "5 October 2006') and the Simulink model nms_model.mdl they parametrise, the model "
                                   "of G&H 2010; public copy in the GitHub repository icoderaven/bio-opt, folder "
                                   "hmodel/. The G&H values of this table are read from these files (the paper's own "
                                   "tables were not available to us)"),
    ("SCONE's ControllerGH2010", "T. Geijtenbeek, SCONE, scenarios/Tutorials/data/ControllerGH2010.scone (GitHub "
                                 "repository opensim-org/SCONE): the G&H 2010 reflex controller, its values labelled "
                                 "with the paper's symbols"),
    ("Winter 1991", "Winter DA (1991) The Biomechanics and Motor Control of Human Gait: Normal, Elderly and "
                    "Pathological, 2nd ed. University of Waterloo Press (the normal-cadence ensemble shipped in "
                    "neuromech/data/winter1991_normal_cadence, see its README)"),
    ("Riener & Edrich 1999", "Riener R, Edrich T (1999) Identification of passive elastic joint moments in the lower "
                             "extremities. J Biomech 32(5):539-544"),
    ("Hill tendons", "Zajac FE (1989) Muscle and tendon: properties, models, scaling, and application to "
                     "biomechanics and motor control. Crit Rev Biomed Eng 17:359-411; Maganaris CN, Paul JP (2002) "
                     "J Biomech 35:1639-1646; Magnusson SP et al. (2003) Scand J Med Sci Sports 13:211-223; "
                     "Lichtwark GA, Wilson AM (2005) J Exp Biol 208:4715-4725 [M] (tendon strain at maximal force, "
                     "TENDON_STRAIN_MAX)"),
    ("SIMBICON", "Yin K, Loken K, van de Panne M (2007) SIMBICON: simple biped locomotion control. ACM Trans "
                 "Graph 26(3):105 [M] (the swing-hip target's feedback on the centre of mass's distance and "
                 "velocity)"),
)


#: The largest strain of a Hill unit's tendon at F_max (``F_max / (k l_slack)``) a human tendon
#: survives: tendons are modelled at 3.3 % (Zajac 1989) or 4 % (G&H's ``eps_ref``, the nominal
#: stiffnesses here); in vivo, human tendons and aponeuroses stretch 4-8 % at maximal voluntary force
#: (Maganaris & Paul 2002; Magnusson et al. 2003; Lichtwark & Wilson 2005) and fail near 10-15 %
#: ([M]).  Beyond it the "tendon" is a spring no human has (issue 15; docs/energetics.md).  The MTU
#: length is ``l_opt + l_slack`` at the reference angle (:func:`neuromech.mtu.hill_mtu_length`), so
#: ``l_slack`` cancels out of the dynamics: it only sets this strain.
TENDON_STRAIN_MAX = 0.10


def tendon_strain_at_fmax(p: np.ndarray) -> dict[str, float]:
    """``{unit: F_max / (k l_slack)}`` of the Hill units (APF, HE, HF): the tendon's strain
    (dimensionless, of its slack length) at the maximal isometric force, for a parameter vector
    ``p``; compare with :data:`TENDON_STRAIN_MAX`."""
    from neuromech.mtu import HILL

    p = np.asarray(p, dtype=float)

    def g(name: str) -> float:
        return float(p[PARAM_INDEX[name]])
    return {u.name: g(f"{u.name}_f_max") / (g(f"{u.name}_k") * g(f"{u.name}_l_slack")) for u in HILL}


def markdown_table() -> str:
    """The parameter table as Markdown (``docs/parameters.md`` is generated from it)."""
    rows = ["| # | name | unit | nominal | lower | upper | optimised | description | source |",
            "|---|---|---|---|---|---|---|---|---|"]
    for i, s in enumerate(ALL_PARAMS):
        rows.append(f"| {i} | `{s.name}` | {s.unit} | {s.nominal:.6g} | {s.lower:.6g} | {s.upper:.6g} | "
                    f"{'yes' if s.optimised else ''} | {s.description} | {s.source.replace('|', '/')} |")
    return ("# Walker parameters\n\nGenerated by `python -m neuromech.params > docs/parameters.md` from "
            "`neuromech/params.py` (the one place they are defined).\nThe 28 parameters marked *optimised* are "
            "Endo & Herr's optimisation parameters (Section II-E).\n\n" + "\n".join(rows) + "\n\n## Sources\n\n"
            + "\n".join(f"- **{k}**: {v}." for k, v in SOURCES)
            + "\n- **est.**, **[M]**, **assumed**, **ours**: see the docstring of `neuromech/params.py` "
              "(our estimate; recalled from memory, not verified; no source; our choice).\n")


def main(argv: list[str] | None = None) -> int:
    """``python -m neuromech.params``: print the parameter table (Markdown); no arguments."""
    import sys

    argv = sys.argv[1:] if argv is None else argv
    if argv:
        print("usage: python -m neuromech.params > docs/parameters.md (no arguments)", file=sys.stderr)
        return 2
    print(markdown_table(), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
