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

``chunk(x0, p) -> (X, Y)`` runs ``n_record`` samples of ``substeps`` steps each (``fold``
inside ``mapaccum``, so the C code is a loop, not an unrolled graph) and returns the state
and the recorded outputs (:func:`output_layout`) after each sample.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path

import casadi as ca

from eom.derive import N_Q
from eom.functions import body_functions, spd_solve
from eom.params import N_BODY_PARAMS, total_mass
from neuromech import clutch, contact, delay, fsm, metabolics, mtu, muscle, reflex
from neuromech.layout import Layout
from neuromech.params import N_PARAMS, PARAM_NAMES

LEGS = ("r", "l")
LEG_Q = {"r": slice(3, 6), "l": slice(6, 9)}  # hip, knee, ankle of each leg in q
POINTS = ("heel", "ball")
N_HILL, N_CLUTCH = len(mtu.HILL), len(mtu.CLUTCH)
#: slow-twitch fibre fraction per unit, for the Umberger and Bhargava models
SLOW_TWITCH = {"APF": "soleus", "HE": "gluteus_maximus", "HF": "iliopsoas", "AD": "tibialis_anterior",
               "AKP": "gastrocnemius", "KE": "vasti", "KF": "biceps_femoris_short", "KHP": "hamstrings",
               "KHA": "rectus_femoris"}


@dataclass(frozen=True)
class SimConfig:
    """Compile-time settings of the walker (they change the generated code's structure).

    ``delay_ankle``/``delay_hip``: feedback delays (s), Geyer & Herr 2010 (20 ms ankle, 5 ms
    hip; paper-numbers.md §2.8); they must be multiples of ``dt``.
    """

    dt: float = 5e-4
    substeps: int = 10           # steps per recorded sample (record rate 1/(dt*substeps))
    n_record: int = 100          # samples per compiled chunk
    delay_ankle: float = 0.020
    delay_hip: float = 0.005

    def __post_init__(self):
        from neuromech.outcome import check_config_fields

        check_config_fields(self)  # wrong types name their field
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
        for sig, unit in (("apf_F", "N"), ("apf_v", "m/s"), ("apf_l", "m")):
            L.add(f"buf_{sig}_{leg}", cfg.n_ankle, unit)
        L.add(f"buf_thigh_{leg}", cfg.n_hip, "rad")
        L.add(f"buf_thigh_rate_{leg}", cfg.n_hip, "rad/s")
    L.add("buf_pitch", cfg.n_hip, "rad")
    L.add("buf_pitch_rate", cfg.n_hip, "rad/s")
    L.add("time", 1, "s")
    units = [f"{u.name}_{leg}" for leg in LEGS for u in mtu.UNITS]
    L.add("E_met_kr", len(units), "J", [f"E_met_kr_{n}" for n in units])
    hill = [f"{u.name}_{leg}" for leg in LEGS for u in mtu.HILL]
    L.add("W_ce_pos", len(hill), "J", [f"W_ce_pos_{n}" for n in hill])
    L.add("W_ce_neg", len(hill), "J", [f"W_ce_neg_{n}" for n in hill])
    springs = [f"{n}_{leg}" for leg in LEGS for n in (*mtu.UNIT_NAMES, "LIG")]
    L.add("W_el_pos", len(springs), "J", [f"W_el_pos_{n}" for n in springs])
    joints = [f"{j}_{leg}" for leg in LEGS for j in ("hip", "knee", "ankle")]
    L.add("W_joint_pos", 6, "J", [f"W_joint_pos_{n}" for n in joints])
    L.add("W_joint_neg", 6, "J", [f"W_joint_neg_{n}" for n in joints])
    return L


def _hill_params(unit: str, P) -> muscle.HillParams:
    return muscle.HillParams(f_max=P[f"{unit}_f_max"], l_opt=P[f"{unit}_l_opt"], v_max=P[f"{unit}_v_max"],
                             l_slack=P[f"{unit}_l_slack"], k_se=P[f"{unit}_k"], w=P["muscle_w"],
                             c=P["muscle_c"], K=P["muscle_K"], N=P["muscle_N"], tau_act=P["tau_act"])


