"""R (eq. 14, maximum cross-correlation) of joint angles, joint torques and GRF of each
participant's optimum against the human data (Section III-B; the R of Figs. 4 and 5).

    python -m studies.correlations --results results --out OUT
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from studies import reference
from studies.common import Col, Study, participant_table, script_main, summary_value

NAME = "correlations"
TITLE = "R of joint angles, torques and GRF (eq. 14; Figs. 4-5)"
KEYS = {"angle_ankle": "ankle angle", "angle_knee": "knee angle", "angle_hip": "hip angle",
        "torque_ankle": "ankle torque", "torque_knee": "knee torque", "torque_hip": "hip torque",
        "grf_y": "vertical GRF", "grf_x": "horizontal GRF"}
COLUMNS = [Col(k, v, ".3f") for k, v in KEYS.items()] + [Col("r_mean", "mean R of angles (eq. 14)", ".3f")]


def values(e) -> dict:
    out = {k: summary_value(e, "R", k, section="R") for k in KEYS}
    angles = [out[f"angle_{j}"][0] for j in ("ankle", "knee", "hip")]
    out["r_mean"] = (float(np.mean(angles)), None) if all(a is not None for a in angles) else \
        (None, out["angle_ankle"][1] or "an angle's R is undefined")
    return out


def table(study: Study):
    paper = {k: "value " + reference.NOT_RECOVERED for k in KEYS}
    paper["torque_knee"] = paper["torque_hip"] = "'significantly poorer' than ankle (values not recovered)"
    return participant_table(
        study, "correlations", TITLE, COLUMNS, values, reference={"paper (model)": paper},
        notes=["Right leg's mean cycle over the analysed strides against Winter 1991 (angles, GRF) and Dorschky "
               "et al. 2019 P01 (moments); neuromech.metrics.correlations."])


def build(study: Study, out: Path) -> list[Path]:
    return table(study).write(out)


def main(argv=None) -> int:
    return script_main("python -m studies.correlations", __doc__.splitlines()[0], build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
