"""Is the paper's gait cycle there?  Measurements of a walk's mechanisms (Endo & Herr 2014, Fig. 2
and Section III-D), for tests and for choosing parameter sets.

All functions take a :class:`neuromech.runner.SimResult` and use the right leg's (or the given
leg's) recorded states and outputs; gait cycles run from one ankle-machine heel strike (entry
into ankle state 1) to the next.  Percentages are of the gait cycle.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from neuromech.runner import SimResult

#: the sequence each machine runs once per stride, from heel strike (Fig. 2)
CYCLES = {"ankle": (1, 2, 3), "knee": (1, 2, 3, 4), "hip": (2, 1)}


def _states(res, machine: str, leg: str) -> np.ndarray:
    return np.rint(res.x(f"fsm_{machine}_{leg}")).astype(int)


def heel_strikes(res, leg: str = "r") -> np.ndarray:
    """Sample indices where the ankle machine leaves swing (state 3): a heel strike (a landing
    on the ball may pass through state 1 between two recorded samples)."""
    a = _states(res, "ankle", leg)
    return np.flatnonzero((a[1:] != 3) & (a[:-1] == 3)) + 1


def stride_sequences(res, leg: str = "r") -> dict[str, list[tuple[int, ...]]]:
    """Per complete stride and machine, the states visited in order (repeats collapsed)."""
    hs = heel_strikes(res, leg)
    out: dict[str, list[tuple[int, ...]]] = {}
    for m in CYCLES:
        s = _states(res, m, leg)
        seqs = []
        for a, b in zip(hs[:-1], hs[1:]):
            seg = s[a:b]
            keep = np.concatenate([[True], seg[1:] != seg[:-1]])
            seqs.append(tuple(int(v) for v in seg[keep]))
        out[m] = seqs
    return out


def spurious_strides(res, leg: str = "r") -> dict[str, int]:
    """Number of complete strides in which a machine did not run its Fig. 2 cycle exactly once.

    From heel strike to heel strike: the ankle runs ``(1, 2, 3)``; the hip starts in swing (2),
    enters stance (1) at foot flat and returns to swing at toe off: ``(2, 1, 2)``; the knee is in
    state 1 at heel strike (entered at maximum extension in late swing) and runs
    ``(1, 2, 3, 4, 1)`` -- a stride that lands before maximum swing extension, so that the heel
    strike's safety transition moves the knee to 1, shows ``(1, 2, 3, 4)`` and counts here."""
    want = {"ankle": (1, 2, 3), "knee": (1, 2, 3, 4, 1), "hip": (2, 1, 2)}
    seqs = stride_sequences(res, leg)
    seqs["ankle"] = [s if s[0] == 1 else (1, *s) for s in seqs["ankle"]]  # state 1 between samples
    return {m: sum(1 for s in seqs[m] if s != want[m]) for m in want}


def _cycle_profile(res, signal: np.ndarray, leg: str, n: int = 101) -> np.ndarray:
    """Mean of ``signal`` over complete strides on 0..100 % (n points)."""
    hs = heel_strikes(res, leg)
    if hs.size < 2:
        raise ValueError("a cycle profile needs at least one complete stride")
    pct = np.linspace(0.0, 100.0, n)
    prof = []
    for a, b in zip(hs[:-1], hs[1:]):
        x = np.linspace(0.0, 100.0, b - a + 1)
        prof.append(np.interp(pct, x, signal[a:b + 1]))
    return np.mean(prof, axis=0)


def soleus_feedback(res, leg: str = "r") -> dict[str, float]:
    """Normalised soleus (APF) force feedback ``F/F_max`` while its reflex is on (ankle state 2):
    mean before 30 % of the cycle, its peak and where the peak lies (%); and the velocity
    feedback's peak (the paper: force feedback rises after 30 %, peak 0.65 at 50 %; velocity
    small, rising modestly at terminal stance)."""
    from neuromech.params import PARAM_NAMES

    P = dict(zip(PARAM_NAMES, res.p))
    on = _states(res, "ankle", leg) == 2
    f_norm = np.where(on, res.y(f"force_APF_{leg}") / P["APF_f_max"], 0.0)
    prof = _cycle_profile(res, f_norm, leg)
    fb_v = _cycle_profile(res, res.y(f"apf_fb_velocity_{leg}"), leg)
    fb_l = res.y(f"apf_fb_length_{leg}")
    fb_f = res.y(f"apf_fb_force_{leg}")
    total = fb_f + res.y(f"apf_fb_velocity_{leg}") + fb_l
    share = float(np.sum(fb_f[on]) / np.sum(total[on])) if on.any() and np.sum(total[on]) > 0 else 0.0
    return {"force_mean_before_30pct": float(prof[:31].mean()), "force_peak": float(prof.max()),
            "force_peak_pct": float(np.argmax(prof)), "velocity_fb_peak": float(fb_v.max()),
            "velocity_fb_peak_pct": float(np.argmax(fb_v)),
            "length_fb_mean": float(fb_l[on].mean()) if on.any() else 0.0, "force_fb_share": share}