class _Terms:
    """Everything computed from the state at step n (shared by the step and the outputs)."""

    def __init__(self, x: ca.SX, p: ca.SX, cfg: SimConfig):
        L = state_layout(cfg)
        self.L, self.cfg = L, cfg
        S = {k: x[sl] for k, sl in L.blocks.items()}
        P = {n: p[i] for i, n in enumerate(PARAM_NAMES)}
        self.S, self.P = S, P
        body = body_functions()
        pb = p[:N_BODY_PARAMS]
        q, qd = S["q"], S["qd"]
        cpos, cvel = body["contact_points"](q, qd, pb)
        weight = total_mass(P) * P["g"]
        cp = contact.ContactParams(k_y=P["contact_ky_bw"] * weight, v_y_max=P["contact_vy_max"],
                                   k_x=P["contact_kx_bw"] * weight, v_x_max=P["contact_vx_max"],
                                   mu_stick=P["mu_stick"], mu_slide=P["mu_slide"], v_stick=P["v_stick"],
                                   c_y_max=P["contact_cy_max"], c_x_max=P["contact_cx_max"])
        fext, self.anchor_next, self.sliding_next = [], {}, {}
        self.fy, self.fx = {}, {}
        # D = damping + dt x stiffness of the contact points and joint limits in generalized
        # coordinates, for the linearly implicit step: contact velocities are J qd, so a point
        # with damping c and stiffness k adds (c + dt k) J^T J
        jac = ca.jacobian(cvel, x)[:, L["qd"]]
        D = ca.SX.zeros(N_Q, N_Q)
        for li, leg in enumerate(LEGS):
            an, sl = [], []
            for k, pt in enumerate(POINTS):
                i = 4 * li + 2 * k
                fx, fy, a1, s1, (kx, cx), (ky, cy) = contact.contact_point_force(
                    cpos[i + 1], cvel[i + 1], cpos[i], cvel[i], S[f"anchor_{leg}"][k], S[f"sliding_{leg}"][k], cp,
                    with_damping=True)
                D = (D + (cx + cfg.dt * kx) * ca.mtimes(jac[i, :].T, jac[i, :])
                     + (cy + cfg.dt * ky) * ca.mtimes(jac[i + 1, :].T, jac[i + 1, :]))
                fext += [fx, fy]
                self.fx[(leg, pt)], self.fy[(leg, pt)] = fx, fy
                an.append(a1)
                sl.append(s1)
            self.anchor_next[leg], self.sliding_next[leg] = ca.vertcat(*an), ca.vertcat(*sl)
        self.fext = ca.vertcat(*fext)
        thr = P["load_thr_bw"] * weight

        self.tau_parts: dict[str, list] = {}
        self.thigh: dict[str, tuple] = {}
        tau = []
        self.hill, self.clutch_f, self.stim, self.fb = {}, {}, {}, {}
        self.events, self.lig = {}, {}
        pitch, pitch_rate = q[2], qd[2]
        pitch_d = delay.delayed(S["buf_pitch"], pitch)
        pitch_rate_d = delay.delayed(S["buf_pitch_rate"], pitch_rate)
        for leg in LEGS:
            ang, rate = q[LEG_Q[leg]], qd[LEG_Q[leg]]
            hip, ankle = ang[0], ang[2]
            st = S[f"fsm_{leg}"]
            ankle_s, knee_s, hip_s = st[0], st[1], st[2]
            t_leg = [0.0, 0.0, 0.0]
            # Hill-type muscles
            hill = {}
            for k, u in enumerate(mtu.HILL):
                hp = _hill_params(u.name, P)
                l_mtu = mtu.hill_mtu_length(u, ang, P)
                v_mtu = mtu.length_rate(u, rate, P)
                lce, act = S[f"lce_{leg}"][k], S[f"act_{leg}"][k]
                v_ce, f_se = muscle.fibre_velocity(lce, act, l_mtu, hp)
                hill[u.name] = dict(hp=hp, l_mtu=l_mtu, v_mtu=v_mtu, lce=lce, act=act, v_ce=v_ce, force=f_se)
                t_leg = [a + b for a, b in zip(t_leg, mtu.joint_torques(u, f_se, P))]
            self.hill[leg] = hill
            # clutch springs
            cf = {}
            for k, u in enumerate(mtu.CLUTCH):
                length = mtu.length_change(u, ang, P)
                f = clutch.clutch_force(S[f"cmode_{leg}"][k], S[f"clock_{leg}"][k], length, P[f"{u.name}_k"],
                                        P[f"{u.name}_f_max"])
                cf[u.name] = dict(force=f, length=length, rate=mtu.length_rate(u, rate, P))
                t_leg = [a + b for a, b in zip(t_leg, mtu.joint_torques(u, f, P))]
            self.clutch_f[leg] = cf
            # hip ligament, joint limits, swing ankle PD
            t_lig = reflex.hip_ligament_torque(hip, P)
            self.lig[leg] = t_lig
            t_leg[0] = t_leg[0] + t_lig
            for j, name in enumerate(("hip", "knee", "ankle")):
                lo, hi = contact.GEYER_LIMITS_RAD[name]
                t_lim, k_lim, c_lim = contact.joint_limit_torque(ang[j], rate[j], lo, hi, P["limit_k"],
                                                                 P["limit_w_max"], P["limit_c_max"],
                                                                 with_damping=True)
                t_leg[j] = t_leg[j] + t_lim
                qi = LEG_Q[leg].start + j
                D[qi, qi] = D[qi, qi] + c_lim + cfg.dt * k_lim
            t_pd = ca.if_else(fsm.in_state(ankle_s, fsm.Ankle.SWING), reflex.ankle_swing_torque(ankle, rate[2], P), 0.0)
            t_leg[2] = t_leg[2] + t_pd
            tau += t_leg
            # stimulations
            apf = hill["APF"]
            fF, fV, fL = reflex.apf_feedback(delay.delayed(S[f"buf_apf_F_{leg}"], apf["force"]),
                                             delay.delayed(S[f"buf_apf_v_{leg}"], apf["v_ce"]),
                                             delay.delayed(S[f"buf_apf_l_{leg}"], apf["lce"]), P)
            on = fsm.in_state(ankle_s, fsm.Ankle.STANCE)
            self.fb[leg] = (ca.if_else(on, fF, 0.0), ca.if_else(on, fV, 0.0), ca.if_else(on, fL, 0.0))
            s_apf = reflex.clip_stim(ca.if_else(on, P["prestim"] + fF + fV + fL, P["prestim"]), P)
            thigh = hip - pitch
            thigh_rate = rate[0] - pitch_rate
            leg_load = ca.fmin(1.0, (self.fy[(leg, "heel")] + self.fy[(leg, "ball")]) / weight)
            he_st, hf_st = reflex.hat_balance(pitch_d, pitch_rate_d, P, leg_load)
            # swing: protraction to thigh_ref1, then (knee state 1 in swing: after maximum knee
            # extension, or landed but not yet flat) retraction to thigh_ref1 - thigh_retract
            ref = ca.if_else(fsm.in_state(knee_s, fsm.Knee.EARLY_STANCE), P["thigh_ref1"] - P["thigh_retract"],
                             P["thigh_ref1"])
            he_sw, hf_sw = reflex.thigh_swing(delay.delayed(S[f"buf_thigh_{leg}"], thigh),
                                              delay.delayed(S[f"buf_thigh_rate_{leg}"], thigh_rate), ref, P)
            stance = fsm.in_state(hip_s, fsm.Hip.STANCE)
            s_he = reflex.clip_stim(ca.if_else(stance, he_st, he_sw), P)
            s_hf = reflex.clip_stim(ca.if_else(stance, hf_st, hf_sw), P)
            self.stim[leg] = {"APF": s_apf, "HE": s_he, "HF": s_hf}
            self.thigh[leg] = (thigh, thigh_rate)
            # contact events (loads at step n)
            heel_l = self.fy[(leg, "heel")] > thr
            ball_l = self.fy[(leg, "ball")] > thr
            hs, to, loaded1, off1, phase1 = fsm.foot_contact(
                S[f"loaded_{leg}"][0], S[f"loaded_{leg}"][1], S[f"loaded_{leg}"][2], ca.logic_or(heel_l, ball_l),
                cfg.dt, P["event_debounce"], P["swing_min"])
            # foot flat: the ball loaded while the foot is in contact (a landing on the ball is
            # foot flat at once)
            self.events[leg] = dict(loaded_next=loaded1, unloaded_time_next=off1, phase_time_next=phase1,
                                    heel_strike=hs, toe_off=to, foot_flat=ca.logic_and(ball_l, loaded1 > 0.5))
            self.tau_parts[leg] = t_leg
        self.tau = ca.vertcat(*tau)
        # linearly implicit in contact and limit forces: (M + dt D) qdd = F, i.e. one Newton
        # step of backward Euler for them (D holds c + dt k), so the stiff contact cannot
        # destabilise the fixed step
        M, F = body["mass_forcing"](q, qd, self.tau, self.fext, pb)
        self.qdd = spd_solve(M + cfg.dt * D, F)
        self.pitch = (pitch, pitch_rate)

    # --- power bookkeeping --------------------------------------------------------
    def metabolic_powers(self, models: tuple[str, ...] = ("kr", "um", "bh")) -> dict:
        """Metabolic power (W): ``"kr"`` per unit (list, r then l, UNITS order; Krishnaswamy
        et al. 2011, the paper's eq. 13), ``"um"`` and ``"bh"`` totals over all units
        (Umberger 2003; Bhargava 2004 / Anderson-Pandy).  Clutch units are isometric at
        l_opt with activation F/F_max."""
        P = self.P
        out = {"kr": [], "um": 0.0, "bh": 0.0}
        for leg in LEGS:
            for u in mtu.UNITS:
                frac = metabolics.DEFAULT_SLOW_TWITCH_FRACTION[SLOW_TWITCH[u.name]]
                if u.kind == "hill":
                    h = self.hill[leg][u.name]
                    hp = h["hp"]
                    l_norm = h["lce"] / hp.l_opt
                    v_norm = h["v_ce"] / (hp.v_max * hp.l_opt)
                    f_iso = muscle.force_length(l_norm, hp.w, hp.c)
                    f_act = h["act"] * hp.f_max * f_iso * muscle.force_velocity(v_norm, hp.K, hp.N)
                    act, exc, v_ce, f_max, l_opt, v_max = (h["act"], self.stim[leg][u.name], h["v_ce"], hp.f_max,
                                                           hp.l_opt, hp.v_max)
                else:
                    f_max, l_opt, v_max = P[f"{u.name}_f_max"], P[f"{u.name}_l_opt"], P["clutch_v_max"]
                    f_act = self.clutch_f[leg][u.name]["force"]
                    act = exc = f_act / f_max
                    l_norm, v_ce, f_iso = 1.0, 0.0, 1.0
                mass = metabolics.muscle_mass(f_max, l_opt)
                if "kr" in models:
                    out["kr"].append(metabolics.krishnaswamy_power(act, f_max, v_max * l_opt, v_ce))
                if "um" in models:
                    out["um"] = out["um"] + metabolics.umberger2003_power(
                        exc, act, l_norm, v_ce / l_opt, f_act, f_iso, mass, 1.0 - frac, v_max, l_opt=l_opt)
                if "bh" in models:
                    out["bh"] = out["bh"] + metabolics.bhargava2004_power(exc, act, l_norm, v_ce, f_act, f_iso,
                                                                          mass, frac)
        return out

    def mechanical_powers(self):
        """CE power of each Hill muscle, elastic power of each spring (+ ligament), joint
        powers (W); lists ordered as the accumulator blocks of the state."""
        ce, el, joint = [], [], []
        qd = self.S["qd"]
        for leg in LEGS:
            for u in mtu.HILL:
                h = self.hill[leg][u.name]
                ce.append(-h["force"] * h["v_ce"])           # + when the fibre shortens under load
            for u in mtu.UNITS:
                if u.kind == "hill":
                    h = self.hill[leg][u.name]
                    el.append(-h["force"] * (h["v_mtu"] - h["v_ce"]))  # + when the tendon recoils
                else:
                    c = self.clutch_f[leg][u.name]
                    el.append(-c["force"] * c["rate"])
            el.append(self.lig[leg] * qd[LEG_Q[leg]][0])   # + when the ligament returns energy
            for j in range(3):
                joint.append(self.tau_parts[leg][j] * qd[LEG_Q[leg]][j])
        return ce, el, joint


