"""The closed-loop walker as one CasADi step function ``x_next = step(x, p)``.

Body (:mod:`eom`), muscles (:mod:`neuromech.muscle`), clutch springs
(:mod:`neuromech.clutch`), ground contact and joint limits (:mod:`neuromech.contact`),
reflexes (:mod:`neuromech.reflex`), state machines (:mod:`neuromech.fsm`), exact delays
(:mod:`neuromech.delay`) and metabolic accumulators all live in the state vector ``x`` whose
blocks are listed by :func:`state_layout`; ``p`` is the parameter vector of
:mod:`neuromech.params`.

Integrator: semi-implicit (symplectic) Euler for the body, first order, fixed step
``dt`` (default 0.5 ms; 1 ms runs twice as fast but is markedly less accurate, see the
README): ``qd' = qd + dt qdd``, ``q' = q + dt qd'``, with the contact and
joint-limit forces taken linearly implicitly: ``(M + dt D) qdd = F(q, qd)``, where
``D = sum (c + dt k) J^T J`` over the loaded contact points (and the same on the joints for the
limits), so Geyer's large damping and stiffness on the light foot cannot destabilise the step.  Fibre lengths
use a linearly implicit Euler step (their CE-tendon dynamics are stiff at low activation),
activations the exact exponential update for a stimulation held over the step.  Gait events
are detected within the step (contact loads at step n, knee-velocity sign changes between n
and n+1) and move the state machines; a clutch engaged at a transition locks at the unit
length of step n+1.

The step is composed of small pure functions, one per physical part, each returning a named
tuple: :func:`ground_contact` (contact points by name, ``heel_r`` ...), :func:`hill_unit`,
:func:`clutch_unit`, :func:`joint_limits`, :func:`controls` (reflexes and PD), :func:`foot_events`;
:func:`terms` assembles them and the body's dynamics into :class:`Terms`, from which
:func:`next_state` and :func:`outputs` are both built (once, :func:`_functions`).  State-machine
states are the IntEnums of :mod:`neuromech.fsm`.

``chunk(x0, p) -> (X, Y)`` runs ``n_record`` samples of ``substeps`` steps each (``fold``
inside ``mapaccum``, so the C code is a loop, not an unrolled graph) and returns the state
and the recorded outputs (:func:`output_layout`) after each sample.

Perturbations (:mod:`neuromech.environment`): a ``SimConfig`` with ``push_slots`` or
``ground_knots`` > 0 builds a second walker whose step, outputs and chunk take one more input,
the environment vector ``e`` (pushes on the HAT's centre of mass as generalized forces, the
ground profile under the contact points, the slope as tilted gravity), read in the step like
``p``; only :func:`ground_contact` and the body's forcing in :func:`terms` use it.  The default
configuration builds the plain ``walker_step(x, p)``, unchanged.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import casadi as ca

from eom.derive import CONTACT_FORCES, COORDINATES, N_Q
from eom.functions import body_functions, spd_solve
from eom.params import N_BODY_PARAMS, total_mass
from neuromech import clutch, contact, criteria, delay, environment, fsm, metabolics, mtu, muscle, reflex
from neuromech.checks import check_config_fields
from neuromech.layout import Layout
from neuromech.params import N_PARAMS, PARAM_NAMES

LEGS = ("r", "l")
JOINTS = ("hip", "knee", "ankle")  # order of a leg's joints in LEG_Q and in its torques
#: hip, knee, ankle of each leg in q (:data:`eom.derive.COORDINATES`)
LEG_Q = {leg: slice(COORDINATES.index(f"hip_{leg}"), COORDINATES.index(f"ankle_{leg}") + 1) for leg in LEGS}
PITCH = COORDINATES.index("pitch")  # HAT pitch in q
POINTS = ("heel", "ball")
#: the body's contact points by name (``heel_r``, ...): index of the point's x in the body's
#: ``contact_points`` and ``fext`` vectors (its y follows; :data:`eom.derive.CONTACT_FORCES`)
POINT_INDEX = {f"{pt}_{leg}": CONTACT_FORCES.index(f"{pt}_{leg}_x") for leg in LEGS for pt in POINTS}
N_HILL, N_CLUTCH = len(mtu.HILL), len(mtu.CLUTCH)
#: the non-muscle sources and sinks of mechanical energy, in the order of the ``W_other`` block
#: of the state (:func:`other_powers`); ``push`` is the work of the environment's pushes on the
#: trunk (:mod:`neuromech.environment`), 0 in the plain walker
OTHER_WORKS = ("ankle_pd", "joint_limits", "contact", "push")


@dataclass(frozen=True)
class SimConfig:
    """Compile-time settings of the walker (they change the generated code's structure).

    ``delay_ankle``/``delay_hip``: feedback delays (s), Geyer & Herr 2010 (20 ms ankle, 5 ms
    hip; Geyer's 2006 model scripts); they must be multiples of ``dt``.
    """

    dt: float = 5e-4
    substeps: int = 10           # steps per recorded sample (record rate 1/(dt*substeps))
    n_record: int = 100          # samples per compiled chunk
    delay_ankle: float = 0.020
    delay_hip: float = 0.005
    #: slots of the environment input ``e`` (:mod:`neuromech.environment`): pushes on the trunk
    #: and knots of a ground profile; both 0 (the default) build the plain ``walker_step(x, p)``
    push_slots: int = 0
    ground_knots: int = 0

    def __post_init__(self):
        check_config_fields(self)  # wrong types name their field
        for f, hi in (("push_slots", 64), ("ground_knots", 1024)):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= hi:
                raise ValueError(f"cfg.{f} = {v!r}: expected an integer in [0, {hi}]")
        if self.ground_knots == 1:
            raise ValueError("cfg.ground_knots = 1: a ground profile needs 0 or >= 2 knots")
        if not (1e-5 <= self.dt <= 5e-3):
            raise ValueError(f"dt = {self.dt} s is outside the allowed range [1e-5, 5e-3] s")
        if self.substeps < 1 or self.n_record < 1:
            raise ValueError("substeps and n_record must be >= 1")
        delay.delay_steps(self.delay_ankle, self.dt)
        delay.delay_steps(self.delay_hip, self.dt)

    @property
    def n_ankle(self) -> int:
        return delay.delay_steps(self.delay_ankle, self.dt)

    @property
    def n_hip(self) -> int:
        return delay.delay_steps(self.delay_hip, self.dt)

    @property
    def record_dt(self) -> float:
        return self.dt * self.substeps

    @property
    def perturbable(self) -> bool:
        """The step takes the environment input: ``walker_step(x, p, e)``."""
        return self.push_slots > 0 or self.ground_knots > 0

    @property
    def n_env(self) -> int:
        """Length of the environment input ``e`` (0 for the plain walker)."""
        return environment.environment_size(self.push_slots, self.ground_knots) if self.perturbable else 0


def state_layout(cfg: SimConfig) -> Layout:
    from eom.derive import COORDINATE_UNITS, COORDINATES

    L = Layout()
    L.add("q", N_Q, COORDINATE_UNITS, list(COORDINATES))
    L.add("qd", N_Q, [f"{u}/s" for u in COORDINATE_UNITS], [f"{c}_d" for c in COORDINATES])
    for leg in LEGS:
        L.add(f"lce_{leg}", N_HILL, "m", [f"lce_{u.name}_{leg}" for u in mtu.HILL])
        L.add(f"act_{leg}", N_HILL, "-", [f"act_{u.name}_{leg}" for u in mtu.HILL])
        L.add(f"cmode_{leg}", N_CLUTCH, "-", [f"clutch_mode_{u.name}_{leg}" for u in mtu.CLUTCH])
        L.add(f"clock_{leg}", N_CLUTCH, "m", [f"clutch_lock_{u.name}_{leg}" for u in mtu.CLUTCH])
        L.add(f"anchor_{leg}", 2, "m", [f"anchor_{pt}_{leg}" for pt in POINTS])
        L.add(f"sliding_{leg}", 2, "-", [f"sliding_{pt}_{leg}" for pt in POINTS])
        L.add(f"fsm_{leg}", 5, ["-", "-", "-", "-", "s"], [f"fsm_ankle_{leg}", f"fsm_knee_{leg}", f"fsm_hip_{leg}",
                                                       f"knee_swing_flexed_{leg}", f"knee_state_time_{leg}"])
        L.add(f"loaded_{leg}", 3, ["-", "s", "s"], [f"foot_loaded_{leg}", f"foot_unloaded_time_{leg}",
                                                    f"foot_phase_time_{leg}"])
        L.add(f"grf_peak_{leg}", 1, "N", [f"grf_peak_y_{leg}"])
        for sig, unit in (("apf_F", "N"), ("apf_v", "m/s"), ("apf_l", "m")):
            L.add(f"buf_{sig}_{leg}", cfg.n_ankle, unit)
        L.add(f"buf_thigh_{leg}", cfg.n_hip, "rad")
        L.add(f"buf_thigh_rate_{leg}", cfg.n_hip, "rad/s")
        L.add(f"buf_hf_l_{leg}", cfg.n_hip, "m")
    L.add("buf_pitch", cfg.n_hip, "rad")
    L.add("buf_pitch_rate", cfg.n_hip, "rad/s")
    L.add("time", 1, "s")
    units = [f"{u.name}_{leg}" for leg in LEGS for u in mtu.UNITS]
    L.add("E_met_kr", len(units), "J", [f"E_met_kr_{n}" for n in units])
    hill = [f"{u.name}_{leg}" for leg in LEGS for u in mtu.HILL]
    L.add("W_ce_pos", len(hill), "J", [f"W_ce_pos_{n}" for n in hill])
    L.add("W_ce_neg", len(hill), "J", [f"W_ce_neg_{n}" for n in hill])
    clutches = [f"{u.name}_{leg}" for leg in LEGS for u in mtu.CLUTCH]
    L.add("W_clutch_fibre", len(clutches), "J", [f"W_clutch_fibre_{n}" for n in clutches])
    L.add("W_other", len(OTHER_WORKS), "J", [f"W_{n}" for n in OTHER_WORKS])
    springs = [f"{n}_{leg}" for leg in LEGS for n in (*mtu.UNIT_NAMES, "LIG")]
    L.add("W_el_pos", len(springs), "J", [f"W_el_pos_{n}" for n in springs])
    joints = [f"{j}_{leg}" for leg in LEGS for j in ("hip", "knee", "ankle")]
    L.add("W_joint_pos", 6, "J", [f"W_joint_pos_{n}" for n in joints])
    L.add("W_joint_neg", 6, "J", [f"W_joint_neg_{n}" for n in joints])
    # appended last, so that every earlier column keeps its index
    L.add("heel_strikes", len(LEGS), "-", [f"heel_strikes_{leg}" for leg in LEGS])
    L.add("check", 2, ["-", "s"], ["check_flag", "check_time"])
    # the swing ankle PD's reference (rad): the ankle angle in stance, relaxing from the toe-off
    # angle to ankle_ref with time constant ankle_swing_tau in swing (reflex.ankle_swing_reference)
    L.add("ankle_swref", len(LEGS), "rad", [f"ankle_swing_ref_{leg}" for leg in LEGS])
    return L


def hill_params(unit: str, P) -> muscle.HillParams:
    """The :class:`neuromech.muscle.HillParams` of Hill unit ``unit`` from the parameter table
    (``P`` maps names to values or symbols)."""
    return muscle.HillParams(f_max=P[f"{unit}_f_max"], l_opt=P[f"{unit}_l_opt"], v_max=P[f"{unit}_v_max"],
                             l_slack=P[f"{unit}_l_slack"], k_se=P[f"{unit}_k"], w=P["muscle_w"],
                             c=P["muscle_c"], K=P["muscle_K"], N=P["muscle_N"], tau_act=P["tau_act"])


_hill_params = hill_params  # the name neuromech.simulate imports


# --- the physical parts of one step: pure functions of the state at step n ---------------------


class ContactPoint(NamedTuple):
    """Ground reaction on one contact point (N, world axes), its stick-slip state for step n+1,
    and the stiffness (N/m) and damping (N s/m) acting now, for the linearly implicit step."""

    fx: ca.SX
    fy: ca.SX
    anchor_next: ca.SX
    sliding_next: ca.SX
    k_x: ca.SX
    c_x: ca.SX
    k_y: ca.SX
    c_y: ca.SX


def contact_params(P, weight) -> contact.ContactParams:
    """Ground-contact parameters of the table, stiffnesses scaled by the body weight (N)."""
    return contact.ContactParams(k_y=P["contact_ky_bw"] * weight, v_y_max=P["contact_vy_max"],
                                 k_x=P["contact_kx_bw"] * weight, v_x_max=P["contact_vx_max"],
                                 mu_stick=P["mu_stick"], mu_slide=P["mu_slide"], v_stick=P["v_stick"],
                                 c_y_max=P["contact_cy_max"], c_x_max=P["contact_cx_max"])


def ground_contact(cpos, cvel, S, cp: contact.ContactParams, ground=None) -> dict[str, ContactPoint]:
    """Every contact point by name (``heel_r``, ``ball_r``, ``heel_l``, ``ball_l``).

    ``ground(x, xd) -> (h, h_rate)``: the ground height (m) under a point and its rate (m/s)
    (:func:`neuromech.environment.ground_height`); the point's height is measured from it
    (vertically); None: the ground is ``y = 0``."""
    points = {}
    for leg in LEGS:
        for k, pt in enumerate(POINTS):
            i = POINT_INDEX[f"{pt}_{leg}"]
            y, yd = cpos[i + 1], cvel[i + 1]
            if ground is not None:
                h, h_rate = ground(cpos[i], cvel[i])
                y, yd = y - h, yd - h_rate
            fx, fy, a1, s1, (kx, cx), (ky, cy) = contact.contact_point_force(
                y, yd, cpos[i], cvel[i], S[f"anchor_{leg}"][k], S[f"sliding_{leg}"][k], cp,
                with_damping=True)
            points[f"{pt}_{leg}"] = ContactPoint(fx, fy, a1, s1, kx, cx, ky, cy)
    return points


def contact_damping(points: dict[str, ContactPoint], jac, dt: float):
    """``D = sum (c + dt k) J^T J`` over the contact points in generalized coordinates (their
    velocities are ``J qd``), for the linearly implicit step."""
    D = ca.SX.zeros(N_Q, N_Q)
    for name, c in points.items():
        i = POINT_INDEX[name]
        D = (D + (c.c_x + dt * c.k_x) * ca.mtimes(jac[i, :].T, jac[i, :])
             + (c.c_y + dt * c.k_y) * ca.mtimes(jac[i + 1, :].T, jac[i + 1, :]))
    return D


class HillUnit(NamedTuple):
    """A Hill-type muscle-tendon unit at step n (lengths m, velocities m/s, < 0 shortening,
    force N).

    Two fibre velocities: ``v_ce`` is the force-velocity rule's velocity at step n (the soleus
    reflex's velocity signal); ``v_fibre = (lce_next - lce) / dt`` is what the fibre actually
    does in the step under the linearly implicit fibre-length step (at low activation it is up
    to ~3x smaller).  Every work and metabolic measure uses ``v_fibre``, so the fibre work is
    exactly ``F dl_ce`` and closes the energy balance (:func:`next_state`)."""

    params: muscle.HillParams
    l_mtu: ca.SX
    v_mtu: ca.SX
    lce: ca.SX
    act: ca.SX
    v_ce: ca.SX
    force: ca.SX
    lce_next: ca.SX
    v_fibre: ca.SX


def hill_unit(u: mtu.Unit, lce, act, ang, rate, dt: float, P) -> HillUnit:
    hp = hill_params(u.name, P)
    l_mtu = mtu.hill_mtu_length(u, ang, P)
    v_ce, f_se = muscle.fibre_velocity(lce, act, l_mtu, hp)
    lce1 = muscle.fibre_length_step(lce, act, l_mtu, dt, hp)
    return HillUnit(hp, l_mtu, mtu.length_rate(u, rate, P), lce, act, v_ce, f_se, lce1, (lce1 - lce) / dt)


class ClutchUnit(NamedTuple):
    """A clutch-spring unit at step n: tendon force (N), unit length change (m) and its rate
    (m/s), and its fibre velocity (m/s, + lengthening): 0 while the clutch holds, the unit's
    lengthening rate while its force is at the ``f_max`` cap (the fibre yields, a slipping
    clutch, :func:`neuromech.clutch.fibre_velocity`)."""

    force: ca.SX
    length: ca.SX
    rate: ca.SX
    v_fibre: ca.SX


def clutch_unit(u: mtu.Unit, mode, lock, ang, rate, P) -> ClutchUnit:
    length = mtu.length_change(u, ang, P)
    k, f_max = P[f"{u.name}_k"], P[f"{u.name}_f_max"]
    f = clutch.clutch_force(mode, lock, length, k, f_max)
    v = mtu.length_rate(u, rate, P)
    return ClutchUnit(f, length, v, clutch.fibre_velocity(mode, lock, length, v, k, f_max))


class JointLimit(NamedTuple):
    """Soft joint-limit torque (N m) and the stiffness and damping acting now."""

    tau: ca.SX
    k: ca.SX
    c: ca.SX


def joint_limits(ang, rate, P) -> dict[str, JointLimit]:
    """Soft limits of a leg's joints (:data:`neuromech.contact.GEYER_LIMITS_RAD`), by joint."""
    out = {}
    for j, name in enumerate(JOINTS):
        lo, hi = contact.GEYER_LIMITS_RAD[name]
        out[name] = JointLimit(*contact.joint_limit_torque(ang[j], rate[j], lo, hi, P["limit_k"], P["limit_w_max"],
                                                           P["limit_c_max"], with_damping=True))
    return out


class Machines(NamedTuple):
    """A leg's state machines at step n (the ``fsm_<leg>`` block): ankle, knee and hip states
    (:class:`neuromech.fsm.Ankle`, ``Knee``, ``Hip``), the knee's swing-flexed flag, time (s)
    in the knee state."""

    ankle: ca.SX
    knee: ca.SX
    hip: ca.SX
    swing_flexed: ca.SX
    knee_time: ca.SX


class SoleusFeedback(NamedTuple):
    """The soleus (APF) reflex contributions to its stimulation, 0 outside ankle stance."""

    force: ca.SX
    velocity: ca.SX
    length: ca.SX


class Stimulation(NamedTuple):
    """Stimulation of each Hill muscle of a leg (clipped to [prestim, 1])."""

    APF: ca.SX
    HE: ca.SX
    HF: ca.SX


class Controls(NamedTuple):
    stim: Stimulation
    feedback: SoleusFeedback
    thigh: ca.SX        #: thigh angle in the world (hip - pitch), rad, undelayed
    thigh_rate: ca.SX


def foot_placement(com, comv, stance_x, P):
    """SIMBICON's foot placement (Yin, Loken & van de Panne 2007), added to the swing thigh
    references (rad, forward +): ``swing_fp_kv (v - swing_fp_v0) + swing_fp_kd d``, with ``v`` the
    centre of mass's forward velocity (m/s) and ``d`` its distance ahead of the stance foot (m).
    Faster, or further ahead, places the swing foot further forward.  Undelayed (the hip's own
    delay in Geyer & Herr 2010 is 5 ms); 0 with the nominal gains."""
    return P["swing_fp_kv"] * (comv[0] - P["swing_fp_v0"]) + P["swing_fp_kd"] * (com[0] - stance_x)


def controls(leg: str, sm: Machines, apf: HillUnit, hf: HillUnit, hip, hip_rate, pitch, pitch_rate, pitch_d,
             pitch_rate_d, leg_load, S, P, placement, speed) -> Controls:
    """Reflexes and PD controllers of a leg (delayed signals from the shift registers);
    ``placement`` (rad) is added to the swing thigh references (:func:`foot_placement`); ``speed``
    (m/s), the centre of mass's forward velocity, scales the soleus feedback by
    ``max(0, 1 + APF_speed_gain (APF_speed_ref - speed))`` (1 with the nominal gain 0)."""
    fF, fV, fL = reflex.apf_feedback(delay.delayed(S[f"buf_apf_F_{leg}"], apf.force),
                                     delay.delayed(S[f"buf_apf_v_{leg}"], apf.v_ce),
                                     delay.delayed(S[f"buf_apf_l_{leg}"], apf.lce), P)
    scale = ca.fmax(0.0, 1.0 + P["APF_speed_gain"] * (P["APF_speed_ref"] - speed))
    fF, fV, fL = fF * scale, fV * scale, fL * scale
    on = fsm.in_state(sm.ankle, fsm.Ankle.STANCE)
    fb = SoleusFeedback(ca.if_else(on, fF, 0.0), ca.if_else(on, fV, 0.0), ca.if_else(on, fL, 0.0))
    s_apf = reflex.clip_stim(ca.if_else(on, P["prestim"] + fF + fV + fL, P["prestim"]), P)
    thigh = hip - pitch
    thigh_rate = hip_rate - pitch_rate
    he_st, hf_st = reflex.hat_balance(pitch_d, pitch_rate_d, P, leg_load)
    # swing: protraction to thigh_ref1, then (knee state 1 in swing: after maximum knee
    # extension, or landed but not yet flat) retraction to thigh_ref1 - thigh_retract
    # swing_late_dref (issue 15, nominal 0) lowers the reference once the knee extends in late swing,
    # so that the flexor can hold a thigh angle it reaches instead of pulling towards thigh_ref1
    ref = ca.if_else(fsm.in_state(sm.knee, fsm.Knee.EARLY_STANCE), P["thigh_ref1"] - P["thigh_retract"],
                     ca.if_else(fsm.in_state(sm.knee, fsm.Knee.LATE_SWING), P["thigh_ref1"] - P["swing_late_dref"],
                                P["thigh_ref1"])) + placement
    he_sw, hf_sw = reflex.thigh_swing(delay.delayed(S[f"buf_thigh_{leg}"], thigh),
                                      delay.delayed(S[f"buf_thigh_rate_{leg}"], thigh_rate), ref, P, pitch_d,
                                      delay.delayed(S[f"buf_hf_l_{leg}"], hf.lce))
    stance = fsm.in_state(sm.hip, fsm.Hip.STANCE)
    s_he = reflex.clip_stim(ca.if_else(stance, he_st, he_sw), P)
    s_hf = reflex.clip_stim(ca.if_else(stance, hf_st, hf_sw), P)
    return Controls(Stimulation(s_apf, s_he, s_hf), fb, thigh, thigh_rate)


class FootEvents(NamedTuple):
    """Gait events of a foot at step n (loads at step n) and its contact state for step n+1."""

    heel_strike: ca.SX
    toe_off: ca.SX
    foot_flat: ca.SX
    loaded_next: ca.SX
    unloaded_time_next: ca.SX
    phase_time_next: ca.SX


def foot_events(heel: ContactPoint, ball: ContactPoint, loaded, thr, dt: float, P) -> FootEvents:
    """Debounced contact events (:func:`neuromech.fsm.foot_contact`); ``loaded`` is the
    ``loaded_<leg>`` block, ``thr`` the load (N) that counts as contact."""
    heel_l = heel.fy > thr
    ball_l = ball.fy > thr
    hs, to, loaded1, off1, phase1 = fsm.foot_contact(loaded[0], loaded[1], loaded[2], ca.logic_or(heel_l, ball_l),
                                                     dt, P["event_debounce"], P["swing_min"])
    # foot flat: the ball loaded while the foot is in contact (a landing on the ball is foot
    # flat at once)
    return FootEvents(hs, to, ca.logic_and(ball_l, loaded1 > 0.5), loaded1, off1, phase1)


class Leg(NamedTuple):
    """Everything of one leg at step n."""

    machines: Machines
    hill: dict[str, HillUnit]       #: by unit name (mtu.HILL)
    clutch: dict[str, ClutchUnit]   #: by unit name (mtu.CLUTCH)
    ligament: ca.SX                 #: hip ligament torque (N m)
    limits: dict[str, JointLimit]   #: by joint
    tau: tuple                      #: joint torques (hip, knee, ankle), N m, + in the + angle direction
    controls: Controls
    events: FootEvents
    ankle_pd: ca.SX                 #: swing ankle PD torque (N m, dorsiflexion +), 0 outside swing


def leg_torques(hill: dict[str, HillUnit], clutches: dict[str, ClutchUnit], t_lig, limits: dict[str, JointLimit],
                t_pd, P) -> tuple:
    """Joint torques (hip, knee, ankle) of a leg: muscles, clutches, ligament, limits, swing PD."""
    t = [0.0, 0.0, 0.0]
    for u in mtu.HILL:
        t = [a + b for a, b in zip(t, mtu.joint_torques(u, hill[u.name].force, P))]
    for u in mtu.CLUTCH:
        t = [a + b for a, b in zip(t, mtu.joint_torques(u, clutches[u.name].force, P))]
    t[0] = t[0] + t_lig
    for j, name in enumerate(JOINTS):
        t[j] = t[j] + limits[name].tau
    t[2] = t[2] + t_pd
    return tuple(t)


class Environment(NamedTuple):
    """What the environment input ``e`` does at step n (:func:`external_forces`): the push force
    on the HAT's centre of mass (2x1, N, world axes) with the Jacobian of that point's velocity
    w.r.t. ``qd`` (2x9), and the slope (rad, + uphill)."""

    push: ca.SX
    push_jac: ca.SX
    slope: ca.SX


class Terms(NamedTuple):
    """Everything computed from the state at step n, shared by the step and the outputs."""

    cfg: SimConfig
    S: dict          #: state blocks by name (:func:`state_layout`)
    P: dict          #: parameters by name
    points: dict[str, ContactPoint]
    legs: dict[str, Leg]
    pitch: ca.SX     #: HAT pitch (rad, forward +) from gravity's vertical: q's pitch minus the slope
    pitch_rate: ca.SX
    qdd: ca.SX
    pb: ca.SX        #: the body's parameters (the first N_BODY_PARAMS of p)
    jac: ca.SX       #: d(contact point velocities)/d(qd), the body's contact_points order
    env: Environment | None = None  #: the environment input's push and slope (perturbable walker)


def external_forces(x, q, qd, e, pb, cfg: SimConfig, mass, g) -> tuple:
    """Generalized forces (9x1) of the environment input ``e`` at state ``x``: the pushes on
    the HAT's centre of mass, ``J_hat^T f``, and the slope's tilt of gravity,
    ``m J_com^T g (-sin a, 1 - cos a)`` (:mod:`neuromech.environment`); ``mass`` the total mass
    (kg), ``g`` gravity (m/s^2).  ``J`` are the Jacobians of the centres of mass' velocities w.r.t. ``qd``.
    Returns the forces and the :class:`Environment` (the push's work and the slope's potential
    energy are booked from it: :func:`other_powers`, :func:`outputs`)."""
    L = state_layout(cfg)
    body = body_functions()
    _, svel, _, _ = body["segment_kinematics"](q, qd, pb)
    _, cmv = body["body_com"](q, qd, pb)
    j_hat = ca.jacobian(svel[0:2], x)[:, L["qd"]]  # the HAT is the first segment (eom.derive.SEGMENTS)
    j_com = ca.jacobian(cmv, x)[:, L["qd"]]
    fx, fy = environment.push_force(x[L["time"]][0], e, cfg.push_slots)
    a = environment.slope_angle(e, cfg.push_slots)
    dg = mass * g * ca.vertcat(-ca.sin(a), 1.0 - ca.cos(a))
    f = ca.vertcat(fx, fy)
    return ca.mtimes(j_hat.T, f) + ca.mtimes(j_com.T, dg), Environment(f, j_hat, a)


def terms(x, p, cfg: SimConfig, e=None) -> Terms:
    """Compose the step's physical parts at state ``x`` with parameters ``p`` (and, for a
    perturbable ``cfg``, the environment input ``e``: :mod:`neuromech.environment`)."""
    L = state_layout(cfg)
    S = {k: x[sl] for k, sl in L.blocks.items()}
    P = {n: p[i] for i, n in enumerate(PARAM_NAMES)}
    body = body_functions()
    pb = p[:N_BODY_PARAMS]
    q, qd = S["q"], S["qd"]
    cpos, cvel = body["contact_points"](q, qd, pb)
    weight = total_mass(P) * P["g"]
    ground = None
    if e is not None and cfg.ground_knots:
        def ground(xp, xpd):
            return environment.ground_height(xp, xpd, e, cfg.push_slots, cfg.ground_knots)
    points = ground_contact(cpos, cvel, S, contact_params(P, weight), ground)
    # D = damping + dt x stiffness of the contact points and joint limits in generalized
    # coordinates, for the linearly implicit step: contact velocities are J qd, so a point
    # with damping c and stiffness k adds (c + dt k) J^T J
    jac = ca.jacobian(cvel, x)[:, L["qd"]]
    D = contact_damping(points, jac, cfg.dt)
    thr = P["load_thr_bw"] * weight
    # the pitch the reflexes sense (the HAT's, and through it the thighs'): from gravity's vertical,
    # the vestibular reference (Geyer & Herr 2010), which on a slope (tilted gravity, + uphill) is
    # tilted forward by the slope's angle from the walker's y axis; on level ground q's pitch
    slope = 0.0 if e is None else environment.slope_angle(e, cfg.push_slots)
    pitch, pitch_rate = q[PITCH] - slope, qd[PITCH]
    pitch_d = delay.delayed(S["buf_pitch"], pitch)
    pitch_rate_d = delay.delayed(S["buf_pitch_rate"], pitch_rate)
    com, comv = body["body_com"](q, qd, pb)
    legs = {}
    for leg in LEGS:
        other = LEGS[1 - LEGS.index(leg)]
        stance_x = 0.5 * (cpos[POINT_INDEX[f"heel_{other}"]] + cpos[POINT_INDEX[f"ball_{other}"]])
        ang, rate = q[LEG_Q[leg]], qd[LEG_Q[leg]]
        st = S[f"fsm_{leg}"]
        sm = Machines(*(st[i] for i in range(5)))
        hill = {u.name: hill_unit(u, S[f"lce_{leg}"][k], S[f"act_{leg}"][k], ang, rate, cfg.dt, P)
                for k, u in enumerate(mtu.HILL)}
        clutches = {u.name: clutch_unit(u, S[f"cmode_{leg}"][k], S[f"clock_{leg}"][k], ang, rate, P)
                    for k, u in enumerate(mtu.CLUTCH)}
        t_lig = reflex.hip_ligament_torque(ang[0], P)
        limits = joint_limits(ang, rate, P)
        for j, name in enumerate(JOINTS):
            qi = LEG_Q[leg].start + j
            D[qi, qi] = D[qi, qi] + limits[name].c + cfg.dt * limits[name].k
        ref_pd = ca.if_else(P["ankle_swing_tau"] > 0.0, S["ankle_swref"][LEGS.index(leg)], P["ankle_ref"])
        t_pd = ca.if_else(fsm.in_state(sm.ankle, fsm.Ankle.SWING),
                          reflex.ankle_swing_torque(ang[2], rate[2], P, ref_pd), 0.0)
        heel, ball = points[f"heel_{leg}"], points[f"ball_{leg}"]
        leg_load = ca.fmin(1.0, (heel.fy + ball.fy) / weight)
        ctl = controls(leg, sm, hill["APF"], hill["HF"], ang[0], rate[0], pitch, pitch_rate, pitch_d, pitch_rate_d,
                       leg_load, S, P, foot_placement(com, comv, stance_x, P), comv[0])
        legs[leg] = Leg(sm, hill, clutches, t_lig, limits, leg_torques(hill, clutches, t_lig, limits, t_pd, P), ctl,
                        foot_events(heel, ball, S[f"loaded_{leg}"], thr, cfg.dt, P), t_pd)
    tau = ca.vertcat(*[t for leg in LEGS for t in legs[leg].tau])
    fext = ca.vertcat(*[f for name in sorted(POINT_INDEX, key=POINT_INDEX.get)
                         for f in (points[name].fx, points[name].fy)])
    # linearly implicit in contact and limit forces: (M + dt D) qdd = F, i.e. one Newton
    # step of backward Euler for them (D holds c + dt k), so the stiff contact cannot
    # destabilise the fixed step
    M, F = body["mass_forcing"](q, qd, tau, fext, pb)
    env = None
    if e is not None:
        F_env, env = external_forces(x, q, qd, e, pb, cfg, total_mass(P), P["g"])
        F = F + F_env
    return Terms(cfg, S, P, points, legs, pitch, pitch_rate, spd_solve(M + cfg.dt * D, F), pb, jac, env)


# --- power bookkeeping ------------------------------------------------------------------------


class UnitMetabolics(NamedTuple):
    """Metabolic power (W) of one unit: Krishnaswamy et al. 2011 (the paper's eq. 13), Umberger
    2003, Bhargava 2004 / Anderson-Pandy (``None`` where not asked for)."""

    kr: ca.SX | None
    um: ca.SX | None
    bh: ca.SX | None


def unit_metabolics(u: mtu.Unit, leg: Leg, P, models: tuple[str, ...] = ("kr", "um", "bh")) -> UnitMetabolics:
    """Hill units at their fibres' actual velocity (``v_fibre``).  Clutch units at l_opt with
    activation F/F_max, isometric while the clutch holds and lengthening at the unit's rate while
    it yields at ``f_max`` (:func:`neuromech.clutch.fibre_velocity`)."""
    frac = metabolics.DEFAULT_SLOW_TWITCH_FRACTION[u.muscle]  # slow-twitch fibre fraction
    if u.kind == "hill":
        h = leg.hill[u.name]
        hp = h.params
        l_norm = h.lce / hp.l_opt
        v_norm = h.v_fibre / (hp.v_max * hp.l_opt)
        f_iso = muscle.force_length(l_norm, hp.w, hp.c)
        f_act = h.act * hp.f_max * f_iso * muscle.force_velocity(v_norm, hp.K, hp.N)
        act, exc, v_ce, f_max, l_opt, v_max = (h.act, getattr(leg.controls.stim, u.name), h.v_fibre, hp.f_max,
                                               hp.l_opt, hp.v_max)
    else:
        f_max, l_opt, v_max = P[f"{u.name}_f_max"], P[f"{u.name}_l_opt"], P["clutch_v_max"]
        f_act = leg.clutch[u.name].force
        act = exc = f_act / f_max
        l_norm, v_ce, f_iso = 1.0, leg.clutch[u.name].v_fibre, 1.0
    mass = metabolics.muscle_mass(f_max, l_opt)
    kr = metabolics.krishnaswamy_power(act, f_max, v_max * l_opt, v_ce) if "kr" in models else None
    um = (metabolics.umberger2003_power(exc, act, l_norm, v_ce / l_opt, f_act, f_iso, mass, 1.0 - frac, v_max,
                                        l_opt=l_opt) if "um" in models else None)
    bh = metabolics.bhargava2004_power(exc, act, l_norm, v_ce, f_act, f_iso, mass, frac) if "bh" in models else None
    return UnitMetabolics(kr, um, bh)


def metabolic_powers(T: Terms, models: tuple[str, ...] = ("kr", "um", "bh")) -> UnitMetabolics:
    """``kr``: per unit (list, r then l, UNITS order); ``um``, ``bh``: totals over all units."""
    per = [unit_metabolics(u, T.legs[leg], T.P, models) for leg in LEGS for u in mtu.UNITS]
    um, bh = 0.0, 0.0
    for m in per:
        if "um" in models:
            um = um + m.um
        if "bh" in models:
            bh = bh + m.bh
    return UnitMetabolics([m.kr for m in per], um, bh)


class MechanicalPowers(NamedTuple):
    """CE power of each Hill muscle, fibre power of each clutch unit (<= 0: only a yielding
    clutch does work), elastic power of each spring (+ ligament), joint powers (W); lists ordered
    as the accumulator blocks of the state.  Fibre powers use the fibres' actual velocities
    (``v_fibre``)."""

    ce: list
    clutch_fibre: list
    el: list
    joint: list


def mechanical_powers(T: Terms, q1) -> MechanicalPowers:
    """Powers over the step to the positions ``q1``.  A Hill unit's fibre and tendon powers use
    the mean of its force at the start and at the end of the step (the end from ``q1`` and
    ``lce_next``) times their actual displacements, i.e. the work of a force that varies
    linearly over the step: with the start force alone, a fibre that yields in one step under an
    eccentric overload (``f_V > N``: it lengthens at ~``v_max``) was charged the whole step at
    the high force, and the books did not close (issue 15)."""
    ce, cf, el, joint = [], [], [], []
    qd, dt = T.S["qd"], T.cfg.dt
    for leg in LEGS:
        lg = T.legs[leg]
        for u in mtu.HILL:
            h = lg.hill[u.name]
            l_mtu1 = mtu.hill_mtu_length(u, q1[LEG_Q[leg]], T.P)
            f_mean = 0.5 * (h.force + muscle.tendon_force(l_mtu1 - h.lce_next, h.params.k_se, h.params.l_slack))
            ce.append(-f_mean * h.v_fibre)           # + when the fibre shortens under load
            el.append(-f_mean * ((l_mtu1 - h.l_mtu) / dt - h.v_fibre))  # + when the tendon recoils
        for u in mtu.CLUTCH:
            c = lg.clutch[u.name]
            cf.append(-c.force * c.v_fibre)          # <= 0: the yielding fibre absorbs work
        for u in mtu.CLUTCH:
            c = lg.clutch[u.name]
            el.append(-c.force * (c.rate - c.v_fibre))
        el.append(lg.ligament * qd[LEG_Q[leg]][0])   # + when the ligament returns energy
        for j in range(3):
            joint.append(lg.tau[j] * qd[LEG_Q[leg]][j])
    return MechanicalPowers(ce, cf, el, joint)


def other_powers(T: Terms, qd1) -> list:
    """Power (W) into the body of the swing ankle PD, the soft joint limits, the ground contact
    and the environment's push (:data:`OTHER_WORKS`) over the step to ``qd1``, with the forces
    the linearly implicit step actually applies (a stiffness k and damping c acting now add
    ``-(c + dt k) (J qd1 - J qd)``, see :func:`terms`; the push is the force of the step's time),
    each times the velocity ``qd1`` with which the step moves the body (for the push, of the
    HAT's centre of mass, ``J_hat qd1``).  With the muscles' fibre works they are the body's
    energy budget (``tests/test_energy_balance.py``); the slope's tilt of gravity is a
    potential, booked in ``E_potential`` (:func:`outputs`)."""
    dt, qd = T.cfg.dt, T.S["qd"]
    dqd = qd1 - qd
    pd, lim, con = 0.0, 0.0, 0.0
    for leg in LEGS:
        lg = T.legs[leg]
        i_ankle = LEG_Q[leg].start + 2
        pd = pd + lg.ankle_pd * qd1[i_ankle]
        for j, name in enumerate(JOINTS):
            qi = LEG_Q[leg].start + j
            lm = lg.limits[name]
            lim = lim + (lm.tau - (lm.c + dt * lm.k) * dqd[qi]) * qd1[qi]
    for name, c in T.points.items():
        i = POINT_INDEX[name]
        for row, f, k, cc in ((i, c.fx, c.k_x, c.c_x), (i + 1, c.fy, c.k_y, c.c_y)):
            v0, v1 = ca.mtimes(T.jac[row, :], dqd), ca.mtimes(T.jac[row, :], qd1)
            con = con + (f - (cc + dt * k) * v0) * v1
    push = 0.0 if T.env is None else ca.dot(T.env.push, ca.mtimes(T.env.push_jac, qd1))
    return [pd, lim, con, push]


# --- the step and the outputs ------------------------------------------------------------------


def next_machines(sm: Machines, ev: FootEvents, knee_rate, knee_rate1, knee1_angle, dt: float, P) -> Machines:
    """The state machines at step n+1 from the events of step n (knee-velocity sign changes
    between n and n+1)."""
    ankle1 = fsm.ankle_next(sm.ankle, ev.heel_strike, ev.foot_flat, ev.toe_off)
    ready = sm.knee_time >= P["knee_refractory"]
    knee1, flexed1 = fsm.knee_next(sm.knee, sm.swing_flexed, ev.heel_strike, ev.toe_off,
                                   ca.logic_and(ready, ca.logic_and(knee_rate > 0, knee_rate1 <= 0)),
                                   ca.logic_and(ready, ca.logic_and(knee_rate < 0, knee_rate1 >= 0)),
                                   knee1_angle <= P["knee_ref"],
                                   ca.logic_and(ev.loaded_next > 0.5, ev.phase_time_next >= P["knee_refractory"]))
    hip1 = fsm.hip_next(sm.hip, ev.foot_flat, ev.toe_off)
    knee_time1 = ca.if_else(sum(fsm.entered(sm.knee, knee1, k) for k in fsm.Knee) > 0, 0.0, sm.knee_time + dt)
    return Machines(ankle1, knee1, hip1, flexed1, knee_time1)


#: the machine and state in which each clutch unit engages (Fig. 2)
CLUTCH_ENGAGE = {"AD": ("ankle", fsm.Ankle.LOADING), "KE": ("knee", fsm.Knee.EARLY_STANCE),
                 "AKP": ("knee", fsm.Knee.LATE_STANCE), "KHA": ("knee", fsm.Knee.EARLY_SWING),
                 "KHP": ("knee", fsm.Knee.LATE_SWING), "KF": ("knee", fsm.Knee.LATE_SWING)}


def next_clutches(sm: Machines, sm1: Machines, mode, lock, ang1, P) -> tuple:
    """Clutch modes and locks at step n+1 (a clutch engaged at a transition locks at the unit
    length of step n+1)."""
    modes, locks = [], []
    for k, u in enumerate(mtu.CLUTCH):
        machine, state = CLUTCH_ENGAGE[u.name]
        s0, s1 = getattr(sm, machine), getattr(sm1, machine)
        m1, l1 = clutch.clutch_update(mode[k], lock[k], mtu.length_change(u, ang1, P), fsm.entered(s0, s1, state),
                                      fsm.in_state(s1, state), P[f"{u.name}_k"], P[f"{u.name}_f_max"])
        modes.append(m1)
        locks.append(l1)
    return ca.vertcat(*modes), ca.vertcat(*locks)


def next_state(T: Terms):
    """``x_next`` from the terms at step n (semi-implicit Euler; see the module docstring)."""
    S, P, dt = T.S, T.P, T.cfg.dt
    L = state_layout(T.cfg)
    q, qd = S["q"], S["qd"]
    qd1 = qd + dt * T.qdd
    q1 = q + dt * qd1
    new = {k: S[k] for k in L.blocks}
    new["q"], new["qd"] = q1, qd1
    for leg in LEGS:
        lg = T.legs[leg]
        ev = lg.events
        ki = COORDINATES.index(f"knee_{leg}")
        sm1 = next_machines(lg.machines, ev, qd[ki], qd1[ki], q1[ki], dt, P)
        new[f"fsm_{leg}"] = ca.vertcat(*sm1)
        new[f"loaded_{leg}"] = ca.vertcat(ev.loaded_next, ev.unloaded_time_next, ev.phase_time_next)
        # the foot's peak vertical force since its last heel strike, over every step (a record
        # sample misses the spike of a heel strike between samples)
        fy = T.points[f"heel_{leg}"].fy + T.points[f"ball_{leg}"].fy
        new[f"grf_peak_{leg}"] = ca.if_else(ev.heel_strike, fy, ca.fmax(S[f"grf_peak_{leg}"], fy))
        new[f"cmode_{leg}"], new[f"clock_{leg}"] = next_clutches(lg.machines, sm1, S[f"cmode_{leg}"],
                                                                 S[f"clock_{leg}"], q1[LEG_Q[leg]], P)
        lce1, act1 = [], []
        for u in mtu.HILL:
            h = lg.hill[u.name]
            lce1.append(h.lce_next)
            act1.append(muscle.activation_step(h.act, getattr(lg.controls.stim, u.name), dt, P["tau_act"]))
        new[f"lce_{leg}"], new[f"act_{leg}"] = ca.vertcat(*lce1), ca.vertcat(*act1)
        new[f"anchor_{leg}"] = ca.vertcat(*(T.points[f"{pt}_{leg}"].anchor_next for pt in POINTS))
        new[f"sliding_{leg}"] = ca.vertcat(*(T.points[f"{pt}_{leg}"].sliding_next for pt in POINTS))
        apf, ctl = lg.hill["APF"], lg.controls
        for sig, value in (("apf_F", apf.force), ("apf_v", apf.v_ce), ("apf_l", apf.lce), ("thigh", ctl.thigh),
                           ("thigh_rate", ctl.thigh_rate), ("hf_l", lg.hill["HF"].lce)):
            new[f"buf_{sig}_{leg}"] = delay.push(S[f"buf_{sig}_{leg}"], value)
    new["ankle_swref"] = ca.vertcat(*(
        reflex.ankle_swing_reference(S["ankle_swref"][i], q[LEG_Q[leg]][2],
                                     fsm.in_state(T.legs[leg].machines.ankle, fsm.Ankle.SWING), dt, P)
        for i, leg in enumerate(LEGS)))
    new["buf_pitch"] = delay.push(S["buf_pitch"], T.pitch)
    new["buf_pitch_rate"] = delay.push(S["buf_pitch_rate"], T.pitch_rate)
    new["time"] = S["time"] + dt
    # only the paper's metabolic model is integrated every step; Umberger and Bhargava are
    # recorded outputs (their pow/exp terms would cost ~35 % of the step), integrated from
    # the recorded samples by the trapezoid rule (neuromech.metrics)
    kr = metabolic_powers(T, ("kr",)).kr
    mech = mechanical_powers(T, q1)
    ce, el, joint = ca.vertcat(*mech.ce), ca.vertcat(*mech.el), ca.vertcat(*mech.joint)
    inc = {"E_met_kr": dt * ca.vertcat(*kr), "W_ce_pos": dt * ca.fmax(ce, 0), "W_ce_neg": dt * ca.fmin(ce, 0),
           "W_clutch_fibre": dt * ca.vertcat(*mech.clutch_fibre), "W_other": dt * ca.vertcat(*other_powers(T, qd1)),
           "W_el_pos": dt * ca.fmax(el, 0), "W_joint_pos": dt * ca.fmax(joint, 0),
           "W_joint_neg": dt * ca.fmin(joint, 0)}
    for k, v in inc.items():
        new[k] = S[k] + v
    # the model's own heel strikes, counted every step (a record misses those between samples)
    new["heel_strikes"] = S["heel_strikes"] + ca.vertcat(*(T.legs[leg].events.heel_strike for leg in LEGS))
    new["check"] = step_check(T, inc, new["time"])
    return ca.vertcat(*[new[k] for k in L.blocks])


def step_check(T: Terms, increments: dict, time1):
    """The ``check`` block at step n+1: ``(check_flag, check_time)``, ``(0, 0)`` until a step fails
    a check of :class:`neuromech.outcome.SampleChecker` (:func:`neuromech.criteria.step_checks`:
    the state at step n, the outputs the step computes, the accumulators' rates over the step),
    then the first failure's flag (1: a blow-up criterion, 2: a fall) and time (s, the state's
    clock), kept from then on.  The runner reads it after each chunk to find the step where a
    run failed between recorded samples (:func:`neuromech.runner.simulate`)."""
    from neuromech.criteria import ACCUMULATOR_BLOCKS

    L = state_layout(T.cfg)
    x = ca.vertcat(*[T.S[k] for k in L.blocks])
    if set(increments) != {k for k in L.blocks if k.startswith(ACCUMULATOR_BLOCKS)}:
        raise AssertionError("step_check: every accumulator block needs its increment")
    blown, fell, rate = criteria.step_checks(x, output_elements(T, costly=False), increments, T.P, L,
                                             output_layout(), T.cfg.dt)
    flag0, time0 = T.S["check"][0], T.S["check"][1]
    flag = ca.if_else(blown, 1.0, ca.if_else(fell, 2.0, ca.if_else(rate, 1.0, 0.0)))
    when = ca.if_else(ca.logic_or(blown, fell), T.S["time"][0], time1[0])
    done = flag0 != 0
    return ca.vertcat(ca.if_else(done, flag0, flag), ca.if_else(done, time0, ca.if_else(flag != 0, when, 0.0)))


def output_elements(T: Terms, costly: bool = True) -> dict:
    """The recorded outputs at step n by element name, in :func:`output_layout` order; with
    ``costly=False`` only the joint torques, ground forces and the units' forces, stimulations,
    fibre velocities, MTU lengths and ligament torques, which the step computes anyway (for its
    checks, :func:`step_check`)."""
    P = T.P
    el = 0.0
    y = {}
    for leg in LEGS:
        y[f"tau_{leg}"] = T.legs[leg].tau
    for leg in LEGS:
        y[f"grf_{leg}"] = [v for pt in POINTS for v in (T.points[f"{pt}_{leg}"].fx, T.points[f"{pt}_{leg}"].fy)]
    for leg in LEGS:
        lg = T.legs[leg]
        y[f"force_{leg}"] = [lg.hill[u.name].force if u.kind == "hill" else lg.clutch[u.name].force
                             for u in mtu.UNITS]
        y[f"stim_{leg}"] = [getattr(lg.controls.stim, u.name) for u in mtu.HILL]
        y[f"vce_{leg}"] = [lg.hill[u.name].v_fibre for u in mtu.HILL]
        y[f"lmtu_{leg}"] = [lg.hill[u.name].l_mtu for u in mtu.HILL]
        if costly:
            y[f"apf_fb_{leg}"] = list(lg.controls.feedback)
        y[f"lig_{leg}"] = [lg.ligament]
        for u in mtu.HILL:
            el = el + 0.5 * lg.hill[u.name].force ** 2 / P[f"{u.name}_k"]
        for u in mtu.CLUTCH:
            el = el + 0.5 * lg.clutch[u.name].force ** 2 / P[f"{u.name}_k"]
        el = el + 0.5 * lg.ligament ** 2 / P["lig_k"]
    Y = output_layout()
    out = {}
    for blk, vals in y.items():
        out.update(zip(Y.element_names[Y[blk]], vals))
    if not costly:
        return out
    body = body_functions()
    q, qd = T.S["q"], T.S["qd"]
    ke, pe = body["energy"](q, qd, T.pb)
    com, comv = body["body_com"](q, qd, T.pb)
    if T.env is not None:
        # on a slope the walker's axes are tilted by a: the potential energy of the true gravity is
        # m g (x sin a + y cos a) of the centre of mass, the body's m g y plus the tilt's share
        a = T.env.slope
        pe = pe + total_mass(P) * P["g"] * (com[0] * ca.sin(a) + com[1] * (ca.cos(a) - 1.0))
    met = metabolic_powers(T)
    out.update(zip(Y.element_names[Y["P_met_kr"]], met.kr))
    out["P_met_um"], out["P_met_bh"] = met.um, met.bh
    out.update(zip(Y.element_names[Y["energy"]], (ke, pe, el)))
    out.update(zip(Y.element_names[Y["com"]], (com[0], com[1], comv[0], comv[1])))
    if list(out) != Y.element_names:
        raise AssertionError("output_elements: not in output_layout order")
    return out


def outputs(T: Terms):
    """The recorded outputs at step n (:func:`output_layout`)."""
    return ca.vertcat(*output_elements(T).values())


@lru_cache(maxsize=8)
def _functions(cfg: SimConfig) -> tuple[ca.Function, ca.Function]:
    """``walker_step`` and ``walker_outputs``, built from one set of terms.

    (Computing the recorded outputs inside the next sample's first step, from its own terms,
    saves ~160 of ~6300 instructions per step but measured no faster, and its larger work vector
    made calls with DM arguments slower: the chunk evaluates them on their own.)"""
    L = state_layout(cfg)
    x = ca.SX.sym("x", L.size)
    p = ca.SX.sym("p", N_PARAMS)
    if cfg.perturbable:  # the environment input e (neuromech.environment): walker_step(x, p, e)
        e = ca.SX.sym("e", cfg.n_env)
        T = terms(x, p, cfg, e)
        args, names = [x, p, e], ["x", "p", "e"]
    else:
        T = terms(x, p, cfg)
        args, names = [x, p], ["x", "p"]
    step = ca.Function("walker_step", args, [next_state(T)], names, ["x_next"], {"cse": True})
    out = ca.Function("walker_outputs", args, [outputs(T)], names, ["y"], {"cse": True})
    return step, out


def instructions_per_step(cfg: SimConfig) -> float:
    """Scalar (SX) instructions a compiled chunk runs per step (:func:`chunk_functions`): the
    step and the recorded outputs' share."""
    step, out = _functions(cfg)
    return step.n_instructions() + out.n_instructions() / cfg.substeps


def step_function(cfg: SimConfig) -> ca.Function:
    """``walker_step(x, p) -> x_next`` as an SX function (``walker_step(x, p, e)`` for a
    perturbable ``cfg``)."""
    return _functions(cfg)[0]


def output_layout() -> Layout:
    """Recorded outputs, one column each (joint torques are + in the + angle direction)."""
    Y = Layout()
    for leg in LEGS:
        Y.add(f"tau_{leg}", 3, "N m", [f"tau_{j}_{leg}" for j in ("hip", "knee", "ankle")])
    for leg in LEGS:
        Y.add(f"grf_{leg}", 4, "N", [f"grf_{pt}_{ax}_{leg}" for pt in POINTS for ax in ("x", "y")])
    for leg in LEGS:
        Y.add(f"force_{leg}", len(mtu.UNITS), "N", [f"force_{u.name}_{leg}" for u in mtu.UNITS])
        Y.add(f"stim_{leg}", N_HILL, "-", [f"stim_{u.name}_{leg}" for u in mtu.HILL])
        Y.add(f"vce_{leg}", N_HILL, "m/s", [f"vce_{u.name}_{leg}" for u in mtu.HILL])
        Y.add(f"lmtu_{leg}", N_HILL, "m", [f"lmtu_{u.name}_{leg}" for u in mtu.HILL])
        Y.add(f"apf_fb_{leg}", 3, "-", [f"apf_fb_{k}_{leg}" for k in ("force", "velocity", "length")])
        Y.add(f"lig_{leg}", 1, "N m", [f"tau_ligament_{leg}"])
    units = [f"{u.name}_{leg}" for leg in LEGS for u in mtu.UNITS]
    Y.add("P_met_kr", len(units), "W", [f"P_met_kr_{n}" for n in units])
    Y.add("P_met_um", 1, "W")
    Y.add("P_met_bh", 1, "W")
    Y.add("energy", 3, "J", ["E_kinetic", "E_potential", "E_elastic"])
    Y.add("com", 4, ["m", "m", "m/s", "m/s"], ["com_x", "com_y", "com_vx", "com_vy"])
    return Y


def output_function(cfg: SimConfig) -> ca.Function:
    """``walker_outputs(x, p) -> y`` (see :func:`output_layout`)."""
    return _functions(cfg)[1]


def chunk_functions(cfg: SimConfig) -> dict[str, ca.Function]:
    """The functions compiled for a walker: one step, the outputs, and the chunk."""
    step = step_function(cfg)
    out = output_function(cfg)
    L = state_layout(cfg)
    x = ca.MX.sym("x", L.size)
    args = [ca.MX.sym("p", N_PARAMS)] + ([ca.MX.sym("e", cfg.n_env)] if cfg.perturbable else [])
    names = ["x", "p"] + (["e"] if cfg.perturbable else [])
    xn = (step.fold(cfg.substeps)(x, *(ca.repmat(a, 1, cfg.substeps) for a in args)) if cfg.substeps > 1
          else step(x, *args))
    sample = ca.Function("walker_sample", [x, *args], [xn, out(xn, *args)], names, ["x_next", "y"])
    chunk = sample.mapaccum("walker_chunk", cfg.n_record, [0], [0])
    return {"step": step, "outputs": out, "chunk": chunk}


_HERE = Path(__file__).parent
WALKER_SOURCES = tuple(_HERE / f for f in (
    "walker.py", "params.py", "muscle.py", "clutch.py", "contact.py", "delay.py", "fsm.py", "reflex.py",
    "metabolics.py", "mtu.py", "layout.py", "environment.py", "criteria.py")) + tuple(
    Path(__file__).parent.parent / "eom" / f for f in ("derive.py", "params.py", "sym2casadi.py", "functions.py",
                                                       "compile.py"))


@lru_cache(maxsize=8)
def load_walker(cfg: SimConfig | None = None, backend: str = "auto") -> dict[str, ca.Function]:
    """Compiled (cached) walker functions for ``cfg``: ``step``, ``outputs``, ``chunk``."""
    from eom.compile import load_or_build

    cfg = cfg or SimConfig()
    return load_or_build("walker", lambda: chunk_functions(cfg), WALKER_SOURCES, extra=asdict(cfg),
                         backend=backend)
