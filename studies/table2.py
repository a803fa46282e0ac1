"""Table II: walking speed, step length, stride time and net COT of each participant's optimum,
beside the human values (WBDS comfortable speed per participant; Winter 1991 stride time and
step length; the assumed human net COT).

    python -m studies.table2 --results results --out OUT
"""

from __future__ import annotations

from pathlib import Path

from optim.objectives import SPEED_BAND
from studies import reference
from studies.common import Col, Study, mean_sd, participant_table, script_main, summary_value

NAME = "table2"
TITLE = "Table II: walking speed, step length, stride time (and COT)"
COLUMNS = [Col("speed", "speed [m/s]", ".3f"), Col("speed_human", "human speed, WBDS [m/s]", ".2f"),
           Col("step_length", "step length [m]", ".3f"), Col("stride_time", "stride time [s]", ".3f"),
           Col("stride_length", "stride length [m]", ".3f"), Col("cot", "net COT, eq. 13 [J/(N m)]", ".3f"),
           Col("strides", "right-leg strides analysed", "d"),
           Col("strides_both", "strides of both legs (stride time, length)", "d")]
#: column -> summary path
FIELDS = {"speed": ("speed_m_s",), "step_length": ("step_length_m",), "stride_time": ("stride_time_s",),
          "stride_length": ("stride_length_m",), "cot": ("cot_J_per_N_m", "krishnaswamy2011"),
          "strides": ("strides_analysed",), "strides_both": ("strides_both_legs",)}


def values(e) -> dict:
    out = {k: summary_value(e, *path) for k, path in FIELDS.items()}
    for k in ("strides", "strides_both"):
        if out[k][0] is not None:
            out[k] = (int(out[k][0]), None)
    out["speed_human"] = (reference.wbds_value(e.name, "comfortable_speed_m_per_s"), None)
    return out


def table(study: Study):
    st, st_sd = reference.winter_summary("stride_time_s")
    sl, _ = reference.winter_summary("step_length_m")
    v, _ = reference.winter_summary("walking_speed_m_per_s")
    speeds = [reference.wbds_value(n, "comfortable_speed_m_per_s") for n in study.participants]
    m, s, n = mean_sd(speeds)
    human = {"speed": f"WBDS comfortable speeds of these participants: {m:.2f} ± {s or 0:.2f} (n = {n}); "
                      f"Winter 1991: {v:.3f}" if m is not None else f"Winter 1991: {v:.3f}",
             "step_length": f"{sl:.3f} (Winter 1991, speed x stride time / 2)",
             "stride_time": f"{st:.3f} ± {st_sd:.3f} (Winter 1991)",
             "stride_length": f"{2 * sl:.3f} (Winter 1991)",
             "cot": reference.human_cot_text()}
    band = f"{SPEED_BAND[0]:g}-{SPEED_BAND[1]:g}"
    paper = {"speed": band + " (the optimiser's band; Table II values " + reference.NOT_RECOVERED + ")",
             "step_length": "'somewhat longer' than human (§III-B-2)", "stride_time": "'somewhat longer' than human",
             "cot": "within 1 SD of the human COT (values not recovered)"}
    return participant_table(
        study, "table2_gait", TITLE, COLUMNS, values, reference={"human": human, "paper (model)": paper},
        notes=["Model values from neuromech.metrics.summarize of the re-simulated optimum.  Right-leg strides "
               "analysed: from the third right heel strike on (all with fewer than five), the strides of the "
               "COT, R and the cycle figures; stride time and length average those and every left-leg stride "
               "(strides of both legs); COT = net muscle metabolic energy "
               "(Krishnaswamy et al. 2011, eq. 13; no basal rate) / (body weight x distance).",
               "Human speed: each participant's comfortable treadmill speed (WBDS); the participants' own step "
               "lengths and stride times are not in our copy of WBDS, so Winter's (1991) ensemble is given."])


def build(study: Study, out: Path) -> list[Path]:
    return table(study).write(out)


def main(argv=None) -> int:
    return script_main("python -m studies.table2", __doc__.splitlines()[0], build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