def step_function(cfg: SimConfig) -> ca.Function:
    """``walker_step(x, p) -> x_next`` as an SX function."""
    L = state_layout(cfg)
    x = ca.SX.sym("x", L.size)
    p = ca.SX.sym("p", N_PARAMS)
    T = _Terms(x, p, cfg)
    S, P, dt = T.S, T.P, cfg.dt
    q, qd = S["q"], S["qd"]
    qd1 = qd + dt * T.qdd
    q1 = q + dt * qd1
    new = {k: S[k] for k in L.blocks}
    new["q"], new["qd"] = q1, qd1
    for leg in LEGS:
        ang1 = q1[LEG_Q[leg]]
        ki = LEG_Q[leg].start + 1
        ev = T.events[leg]
        st = S[f"fsm_{leg}"]
        ankle1 = fsm.ankle_next(st[0], ev["heel_strike"], ev["foot_flat"], ev["toe_off"])
        ready = st[4] >= P["knee_refractory"]
        knee1, flexed1 = fsm.knee_next(st[1], st[3], ev["heel_strike"], ev["toe_off"],
                                       ca.logic_and(ready, ca.logic_and(qd[ki] > 0, qd1[ki] <= 0)),
                                       ca.logic_and(ready, ca.logic_and(qd[ki] < 0, qd1[ki] >= 0)),
                                       q1[ki] <= P["knee_ref"],
                                       ca.logic_and(ev["loaded_next"] > 0.5,
                                                    ev["phase_time_next"] >= P["knee_refractory"]))
        hip1 = fsm.hip_next(st[2], ev["foot_flat"], ev["toe_off"])
        knee_time1 = ca.if_else(sum(fsm.entered(st[1], knee1, k) for k in fsm.Knee) > 0, 0.0, st[4] + dt)
        new[f"fsm_{leg}"] = ca.vertcat(ankle1, knee1, hip1, flexed1, knee_time1)
        new[f"loaded_{leg}"] = ca.vertcat(ev["loaded_next"], ev["unloaded_time_next"], ev["phase_time_next"])
        # the state in which each clutch unit engages (Fig. 2)
        engage_in = {"AD": (st[0], ankle1, fsm.Ankle.LOADING), "KE": (st[1], knee1, fsm.Knee.EARLY_STANCE),
                     "AKP": (st[1], knee1, fsm.Knee.LATE_STANCE), "KHA": (st[1], knee1, fsm.Knee.EARLY_SWING),
                     "KHP": (st[1], knee1, fsm.Knee.LATE_SWING), "KF": (st[1], knee1, fsm.Knee.LATE_SWING)}
        engage = {u: (fsm.entered(s0, s1, k), fsm.in_state(s1, k)) for u, (s0, s1, k) in engage_in.items()}
        modes, locks = [], []
        for k, u in enumerate(mtu.CLUTCH):
            e, active = engage[u.name]
            m1, l1 = clutch.clutch_update(S[f"cmode_{leg}"][k], S[f"clock_{leg}"][k],
                                          mtu.length_change(u, ang1, P), e, active, P[f"{u.name}_k"],
                                          P[f"{u.name}_f_max"])
            modes.append(m1)
            locks.append(l1)
        new[f"cmode_{leg}"], new[f"clock_{leg}"] = ca.vertcat(*modes), ca.vertcat(*locks)
        lce1, act1 = [], []
        for u in mtu.HILL:
            h = T.hill[leg][u.name]
            lce1.append(muscle.fibre_length_step(h["lce"], h["act"], h["l_mtu"], dt, h["hp"]))
            act1.append(muscle.activation_step(h["act"], T.stim[leg][u.name], dt, P["tau_act"]))
        new[f"lce_{leg}"], new[f"act_{leg}"] = ca.vertcat(*lce1), ca.vertcat(*act1)
        new[f"anchor_{leg}"], new[f"sliding_{leg}"] = T.anchor_next[leg], T.sliding_next[leg]
        apf = T.hill[leg]["APF"]
        new[f"buf_apf_F_{leg}"] = delay.push(S[f"buf_apf_F_{leg}"], apf["force"])
        new[f"buf_apf_v_{leg}"] = delay.push(S[f"buf_apf_v_{leg}"], apf["v_ce"])
        new[f"buf_apf_l_{leg}"] = delay.push(S[f"buf_apf_l_{leg}"], apf["lce"])
        thigh, thigh_rate = T.thigh[leg]
        new[f"buf_thigh_{leg}"] = delay.push(S[f"buf_thigh_{leg}"], thigh)
        new[f"buf_thigh_rate_{leg}"] = delay.push(S[f"buf_thigh_rate_{leg}"], thigh_rate)
    new["buf_pitch"] = delay.push(S["buf_pitch"], T.pitch[0])
    new["buf_pitch_rate"] = delay.push(S["buf_pitch_rate"], T.pitch[1])
    new["time"] = S["time"] + dt
    # only the paper's metabolic model is integrated every step; Umberger and Bhargava are
    # recorded outputs (their pow/exp terms would cost ~35 % of the step), integrated from
    # the recorded samples by the trapezoid rule (neuromech.report)
    kr = T.metabolic_powers(("kr",))["kr"]
    ce, el, joint = T.mechanical_powers()
    new["E_met_kr"] = S["E_met_kr"] + dt * ca.vertcat(*kr)
    ce, el, joint = ca.vertcat(*ce), ca.vertcat(*el), ca.vertcat(*joint)
    new["W_ce_pos"] = S["W_ce_pos"] + dt * ca.fmax(ce, 0)
    new["W_ce_neg"] = S["W_ce_neg"] + dt * ca.fmin(ce, 0)
    new["W_el_pos"] = S["W_el_pos"] + dt * ca.fmax(el, 0)
    new["W_joint_pos"] = S["W_joint_pos"] + dt * ca.fmax(joint, 0)
    new["W_joint_neg"] = S["W_joint_neg"] + dt * ca.fmin(joint, 0)
    x1 = ca.vertcat(*[new[k] for k in L.blocks])
    return ca.Function("walker_step", [x, p], [x1], ["x", "p"], ["x_next"], {"cse": True})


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
    L = state_layout(cfg)
    x = ca.SX.sym("x", L.size)
    p = ca.SX.sym("p", N_PARAMS)
    T = _Terms(x, p, cfg)
    body = body_functions()
    pb = p[:N_BODY_PARAMS]
    q, qd = T.S["q"], T.S["qd"]
    ke, pe = body["energy"](q, qd, pb)
    com, comv = body["body_com"](q, qd, pb)
    P = T.P
    el = 0.0
    y = []
    for leg in LEGS:
        y.append(ca.vertcat(*T.tau_parts[leg]))
    for leg in LEGS:
        y.append(ca.vertcat(*[v for pt in POINTS for v in (T.fx[(leg, pt)], T.fy[(leg, pt)])]))
    for leg in LEGS:
        forces = [T.hill[leg][u.name]["force"] if u.kind == "hill" else T.clutch_f[leg][u.name]["force"]
                  for u in mtu.UNITS]
        y.append(ca.vertcat(*forces))
        y.append(ca.vertcat(*[T.stim[leg][u.name] for u in mtu.HILL]))
        y.append(ca.vertcat(*[T.hill[leg][u.name]["v_ce"] for u in mtu.HILL]))
        y.append(ca.vertcat(*[T.hill[leg][u.name]["l_mtu"] for u in mtu.HILL]))
        y.append(ca.vertcat(*T.fb[leg]))
        y.append(T.lig[leg])
        for u in mtu.HILL:
            el = el + 0.5 * T.hill[leg][u.name]["force"] ** 2 / P[f"{u.name}_k"]
        for u in mtu.CLUTCH:
            el = el + 0.5 * T.clutch_f[leg][u.name]["force"] ** 2 / P[f"{u.name}_k"]
        el = el + 0.5 * T.lig[leg] ** 2 / P["lig_k"]
    met = T.metabolic_powers()
    y += [ca.vertcat(*met["kr"]), met["um"], met["bh"], ca.vertcat(ke, pe, el), ca.vertcat(com, comv)]
    return ca.Function("walker_outputs", [x, p], [ca.vertcat(*y)], ["x", "p"], ["y"], {"cse": True})