def ligament_engagement(res, leg: str = "r") -> dict[str, float]:
    """When the hip ligament carries load: first and last % of the cycle with a torque above
    1 N m, and the fraction of the cycle loaded."""
    prof = _cycle_profile(res, res.y(f"tau_ligament_{leg}"), leg)
    on = np.flatnonzero(prof > 1.0)
    if on.size == 0:
        return {"first_pct": None, "last_pct": None, "fraction": 0.0, "peak_Nm": float(prof.max())}
    return {"first_pct": float(on[0]), "last_pct": float(on[-1]), "fraction": float(on.size / prof.size),
            "peak_Nm": float(prof.max())}


def push_off(res, leg: str = "r") -> dict[str, float]:
    """Ankle push-off: the plantarflexion (rad) from the stance peak dorsiflexion to toe off and
    the positive ankle work per stride (J) in that interval."""
    ankle = res.x(f"ankle_{leg}")
    rate = res.x(f"ankle_{leg}_d")
    tau = res.y(f"tau_ankle_{leg}")
    a = _states(res, "ankle", leg)
    hs = heel_strikes(res, leg)
    pf, work = [], []
    for s0, s1 in zip(hs[:-1], hs[1:]):
        st = np.flatnonzero(a[s0:s1] == 2) + s0
        if st.size == 0:
            continue
        i_peak = st[np.argmax(ankle[st])]
        i_to = st[-1]
        pf.append(float(ankle[i_peak] - ankle[i_to]))
        pw = np.clip(tau[i_peak:i_to + 1] * rate[i_peak:i_to + 1], 0.0, None)
        work.append(float(np.trapezoid(pw, res.t[i_peak:i_to + 1])) if i_to > i_peak else 0.0)
    if not pf:
        raise ValueError("no stride with a soleus (ankle state 2) phase")
    return {"plantarflexion_rad": float(np.mean(pf)), "positive_work_J": float(np.mean(work))}


def stance_knee(res, leg: str = "r") -> dict[str, float]:
    """Loading-response knee flexion: the knee's peak flexion in 0-25 % of the cycle minus its
    angle at heel strike (deg; Winter 1991: ~15 deg, from ~5 to ~20 deg), and the knee
    extensor (KE) clutch's peak force in that interval (N), which that flexion loads."""
    knee = np.degrees(_cycle_profile(res, res.x(f"knee_{leg}"), leg))
    ke = _cycle_profile(res, res.y(f"force_KE_{leg}"), leg)
    return {"flexion_deg": float(knee[:26].max() - knee[0]), "peak_pct": float(np.argmax(knee[:26])),
            "ke_force_peak_N": float(ke[:31].max()), "min_stance_deg": float(knee[:51].min())}


def stance_fraction(res, leg: str = "r") -> float:
    """Mean fraction of the gait cycle from heel strike to toe off (ankle state 3 entry; human
    walking at self-selected speed: ~0.60-0.62, Perry 1992)."""
    a = _states(res, "ankle", leg)
    hs = heel_strikes(res, leg)
    fr = []
    for s0, s1 in zip(hs[:-1], hs[1:]):
        sw = np.flatnonzero(a[s0:s1] == 3)
        if sw.size:
            fr.append(sw[0] / (s1 - s0))
    if not fr:
        raise ValueError("no complete stride with a toe off")
    return float(np.mean(fr))


def after(res: SimResult, t_from: float) -> SimResult:
    """The part of ``res`` from ``t_from`` (s) on (for measuring steady walking)."""
    k = res.t >= t_from
    return dataclasses.replace(res, t=res.t[k], X=res.X[k], Y=res.Y[k])


#: default weights of the parts of :func:`mechanism_penalty` (per leg, on the excesses it documents);
#: a cost may override them by name (``weights=``)
MECHANISM_WEIGHTS: dict[str, float] = {"spurious": 1.0, "early_force": 4.0, "length_feedback": 1.0,
                                       "force_share": 1.0, "push_off": 0.5, "ligament_pct": 0.01,
                                       "ligament_max": 0.2}
#: default weights of the parts of :func:`shape_penalty` (per leg, on the excesses it documents)
SHAPE_WEIGHTS: dict[str, float] = {"soleus_peak": 2.0, "soleus_peak_pct": 0.02, "knee_flexion": 0.03,
                                   "ke_force": 0.2, "hyperextension": 0.05, "stance_fraction": 5.0, "stride": 2.0}


