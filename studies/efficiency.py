"""Mechanical efficiencies of walking, eqs. (19)-(21) (Section IV-A), of each participant's
optimum, beside the values the paper cites.

    python -m studies.efficiency --results results --out OUT
"""

from __future__ import annotations

from pathlib import Path

from studies import reference
from studies.common import Col, Study, participant_table, script_main, summary_value

NAME = "efficiency"
TITLE = "Mechanical efficiencies, eqs. (19)-(21)"
KEYS = {"eta19": "eq. 19: W+_COM / E_met", "eta19_pos_neg": "eq. 19 with |W-_COM|: (W+ + |W-|)_COM / E_met",
        "eta_joint_pos": "W+_joint / E_met", "eta20": "eq. 20: (W+ + |W-|)_joint / E_met",
        "eta21": "eq. 21: W+_CE / E_met"}
COLUMNS = [Col(k, v, ".3f") for k, v in KEYS.items()]


def values(e) -> dict:
    return {k: summary_value(e, "energetics", "efficiency", k, section="energetics") for k in KEYS}


def table(study: Study):
    lit = {"eta19": "human, Donelan et al. 2002 at 1.27 m/s: " + reference.NOT_RECOVERED,
           "eta19_pos_neg": "(reading of eq. 19 with negative work; the paper's exact form was lost)",
           "eta20": "human, Umberger et al. at 1.3 m/s, and Neptune et al.'s model: " + reference.NOT_RECOVERED,
           "eta21": f"{reference.NEPTUNE_ETA21:g} (Neptune et al. 2008, a simulation, the paper's ref. [4])"}
    paper = {k: "value " + reference.NOT_RECOVERED for k in ("eta19", "eta20", "eta21")}
    paper["eta21"] = "smaller than Neptune's: most muscles isometric (value not recovered)"
    return participant_table(
        study, "efficiency", TITLE, COLUMNS, values, reference={"literature": lit, "paper (model)": paper},
        notes=["Per gait cycle over the analysed strides (neuromech.metrics.energetics, "
               "neuromech.measures.efficiencies); "
               "E_met = Umberger 2003 metabolic energy ('the same metabolic cost as Umberger et al.'); COM work "
               "from the total GRF times the COM velocity; joint work summed over the six joints; W+_CE the "
               "positive work of every contractile element."])


def build(study: Study, out: Path) -> list[Path]:
    return table(study).write(out)


def main(argv=None) -> int:
    return script_main("python -m studies.efficiency", __doc__.splitlines()[0], build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