def chunk_functions(cfg: SimConfig) -> dict[str, ca.Function]:
    """The functions compiled for a walker: one step, the outputs, and the chunk."""
    step = step_function(cfg)
    out = output_function(cfg)
    L = state_layout(cfg)
    x = ca.MX.sym("x", L.size)
    p = ca.MX.sym("p", N_PARAMS)
    xn = step.fold(cfg.substeps)(x, ca.repmat(p, 1, cfg.substeps)) if cfg.substeps > 1 else step(x, p)
    sample = ca.Function("walker_sample", [x, p], [xn, out(xn, p)], ["x", "p"], ["x_next", "y"])
    chunk = sample.mapaccum("walker_chunk", cfg.n_record, [0], [0])
    return {"step": step, "outputs": out, "chunk": chunk}


_HERE = Path(__file__).parent
WALKER_SOURCES = tuple(_HERE / f for f in (
    "walker.py", "params.py", "muscle.py", "clutch.py", "contact.py", "delay.py", "fsm.py", "reflex.py",
    "metabolics.py", "mtu.py", "layout.py")) + tuple(
    Path(__file__).parent.parent / "eom" / f for f in ("derive.py", "params.py", "sym2casadi.py", "functions.py",
                                                       "compile.py"))


@lru_cache(maxsize=8)
def load_walker(cfg: SimConfig | None = None, backend: str = "auto") -> dict[str, ca.Function]:
    """Compiled (cached) walker functions for ``cfg``: ``step``, ``outputs``, ``chunk``."""
    from eom.compile import load_or_build

    cfg = cfg or SimConfig()
    return load_or_build("walker", lambda: chunk_functions(cfg), WALKER_SOURCES, extra=asdict(cfg),
                         backend=backend)