def _weights(defaults: dict[str, float], weights: Mapping[str, float] | None) -> dict[str, float]:
    unknown = sorted(set(weights or {}) - set(defaults))
    if unknown:
        raise ValueError(f"unknown penalty weight(s) {unknown}; allowed: {sorted(defaults)}")
    return {**defaults, **(weights or {})}


def _mean_over_legs(res: SimResult, t_from: float, leg_penalty) -> float:
    """``leg_penalty(part, leg)`` of the part of ``res`` from ``t_from`` on, averaged over the two
    legs; 2 where it cannot be measured (raises)."""
    h = after(res, t_from)
    try:
        return float(np.mean([leg_penalty(h, leg) for leg in ("r", "l")]))
    except Exception:
        return 2.0


def mechanism_penalty(res: SimResult, t_from: float, weights: Mapping[str, float] | None = None) -> float:
    """0 when the paper's gait cycle is there (after ``t_from``, both legs): every stride runs
    the Fig. 2 machines once (penalty: fraction of strides that do not), soleus force
    below 0.05 F_max on average before 30 % of the cycle (penalty: 4 x the excess), its length
    feedback below 0.05 on average in stance and its force feedback at least half of the reflex
    stimulation (the paper, Section III-D; penalties: the excesses), push-off of
    at least 0.1 rad plantarflexion after the stance peak (0.5), the hip ligament loaded from within
    30-65 % of the cycle (0.01 per % outside, at most 0.2; 0.2 if never).  Averaged over the
    legs; 2 where it cannot be measured.  ``weights``: other weights of these parts by name
    (:data:`MECHANISM_WEIGHTS`, whose values the numbers above are)."""
    w = _weights(MECHANISM_WEIGHTS, weights)

    def leg_penalty(h: SimResult, leg: str) -> float:
        n = len(heel_strikes(h, leg)) - 1
        if n < 2:
            raise ValueError("fewer than two complete strides")
        sp = spurious_strides(h, leg)
        p = w["spurious"] * (max(sp.values()) / n)
        sol = soleus_feedback(h, leg)
        p += w["early_force"] * max(0.0, sol["force_mean_before_30pct"] - 0.05)
        p += (w["length_feedback"] * max(0.0, sol["length_fb_mean"] - 0.05)
              + w["force_share"] * max(0.0, 0.5 - sol["force_fb_share"]))
        p += 0.0 if push_off(h, leg)["plantarflexion_rad"] >= 0.1 else w["push_off"]
        first = ligament_engagement(h, leg)["first_pct"]
        cap = w["ligament_max"]
        return p + (cap if first is None else min(cap, w["ligament_pct"] * max(0.0, 30.0 - first, first - 65.0)))

    return _mean_over_legs(res, t_from, leg_penalty)


def shape_penalty(res: SimResult, t_from: float, stride_s: tuple[float, float] | None = (1.0, 1.25),
                  weights: Mapping[str, float] | None = None) -> float:
    """0 when the walk has the paper's and the human's stance shape (after ``t_from``, both
    legs): the soleus force feedback peaks at 0.5-0.9 F_max (the paper: 0.65) within 40-60 %
    of the cycle (50 %) (penalties: 2 x the shortfall or excess, 0.02 per % outside); the knee
    flexes >= 10 deg in loading response (Winter 1991: ~15; 0.03 per deg short) and so loads the
    knee-extensor clutch (>= 300 N; up to 0.2) and does not hyperextend in mid-stance
    (least angle in 0-50 % >= -2 deg; 0.05 per deg beyond); stance lasts 58-64 % of the cycle (Perry 1992:
    ~61 %; 5 x the distance outside) and a stride within ``stride_s`` (default 1.0-1.25 s: the
    human preferred stride rate ~54 strides/min, 1.1 s, J Exp Biol 210:3255; 2 per s outside;
    None: no stride term).  Averaged over the legs; 2
    where it cannot be measured.  ``weights``: other weights of these parts by name
    (:data:`SHAPE_WEIGHTS`, whose values the numbers above are)."""
    w = _weights(SHAPE_WEIGHTS, weights)

    def leg_penalty(h: SimResult, leg: str) -> float:
        sol = soleus_feedback(h, leg)
        p = w["soleus_peak"] * (max(0.0, 0.5 - sol["force_peak"]) + max(0.0, sol["force_peak"] - 0.9))
        p += w["soleus_peak_pct"] * max(0.0, abs(sol["force_peak_pct"] - 50.0) - 10.0)
        kn = stance_knee(h, leg)
        p += (w["knee_flexion"] * max(0.0, 10.0 - kn["flexion_deg"])
              + w["ke_force"] * max(0.0, 1.0 - kn["ke_force_peak_N"] / 300.0))
        p += w["hyperextension"] * max(0.0, -2.0 - kn["min_stance_deg"])
        p += w["stance_fraction"] * max(0.0, abs(stance_fraction(h, leg) - 0.61) - 0.03)
        if stride_s is not None:
            stride = float(np.mean(np.diff(h.t[heel_strikes(h, leg)])))
            p += w["stride"] * max(0.0, stride - stride_s[1], stride_s[0] - stride)
        return p

    return _mean_over_legs(res, t_from, leg_penalty)


