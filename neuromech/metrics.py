"""Measures of a simulated run (pure: a :class:`neuromech.runner.SimResult` in, numbers out, no
files): gait events and steps, metabolic energy and the net cost of transport, R against
reference data, energetics (Table III, efficiencies, recovery, soleus feedback), and
:func:`summarize`, the JSON-ready summary of all of them.

Gait events come from the recorded ground forces (:func:`neuromech.gait.detect_events`
with the load threshold :data:`EVENT_LOAD_BW`); the summary's heel-strike counts are the model's own events,
counted by the compiled step on every step (:func:`heel_strike_count`), whatever the recording
interval.  Steady state: when at least five right heel strikes exist,
the first two are skipped (:func:`analysed_strides`).  R (eq. 14) compares the right leg's
stride-averaged curves with Winter (1991) for angles and GRF and with Dorschky et al. (2019)
P01 for joint moments (model torque tau = -extensor moment, see :mod:`neuromech.reference_data`).

One implementation of each measure: the cost of transport (eq. 13) and the fibre and elastic
works of Table III come from the accumulators the compiled step integrates every step
(:func:`metabolic_energy`, :func:`energetics`; the Umberger and Bhargava models, recorded as
powers, by the trapezoid rule over the recorded samples).
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from eom.params import standing_hip_height, total_mass
from neuromech import gait, measures
from neuromech.outcome import Status
from neuromech.params import PARAM_INDEX, PARAM_NAMES
from neuromech.reference_data import ReferenceData, load_reference

if TYPE_CHECKING:
    from neuromech.runner import SimResult

__all__ = ["EVENT_LOAD_BW", "MET_MODELS", "MIN_COT_DISTANCE", "MIN_SWING", "analysed_strides", "body_mass",
           "body_weight", "correlations", "cot_by_muscle", "cost_of_transport", "energetics", "energy_balance",
           "gait_events", "HUMAN_MEASURES", "STRIDES_NOTE", "heel_strike_count", "human_measures", "json_ready",
           "metabolic_by_phase", "metabolic_energy", "steps", "summarize", "touchdowns", "unit_powers", "valid_part"]

#: metabolic model -> (state accumulator integrated every step, or recorded power output)
MET_MODELS = {"krishnaswamy2011": ("state", "E_met_kr"), "umberger2003": ("output", "P_met_um"),
              "bhargava2004": ("output", "P_met_bh")}


def _named(p: np.ndarray) -> dict[str, float]:
    return dict(zip(PARAM_NAMES, np.asarray(p, float).tolist()))


def body_mass(p: np.ndarray) -> float:
    """Total body mass (kg) of parameter vector ``p``."""
    return float(total_mass(_named(p)))


def body_weight(p: np.ndarray) -> float:
    """Body weight M g (N) of parameter vector ``p``."""
    return body_mass(p) * float(np.asarray(p, float)[PARAM_INDEX["g"]])


#: gait events for the reports: a foot counts as loaded above this fraction of body weight,
#: and an unloading shorter than MIN_SWING (s) is a bounce, not a step (foot chatter on the
#: stiff contact); both are our choices
EVENT_LOAD_BW = 0.05
MIN_SWING = 0.15


def gait_events(res: SimResult, min_swing: float = MIN_SWING,
                load_bw: float = EVENT_LOAD_BW) -> dict[str, gait.GaitEvents]:
    """Heel strike, foot flat and toe off of each leg from the recorded GRFs (none for a
    record of fewer than two samples)."""
    thr = load_bw * body_mass(res.p) * res.p[PARAM_INDEX["g"]]
    if len(res.t) < 2:
        empty = np.empty(0)
        return {leg: gait.GaitEvents(empty, empty, empty) for leg in ("r", "l")}
    return {leg: gait.detect_events(res.t, res.y(f"grf_heel_y_{leg}"), res.y(f"grf_ball_y_{leg}"), thr,
                                        min_swing=min_swing)
            for leg in ("r", "l")}


def touchdowns(res: SimResult, min_swing: float = MIN_SWING, load_bw: float = EVENT_LOAD_BW) -> list:
    """``(time, leg)`` of every heel strike of either foot (see :func:`gait_events`), sorted."""
    ev = gait_events(res, min_swing, load_bw)
    return sorted((float(t), leg) for leg, e in ev.items() for t in e.heel_strike)


def heel_strike_count(res: SimResult, leg: str) -> int:
    """Heel strikes of ``leg`` ("r" or "l") between the first and the last record of ``res``:
    the model's own events (its state machines' heel strikes, :func:`neuromech.fsm.foot_contact`),
    counted by the compiled step on every step (the state's ``heel_strikes_<leg>``), so the
    count does not depend on the recording interval, as events found in the recorded GRFs
    (:func:`gait_events`) do."""
    c = res.x(f"heel_strikes_{leg}")
    return int(round(float(c[-1] - c[0]))) if len(c) and np.all(np.isfinite(c[[0, -1]])) else 0


def analysed_strides(heel_strikes: np.ndarray) -> np.ndarray:
    """The heel strikes (times, s) that bound the strides a summary analyses: all of them, but
    with the first two skipped (the start-up) when there are at least five."""
    return heel_strikes[2:] if len(heel_strikes) >= 5 else heel_strikes


def steps(res: SimResult, min_swing: float = MIN_SWING) -> int:
    """Touchdowns that alternate legs (r, l, r, ... or l, r, ...): genuine steps."""
    n, last = 0, None
    for _, leg in touchdowns(res, min_swing):
        if leg != last:
            n, last = n + 1, leg
    return n


def speed_after(res: SimResult, t_from: float) -> float:
    """Mean forward speed (m/s) of the pelvis from the first sample at or after ``t_from`` (s)
    to the end of the run: the steady speed of a walk (its second half, or 20-60 s of a 60-s
    walk).  ValueError when fewer than two samples lie after ``t_from``."""
    x, t = res.x("x"), res.t
    i = int(np.searchsorted(t, t_from))
    if i >= len(t) - 1:
        raise ValueError(f"speed_after: fewer than two samples after t = {t_from} s (run ends at {t[-1]} s)")
    return float((x[-1] - x[i]) / (t[-1] - t[i]))


def metabolic_energy(res: SimResult, model: str, i0: int, i1: int) -> float:
    """Metabolic energy (J) of ``model`` (a key of MET_MODELS) between samples i0 and i1."""
    kind, name = MET_MODELS[model]
    if kind == "state":
        cols = [k for k, n in enumerate(res.x_names) if n.startswith(name + "_")]
        return float(np.sum(res.X[i1, cols] - res.X[i0, cols]))
    p = res.y(name)[i0:i1 + 1]
    return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(res.t[i0:i1 + 1])))


#: the shortest hip travel (m) a cost of transport is computed over
MIN_COT_DISTANCE = 0.1


def cost_of_transport(res: SimResult, model: str, i0: int, i1: int) -> float:
    """Net metabolic cost of transport (J/(N m)) of ``model`` (a key of MET_MODELS) between
    samples i0 and i1: ``E_met / (M g d)``, eq. 13, with :func:`metabolic_energy` and ``d`` the
    forward hip travel; ValueError if ``d`` is not above :data:`MIN_COT_DISTANCE`."""
    return metabolic_energy(res, model, i0, i1) / _weight_distance(res, i0, i1)


def _weight_distance(res: SimResult, i0: int, i1: int) -> float:
    """``M g d`` (N m), the COT's denominator between samples i0 and i1, checked (ValueError)."""
    x = res.x("x")
    dist = float(x[i1] - x[i0])
    if not (math.isfinite(dist) and dist > MIN_COT_DISTANCE):
        raise ValueError(f"distance {dist:.3g} m analysed, at least {MIN_COT_DISTANCE:g} m needed")
    weight = body_weight(res.p)
    if not weight > 0:
        raise ValueError(f"body weight {weight:.3g} N, must be positive")
    return weight * dist


#: what a summary section may raise on a run too short or too broken to define it
_UNDEFINED = (ValueError, ZeroDivisionError, FloatingPointError, IndexError, np.linalg.LinAlgError)


def valid_part(res: SimResult) -> SimResult:
    """The samples a summary may use: all but the failing last sample of a blown-up run (the
    others passed every check); an infeasible start keeps its one sample."""
    n = len(res.t)
    if res.status == Status.BLEW_UP and n > 1:
        return dataclasses.replace(res, t=res.t[:n - 1], X=res.X[:n - 1], Y=res.Y[:n - 1])
    return res


#: what the summary's two stride counts are
STRIDES_NOTE = ("strides_analysed: right-leg strides from the third right heel strike on (all of them with fewer "
                "than five heel strikes), over which R, energetics and the human measures are computed; "
                "strides_both_legs: those and every left-leg stride, over which stride time and length are averaged")


def summarize(res: SimResult, reference: ReferenceData | None = None) -> dict:
    """The JSON-ready summary of one run (see module docstring); ``R`` against ``reference``
    when given (a user's data, :func:`neuromech.reference_data.read_reference_csv`, named in
    ``R_reference``), else against the shipped data.

    Never raises on a run :func:`neuromech.runner.simulate` returned: what the run is too
    short or too broken to define is ``None`` (JSON null, never NaN), and ``undefined`` says
    why for each section that could not be computed.  A blown-up run is summarised over the
    samples before the failing one (:func:`valid_part`); an infeasible start only by its
    status and cause.

    Two stride counts, as ``strides_note`` says: ``strides_analysed``, the right leg's strides
    from its third heel strike on (:func:`analysed_strides`), over which R, the energetics, the
    energy balance and the human measures are computed (the strides a figure's cycle shows);
    ``strides_both_legs``, those and every left-leg stride, over which the stride time and length
    are averaged (speed and step length: from the first to the last of those heel strikes).
    """
    undefined: dict[str, str] = {}

    def section(key, fn):
        try:
            with np.errstate(all="ignore"):
                return fn()
        except _UNDEFINED as e:
            undefined[key] = f"{type(e).__name__}: {e}"
            return None

    out: dict = {"status": str(res.status), "time_walked_s": float(res.t_end), "fell": bool(res.fell),
                 "cause": res.cause}
    if reference is not None:
        out["R_reference"] = reference.name
    empty = dict(distance_m=None, heel_strikes_right=0, heel_strikes_left=0, speed_m_s=None, step_length_m=None,
                 stride_time_s=None, stride_length_m=None, strides_analysed=0, strides_both_legs=0,
                 strides_note=STRIDES_NOTE,
                 cot_J_per_N_m=dict.fromkeys(MET_MODELS), cot_by_muscle=None,
                 cot_note="net muscle metabolic energy (no basal rate) / (body weight x distance)",
                 R=None, energetics=None, human=None, metabolic_by_phase=None, energy_balance=None)
    out.update(empty)
    if res.status == Status.INFEASIBLE_START:
        undefined["run"] = "infeasible start: nothing was simulated"
        out["undefined"] = undefined
        return json_ready(out)
    v = valid_part(res)
    x = v.x("x")
    out["distance_m"] = float(x[-1] - x[0])
    ev = section("gait_events", lambda: gait_events(v))
    hs_r, hs_l = (np.empty(0), np.empty(0)) if ev is None else (ev["r"].heel_strike, ev["l"].heel_strike)
    out.update(heel_strikes_right=heel_strike_count(res, "r"), heel_strikes_left=heel_strike_count(res, "l"))
    strides = analysed_strides(hs_r)
    gs = section("gait", lambda: gait.gait_summary(v.t, x, strides, hs_l)) if len(strides) >= 2 else None
    if gs is not None:
        out.update(speed_m_s=gs.speed, step_length_m=gs.step_length, stride_time_s=gs.stride_time,
                   stride_length_m=gs.stride_length, strides_analysed=len(strides) - 1,
                   strides_both_legs=gs.n_strides)
        i0, i1 = (int(np.searchsorted(v.t, s)) for s in (strides[0], strides[-1]))
        i1 = min(i1, len(v.t) - 1)
        dist = float(x[i1] - x[i0])
    else:
        span = float(v.t[-1] - v.t[0])
        out["speed_m_s"] = out["distance_m"] / span if span > 0 else None
        if span <= 0:
            undefined["speed_m_s"] = "fewer than two samples"
        i0, i1, dist = 0, len(v.t) - 1, out["distance_m"]
    cot = {}
    far = math.isfinite(dist) and dist > MIN_COT_DISTANCE
    for name in MET_MODELS:
        c = section(f"cot_{name}", lambda name=name: cost_of_transport(v, name, i0, i1)) if far else None
        cot[name] = c if c is not None and math.isfinite(c) else None
    if not far:
        undefined["cot_J_per_N_m"] = f"distance {dist:.3g} m analysed, at least {MIN_COT_DISTANCE:g} m needed"
    out["cot_J_per_N_m"] = cot
    out["cot_by_muscle"] = section("cot_by_muscle", lambda: cot_by_muscle(v, i0, i1)) if far else None
    out["tendons"] = section("tendons", lambda: tendon_check(res.p))
    if len(strides) >= 2:
        out["R"] = section("R", lambda: correlations(v, strides, reference))
        out["energetics"] = section("energetics", lambda: energetics(v, strides))
        out["human"] = section("human", lambda: human_measures(v, strides))
        out["metabolic_by_phase"] = section("metabolic_by_phase", lambda: metabolic_by_phase(v, strides))
        out["energy_balance"] = section("energy_balance", lambda: energy_balance(v, strides))
    else:
        undefined["R"] = undefined["energetics"] = f"{len(strides)} right heel strikes analysed, at least 2 needed"
        undefined["human"] = undefined["energy_balance"] = undefined["metabolic_by_phase"] = undefined["R"]
    out["undefined"] = undefined
    return json_ready(out)


def tendon_check(p: np.ndarray) -> dict:
    """Each Hill unit's tendon strain at F_max (:func:`neuromech.params.tendon_strain_at_fmax`)
    and the units beyond :data:`neuromech.params.TENDON_STRAIN_MAX`, the strain a human tendon
    survives (a walker leaning on a tendon no human has)."""
    from neuromech.params import TENDON_STRAIN_MAX, tendon_strain_at_fmax

    strain = tendon_strain_at_fmax(p)
    return {"strain_at_f_max": strain, "limit": TENDON_STRAIN_MAX,
            "beyond_limit": [u for u, e in strain.items() if e > TENDON_STRAIN_MAX]}


def json_ready(o):
    """JSON-ready copy: numpy scalars and arrays as Python values, non-finite floats as None."""
    if isinstance(o, dict):
        return {str(k): json_ready(v) for k, v in o.items()}
    if isinstance(o, (list, tuple, np.ndarray)):
        return [json_ready(v) for v in o]
    if isinstance(o, (bool, np.bool_)):
        return bool(o)
    if isinstance(o, (int, np.integer)):
        return int(o)
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    if isinstance(o, str):
        return str(o)
    return o


def _next(a: np.ndarray) -> np.ndarray:
    """The next sample's value (the last sample repeated)."""
    return np.append(a[1:], a[-1:]) if len(a) else a


def unit_powers(res: SimResult) -> tuple[dict, dict, dict]:
    """CE power of each Hill muscle, power delivered by each elastic element, and the power
    each biarticular unit delivers at its proximal joint (W, recorded samples).

    As the compiled step (:func:`neuromech.walker.mechanical_powers`): a Hill unit's fibre and
    tendon powers use the mean of its force at this sample and the next, its tendon's rate the
    unit's rate at the next sample's joint velocities (the step moves the joints with those); a
    clutch fibre lengthens with its unit while its force is at ``f_max``.  Exactly the step's
    powers for a record of every step."""
    from neuromech import mtu
    from neuromech.walker import LEGS

    P = dict(zip(PARAM_NAMES, res.p))
    fibre, elastic, proximal = {}, {}, {}
    for leg in LEGS:
        rates = [res.x(f"{j}_{leg}_d") for j in ("hip", "knee", "ankle")]
        rates1 = [_next(r) for r in rates]
        for u in mtu.UNITS:
            f = res.y(f"force_{u.name}_{leg}")
            v_mtu = mtu.length_rate(u, rates, P)
            if u.kind == "hill":
                v_ce = res.y(f"vce_{u.name}_{leg}")
                f_mean = 0.5 * (f + _next(f))
                fibre[f"{u.name}_{leg}"] = -f_mean * v_ce
                elastic[f"{u.name}_{leg}"] = -f_mean * (mtu.length_rate(u, rates1, P) - v_ce)
            else:
                yielding = (f >= P[f"{u.name}_f_max"] * (1 - 1e-12)) & (v_mtu > 0)
                elastic[f"{u.name}_{leg}"] = -f * np.where(yielding, 0.0, v_mtu)
            if len(u.spans) == 2 and leg == "r":
                joint = min((j for j, _ in u.spans), key=mtu.JOINT_INDEX.get)  # the proximal joint
                tau = mtu.joint_torques(u, f, P)[mtu.JOINT_INDEX[joint]]
                proximal[f"{u.name}->{joint}"] = tau * rates[mtu.JOINT_INDEX[joint]]
        elastic[f"LIG_{leg}"] = res.y(f"tau_ligament_{leg}") * rates[0]
    return fibre, elastic, proximal


def _per_cycle(res: SimResult, prefix: str, i0: int, i1: int, n: int) -> dict[str, float]:
    """Per-cycle change of each accumulator ``prefix<name>`` of the state (J)."""
    return {name[len(prefix):]: float(res.X[i1, k] - res.X[i0, k]) / n
            for k, name in enumerate(res.x_names) if name.startswith(prefix)}


def energetics(res: SimResult, strides: np.ndarray) -> dict:
    """Table III and Section III measures over the analysed strides (right leg cycles).

    Fibre and elastic works come from the accumulators integrated every step inside the
    compiled model (exact to the integrator; the 200 Hz records miss part of the spiky spring
    power); the energy transfer and the joint/COM works from the recorded samples.
    """
    weight = body_weight(res.p)
    leg = float(standing_hip_height(_named(res.p)))
    mgl = weight * leg
    cycles = np.column_stack([strides[:-1], strides[1:]])
    n = len(cycles)
    i0, i1 = (int(np.searchsorted(res.t, s)) for s in (strides[0], strides[-1]))
    _, _, proximal = unit_powers(res)
    transfer = measures.energy_transfer(res.t, proximal, weight, leg, cycles)
    ce_pos, ce_neg = _per_cycle(res, "W_ce_pos_", i0, i1, n), _per_cycle(res, "W_ce_neg_", i0, i1, n)
    el_pos = _per_cycle(res, "W_el_pos_", i0, i1, n)
    work = {"FibPos_J": sum(ce_pos.values()), "FibNeg_J": sum(ce_neg.values()), "ElaPos_J": sum(el_pos.values())}
    work["FibNet_J"] = work["FibPos_J"] + work["FibNeg_J"]
    work.update({k[:-2]: v / mgl for k, v in list(work.items())})
    work["per_muscle_J"] = {m: {"FibPos_J": ce_pos[m], "FibNeg_J": ce_neg[m]} for m in ce_pos}
    work["per_elastic_pos_J"] = el_pos
    joint_power = sum(res.y(f"tau_{j}_{s}") * res.x(f"{j}_{s}_d") for j in ("hip", "knee", "ankle") for s in "rl")
    w_pos, w_neg, _ = gait.cycle_work(res.t, joint_power, cycles)
    grf = {ax: sum(res.y(f"grf_{pt}_{ax}_{s}") for pt in ("heel", "ball") for s in "rl") for ax in "xy"}
    com_power = grf["x"] * res.y("com_vx") + grf["y"] * res.y("com_vy")
    c_pos, c_neg, _ = gait.cycle_work(res.t, com_power, cycles)
    e_met = metabolic_energy(res, "umberger2003", i0, i1) / n
    eff = (measures.efficiencies(e_met, joint_work_pos=w_pos, joint_work_neg=w_neg, ce_work_pos=work["FibPos_J"],
                                 com_work_pos=c_pos, com_work_neg=c_neg)
           if math.isfinite(e_met) and e_met > 0 else None)  # undefined without metabolic energy
    ep, ek, eel = (gait.cycle_mean_sd(res.t, res.y(n_), strides).mean
                   for n_ in ("E_potential", "E_kinetic", "E_elastic"))
    a = res.x("fsm_ankle_r")
    stance = (a > 1.5) & (a < 2.5)
    fb = measures.feedback_contributions(res.y("apf_fb_force_r"), res.y("apf_fb_velocity_r"),
                                         res.y("apf_fb_length_r"), t=res.t, stance=stance) if stance.any() else None
    return {"normalisation": "works / (M g L), L = standing hip height", "energy_transfer": transfer.normalized,
            "fibre_work": work, "efficiency": eff,
            "recovery_percent": measures.percent_recovery(ep, ek),
            "recovery_with_elastic_percent": measures.percent_recovery(ep, ek, eel),
            "apf_feedback_contributions": fb}


def energy_balance(res: SimResult, strides: np.ndarray) -> dict:
    """The body's energy budget over the analysed strides (J per stride, and the residual).

    Sources and sinks, each integrated every step in the compiled model with the forces the step
    applies: fibre work of the Hill muscles (at their actual velocities) and of yielding clutch
    fibres, the swing ankle PD, the soft joint limits, the ground contact (on a ground profile as
    on flat ground) and the pushes of the environment (:data:`neuromech.walker.OTHER_WORKS`).
    Stores: the body's kinetic and potential energy (on a slope the true gravity's, which the
    climb raises: :mod:`neuromech.environment`) and the elastic energy of tendons, clutch springs
    and the hip ligament.  Over a whole run the
    sources equal the change of the stores; ``residual_J`` is what they do not account for (the
    first-order integrator's error, see the README), ``residual_fraction`` it divided by the gross
    flow (the sum of the absolute works)."""
    from neuromech.walker import OTHER_WORKS

    i0, i1 = (int(np.searchsorted(res.t, s)) for s in (strides[0], strides[-1]))
    n = len(strides) - 1

    def acc(prefix):
        cols = [k for k, name in enumerate(res.x_names) if name.startswith(prefix)]
        return float(np.sum(res.X[i1, cols] - res.X[i0, cols])) / n

    works = {"fibre_pos": acc("W_ce_pos_"), "fibre_neg": acc("W_ce_neg_"), "clutch_fibre": acc("W_clutch_fibre_")}
    works.update({k: acc(f"W_{k}") for k in OTHER_WORKS})
    store = res.y("E_kinetic") + res.y("E_potential") + res.y("E_elastic")
    d_store = float(store[i1] - store[i0]) / n
    residual = sum(works.values()) - d_store
    gross = sum(abs(v) for v in works.values())
    return {"works_J_per_stride": works, "stored_change_J_per_stride": d_store, "residual_J_per_stride": residual,
            "residual_fraction": residual / gross if gross > 0 else None,
            "fibre_net_J_per_stride": works["fibre_pos"] + works["fibre_neg"] + works["clutch_fibre"]}


#: human references of :func:`human_measures` (level walking at ~1.25-1.3 m/s), with sources
HUMAN_MEASURES = {
    "net_cot": (0.22, "net metabolic COT 0.22 +- 0.02 J/(N m) (issue 15's human figure; Herr & Grabowski 2012 "
                      "report ~0.2-0.23 for non-amputees at 1.25 m/s [M])"),
    "peak_grf_bw": (1.2, "vertical GRF peaks ~1.1-1.3 body weights (Winter 1991)"),
    "ankle_work_pos_J_per_kg": (0.45, "positive ankle work ~0.4-0.55 J/kg per stride (issue 15; participant 1 of "
                                      "Dorschky et al. 2019 at 1.29 m/s: 0.55, reference_data.joint_work_per_stride)"),
    "hip_work_pos_J_per_kg": (0.15, "positive hip work ~0.1-0.2 J/kg per stride (issue 15; Dorschky's participant 1: "
                                    "0.13)"),
}


def human_measures(res: SimResult, strides: np.ndarray) -> dict:
    """What decides whether the walker spends energy, propels itself and loads the ground like a
    person, over the analysed strides of the right leg: the median of each stride's peak vertical
    GRF (every step's peak, not only the recorded samples', body weights), the mean trunk pitch
    (deg, forward +), the mean hip angle and its difference from Winter's mean (deg), and the
    positive and negative joint work per stride of each joint (J/kg, from the per-step
    accumulators)."""
    weight, mass = body_weight(res.p), body_mass(res.p)
    i0, i1 = (int(np.searchsorted(res.t, s)) for s in (strides[0], strides[-1]))
    n = len(strides) - 1
    peaks = []
    for a, b in zip(strides[:-1], strides[1:]):
        # the running peak of the stride starting at a, read in its late swing (before b's reset)
        k = int(np.searchsorted(res.t, b - 0.05)) - 1
        if res.t[k] > a:
            peaks.append(float(res.x("grf_peak_y_r")[k]) / weight)
    sel = slice(i0, i1 + 1)
    hip_mean = float(np.degrees(gait.cycle_mean_sd(res.t, res.x("hip_r"), strides).mean.mean()))
    winter = load_reference("winter1991")
    out = {"peak_grf_bw": float(np.median(peaks)) if peaks else None,
           "pitch_mean_deg": float(np.degrees(np.mean(res.x("pitch")[sel]))),
           "hip_mean_deg": hip_mean,
           "hip_mean_minus_winter_deg": hip_mean - float(np.mean(winter.model_mean("hip_flexion_deg")))}
    for j in ("hip", "knee", "ankle"):
        for sign in ("pos", "neg"):
            w = res.x(f"W_joint_{sign}_{j}_r")
            out[f"{j}_work_{sign}_J_per_kg"] = float(w[i1] - w[i0]) / n / mass
    return out


def cot_by_muscle(res: SimResult, i0: int, i1: int) -> dict[str, float]:
    """Each muscle's share (both legs) of the Krishnaswamy net COT (J/(N m)) between samples i0
    and i1, from its per-step accumulator; the shares add up to ``cost_of_transport(res,
    "krishnaswamy2011", i0, i1)``."""
    wd = _weight_distance(res, i0, i1)
    out: dict[str, float] = {}
    prefix = MET_MODELS["krishnaswamy2011"][1] + "_"
    for k, name in enumerate(res.x_names):
        if name.startswith(prefix):
            unit = name[len(prefix):].rsplit("_", 1)[0]
            out[unit] = out.get(unit, 0.0) + float(res.X[i1, k] - res.X[i0, k]) / wd
    return out


#: a stimulation at or above this counts as saturated in :func:`metabolic_by_phase`
SATURATED_STIM = 0.95


def metabolic_by_phase(res: SimResult, strides: np.ndarray, leg: str = "r") -> dict:
    """Where each muscle of ``leg`` spends its Krishnaswamy energy over the analysed strides: J
    per stride in the hip machine's stance and swing (the per-step accumulators ``E_met_kr_*``,
    each record interval attributed to the phase at its start, so stance + swing is the
    accumulator's change exactly), and for the three Hill units the mean stimulation in each
    phase and the fraction of the time at or above :data:`SATURATED_STIM`."""
    i0, i1 = (int(np.searchsorted(res.t, s)) for s in (strides[0], strides[-1]))
    i1 = min(i1, len(res.t) - 1)
    n = len(strides) - 1
    hip = res.x(f"fsm_hip_{leg}")[i0:i1]
    phases = {"stance": hip < 1.5, "swing": hip >= 1.5}
    out: dict = {}
    prefix, suffix = "E_met_kr_", f"_{leg}"
    for name in res.x_names:
        if not (name.startswith(prefix) and name.endswith(suffix)):
            continue
        unit = name[len(prefix):-len(suffix)]
        de = np.diff(res.x(name)[i0:i1 + 1])
        row = {f"{ph}_J": float(np.sum(de[m])) / n for ph, m in phases.items()}
        if f"stim_{unit}{suffix}" in res.y_names:
            stim = res.y(f"stim_{unit}{suffix}")[i0:i1]
            row.update({f"{ph}_stim": float(np.mean(stim[m])) if m.any() else None for ph, m in phases.items()})
            row["saturated_fraction"] = float(np.mean(stim >= SATURATED_STIM))
        out[unit] = row
    return out


#: the phases of :func:`joint_work_by_phase`: early stance ends at this fraction of the stride
EARLY_STANCE_FRACTION = 0.3


def joint_work_by_phase(res: SimResult, strides: np.ndarray, leg: str = "r") -> dict:
    """Positive and negative work (J/kg per stride) of each joint of ``leg`` in early stance (the
    first :data:`EARLY_STANCE_FRACTION` of the stride, in the hip machine's stance), late stance (the
    rest of its stance) and swing, from the per-step accumulators ``W_joint_*`` (each record interval
    attributed to the phase at its start, so the three phases add up to the stride's work exactly):
    ``{joint: {phase: (positive, negative)}}``.  Compare with the human data's
    :func:`neuromech.reference_data.joint_work_by_phase`."""
    i0, i1 = (int(np.searchsorted(res.t, s)) for s in (strides[0], strides[-1]))
    i1 = min(i1, len(res.t) - 1)
    n, mass = len(strides) - 1, body_mass(res.p)
    t = res.t[i0:i1]
    k = np.clip(np.searchsorted(strides, t, side="right") - 1, 0, n - 1)
    frac = (t - strides[k]) / (strides[k + 1] - strides[k])
    stance = res.x(f"fsm_hip_{leg}")[i0:i1] < 1.5
    phases = {"early_stance": stance & (frac < EARLY_STANCE_FRACTION),
              "late_stance": stance & (frac >= EARLY_STANCE_FRACTION), "swing": ~stance}
    out: dict = {}
    for j in ("hip", "knee", "ankle"):
        d = {sign: np.diff(res.x(f"W_joint_{sign}_{j}_{leg}")[i0:i1 + 1]) for sign in ("pos", "neg")}
        out[j] = {ph: (float(np.sum(d["pos"][m])) / n / mass, float(np.sum(d["neg"][m])) / n / mass)
                  for ph, m in phases.items()}
    return out


def correlations(res: SimResult, strides: np.ndarray, reference: ReferenceData | None = None) -> dict[str, float]:
    """R of the right leg's mean cycle against the reference data: the shipped data (angles and
    GRF Winter 1991, torques Dorschky 2019), or ``reference`` (a user's file,
    :func:`neuromech.reference_data.read_reference_csv`), which gives R of the quantities it has
    (the others are None)."""
    if reference is None:
        winter, dorschky = load_reference("winter1991"), load_reference("dorschky2019")
        angle_ref = grf_ref = winter
        torque_ref = dorschky
    else:
        angle_ref = torque_ref = grf_ref = reference

    def mean_cycle(sig):
        return gait.cycle_mean_sd(res.t, sig, strides).mean

    def r(model, ref, quantity):
        if quantity not in ref.mean:
            return None
        return float(gait.max_cross_correlation(mean_cycle(model), ref.model_mean(quantity),
                                                    reference_pct=ref.gait_cycle_pct))

    out = {}
    for joint, q in (("hip", "hip_flexion_deg"), ("knee", "knee_flexion_deg"), ("ankle", "ankle_dorsiflexion_deg")):
        out[f"angle_{joint}"] = r(res.x(f"{joint}_r"), angle_ref, q)
    for joint, q in (("hip", "hip_extensor_moment_Nm"), ("knee", "knee_extensor_moment_Nm"),
                     ("ankle", "ankle_plantarflexor_moment_Nm")):
        out[f"torque_{joint}"] = r(res.y(f"tau_{joint}_r"), torque_ref, q)
    for axis, q in (("x", "grf_anterior_bw"), ("y", "grf_vertical_bw")):
        out[f"grf_{axis}"] = r(res.y(f"grf_heel_{axis}_r") + res.y(f"grf_ball_{axis}_r"), grf_ref, q)
    return out
