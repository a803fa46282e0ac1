"""Issue 15's human targets for each participant's optimum: net COT (Krishnaswamy, eq. 13), the
median peak vertical GRF, the trunk pitch, the hip angle against Winter's, the positive ankle and hip
work, the work of the soft joint limits, R of the joint angles, FibNet and the energy budget, and
the Hill tendons' strain at F_max, the mechanism penalty of the gait tests (over the second half of
the walk, as ``tests/test_gait_cycle.py`` measures it), and the speed of the same walker at half the
step (20 s at dt = 0.25 ms) and over the last 40 s of a 60-s walk (n/a where that walk falls) --
each with the target, and how many targets the walker meets.  The last three need a re-simulation
longer than 10 s.

    python -m studies.human_targets --results results --out OUT
    python -m studies.human_targets --results runs/human_fit_results --out OUT   # any results folder

The measures are :func:`neuromech.mechanisms.human_measures_of` (from 5 s on, the right leg's
strides) and the summary's (:func:`neuromech.metrics.summarize`); the targets are
:data:`neuromech.mechanisms.HUMAN_TARGETS`, ``R >= 0.95``, ``FibNet > 0``, a budget residual below
1 % and :data:`neuromech.params.TENDON_STRAIN_MAX`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from studies.common import Col, Study, participant_table, script_main

NAME = "human_targets"
TITLE = "Issue 15's human targets: energy, propulsion, loads, posture, tendons"
#: from this time on (s) the measures are taken, as in the issue
T_FROM = 5.0
#: (key, header, format, target text, test of the value)
TARGETS = (
    ("cot", "net COT, Krishnaswamy [J/(N m)]", ".3f", "<= 0.30", lambda v: v <= 0.30),
    ("peak_grf_bw", "median peak vertical GRF [BW]", ".2f", "<= 1.5", lambda v: v <= 1.5),
    ("pitch_abs_deg", "|mean trunk pitch| [deg]", ".1f", "<= 6", lambda v: v <= 6.0),
    ("hip_mean_abs_diff_deg", "|mean hip angle - Winter's| [deg]", ".1f", "<= 5", lambda v: v <= 5.0),
    ("ankle_work_pos_J_per_kg", "positive ankle work [J/kg/stride]", ".3f", ">= 0.35", lambda v: v >= 0.35),
    ("hip_work_pos_J_per_kg", "positive hip work [J/kg/stride]", ".3f", "<= 0.25", lambda v: v <= 0.25),
    ("ankle_minus_hip_J_per_kg", "ankle - hip positive work [J/kg]", ".3f", "> 0", lambda v: v > 0.0),
    ("limit_work_J_per_kg", "joint-limit work [J/kg/stride]", ".3f", "<= 0.05", lambda v: v <= 0.05),
    ("r_angles", "mean R of the angles", ".3f", ">= 0.95", lambda v: v >= 0.95),
    ("fibnet_J", "FibNet [J/stride]", ".1f", "> 0", lambda v: v > 0.0),
    ("residual_pct", "|energy-budget residual| [%]", ".2f", "< 1", lambda v: v < 1.0),
    ("tendon_strain_max", "largest Hill tendon strain at F_max", ".3f", "<= 0.10", lambda v: v <= 0.10),
    ("mechanism", "mechanism penalty (Fig. 2 cycles, soleus, push-off, ligament)", ".3f", "<= 0.1",
     lambda v: v <= 0.1),
    ("speed_dt_025", "speed at dt = 0.25 ms, 20 s [m/s]", ".3f", "1.2-1.35", lambda v: 1.2 <= v <= 1.35),
    ("speed_60s", "steady speed of a 60-s walk, 20-60 s [m/s]", ".3f", "1.2-1.35", lambda v: 1.2 <= v <= 1.35),
)
COLUMNS = [Col(k, h, f) for k, h, f, _, _ in TARGETS] + [Col("met", f"targets met (of {len(TARGETS)})", ".0f")]


def measures(e) -> tuple[dict[str, float | None], list[str]]:
    """The measures of :data:`TARGETS` of a walking entry (None where the run cannot define one)
    and why those are missing."""
    from neuromech.mechanisms import human_measures_of, mechanism_penalty

    s = e.summary
    out: dict[str, float | None] = dict.fromkeys(k for k, *_ in TARGETS)
    why = []
    out["tendon_strain_max"] = float(max(s["tendons"]["strain_at_f_max"].values()))
    r, eb = s.get("R"), s.get("energy_balance")
    if r and eb:
        out["r_angles"] = float(np.mean([r["angle_hip"], r["angle_knee"], r["angle_ankle"]]))
        out["fibnet_J"] = float(eb["fibre_net_J_per_stride"])
        out["residual_pct"] = float(abs(100.0 * eb["residual_fraction"]))
    if e.res.t[-1] > 2 * T_FROM:
        out["mechanism"] = float(mechanism_penalty(e.res, e.res.t[len(e.res.t) // 2]))
        out["speed_dt_025"], out["speed_60s"] = _step_and_long_walk_speeds(e.res.p, why)
    try:
        h = human_measures_of(e.res, T_FROM)
    except ValueError as exc:
        why.append(f"human measures from {T_FROM:g} s: {exc}")
    else:
        out.update({k: float(h[k]) for k in ("cot", "peak_grf_bw", "pitch_abs_deg", "hip_mean_abs_diff_deg",
                                             "ankle_work_pos_J_per_kg", "hip_work_pos_J_per_kg",
                                             "limit_work_J_per_kg")})
        out["ankle_minus_hip_J_per_kg"] = float(h["ankle_work_pos_J_per_kg"] - h["hip_work_pos_J_per_kg"])
    return out, why


def _step_and_long_walk_speeds(p: np.ndarray, why: list[str]) -> tuple[float | None, float | None]:
    """Speed of a 20-s walk at dt = 0.25 ms and the steady speed (20-60 s) of a 60-s walk; None
    (and the reason in ``why``) for a walk that does not complete."""
    from neuromech import metrics
    from neuromech.runner import simulate
    from neuromech.walker import SimConfig

    half = simulate(p, 20.0, SimConfig(dt=2.5e-4, substeps=20))
    long = simulate(p, 60.0)
    out: list[float | None] = [None, None]
    if half.completed:
        out[0] = metrics.summarize(half)["speed_m_s"]
    else:
        why.append(f"at dt = 0.25 ms it {half.status} at {half.t_end:.1f} s")
    if long.completed:
        out[1] = metrics.speed_after(long, 20.0)
    else:
        why.append(f"the 60-s walk {long.status} at {long.t_end:.1f} s")
    return out[0], out[1]


def values(e) -> dict:
    """``{key: (value, reason)}`` of a participant's row; ``met`` counts the measured targets met."""
    if not e.walks:
        return {c.key: (None, e.reason) for c in COLUMNS}
    m, why = measures(e)
    note = "; ".join(why) or None
    out = {k: (m[k], None if m[k] is not None else note) for k, *_ in TARGETS}
    out["met"] = (float(sum(m[k] is not None and bool(test(m[k])) for k, _, _, _, test in TARGETS)), None)
    return out


def table(study: Study):
    target = {k: t for k, _, _, t, _ in TARGETS}
    target["met"] = str(len(TARGETS))
    return participant_table(study, NAME, TITLE, COLUMNS, values, reference={"issue 15 target": target},
                             notes=[f"From {T_FROM:g} s of each re-simulation on (the right leg's strides); "
                                    "neuromech.mechanisms.human_measures_of and neuromech.metrics.summarize."])


def build(study: Study, out: Path) -> list[Path]:
    return table(study).write(out)


def main(argv=None) -> int:
    return script_main("python -m studies.human_targets", __doc__.splitlines()[0], build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