#: issue 15's targets for a human-like walker: (measure, bound, kind, scale); the penalty of a
#: measure is its distance beyond the bound divided by the scale
HUMAN_TARGETS = (
    ("cot", 0.30, "max", 0.30),                      # net COT (Krishnaswamy, J/(N m)); human 0.22 +- 0.02
    ("peak_grf_bw", 1.5, "max", 1.5),                # median peak vertical GRF per stride (BW); human 1.1-1.3
    ("pitch_abs_deg", 6.0, "max", 6.0),              # |mean trunk pitch| (deg); human a few degrees
    ("hip_mean_abs_diff_deg", 5.0, "max", 5.0),      # |mean hip angle - Winter's| (deg)
    ("ankle_work_pos_J_per_kg", 0.35, "min", 0.35),  # positive ankle work per stride (J/kg); human 0.4-0.55
    ("hip_work_pos_J_per_kg", 0.25, "max", 0.25),    # positive hip work per stride (J/kg); human 0.1-0.2
    ("hip_minus_ankle_work_J_per_kg", 0.0, "max", 0.35),  # the ankle, not the hip, propels
    ("limit_work_J_per_kg", 0.05, "max", 0.1),       # work the soft joint limits absorb per stride (J/kg):
                                                     # a free brake (the knee slammed straight in late swing)
)


def human_measures_of(res: SimResult, t_from: float) -> dict[str, float]:
    """The measures of :data:`HUMAN_TARGETS` over the right leg's strides after ``t_from``
    (:func:`neuromech.metrics.human_measures`, the COT from the per-step Krishnaswamy
    accumulators); raises ValueError when there are fewer than two strides."""
    from neuromech import metrics

    h = after(res, t_from)
    strides = heel_strikes(h, "r")
    if len(strides) < 3:
        raise ValueError(f"{len(strides)} right heel strikes after {t_from} s, at least 3 needed")
    st = h.t[strides]
    m = metrics.human_measures(h, st)
    limits = metrics.energy_balance(h, st)["works_J_per_stride"]["joint_limits"]
    i0, i1 = (int(np.searchsorted(h.t, s)) for s in (st[0], st[-1]))
    return {"cot": metrics.cost_of_transport(h, "krishnaswamy2011", i0, i1),
            "peak_grf_bw": m["peak_grf_bw"] if m["peak_grf_bw"] is not None else 10.0,
            "pitch_abs_deg": abs(m["pitch_mean_deg"]),
            "hip_mean_abs_diff_deg": abs(m["hip_mean_minus_winter_deg"]),
            "ankle_work_pos_J_per_kg": m["ankle_work_pos_J_per_kg"],
            "hip_work_pos_J_per_kg": m["hip_work_pos_J_per_kg"],
            "hip_minus_ankle_work_J_per_kg": m["hip_work_pos_J_per_kg"] - m["ankle_work_pos_J_per_kg"],
            "limit_work_J_per_kg": -limits / metrics.body_mass(h.p)}


def target_excess(name: str, value: float) -> float:
    """How far ``value`` of the measure ``name`` lies beyond its bound in :data:`HUMAN_TARGETS`, in
    the measure's unit: 0 when the target is met (KeyError for a name without a target)."""
    bound, kind = next((b, k) for n, b, k, _ in HUMAN_TARGETS if n == name)
    return max(0.0, value - bound if kind == "max" else bound - value)


def human_penalty(res: SimResult, t_from: float) -> float:
    """0 when the walk meets every target of :data:`HUMAN_TARGETS` (after ``t_from``), else the
    sum of the normalised distances beyond them, each capped at 3; 10 where it cannot be
    measured."""
    try:
        m = human_measures_of(res, t_from)
    except Exception:
        return 10.0
    pen = 0.0
    for name, _, _, scale in HUMAN_TARGETS:
        v = m[name]
        if not np.isfinite(v):
            return 10.0
        pen += min(3.0, target_excess(name, v) / scale)
    return float(pen)
