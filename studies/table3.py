"""Table III: energy transfer between leg joints by the biarticular units (eq. 15), percentage
recovery (eqs. 16-18) and muscle fibre and elastic works (FibNet, FibPos, FibNeg, ElaPos) of
each participant's optimum, normalised by body weight x leg length (and in J).

    python -m studies.table3 --results results --out OUT
"""

from __future__ import annotations

from pathlib import Path

from studies import reference
from studies.common import Col, Study, participant_table, script_main, summary_value

NAME = "table3"
TITLE = "Table III: walking model mechanical energetics"
COLUMNS = [Col("ankle_knee", "E ankle->knee (AKP) [-]", ".4f"), Col("knee_hip", "E knee->hip (KHP+KHA) [-]", ".4f"),
           Col("ankle_knee_J", "ankle->knee [J]", ".3f"), Col("knee_hip_J", "knee->hip [J]", ".3f"),
           Col("recovery", "REC PE-KE [%]", ".1f"), Col("recovery_elastic", "REC (PE+KE)-elastic, eq. 18 [%]", ".1f"),
           Col("FibNet", "FibNet [-]", ".4f"), Col("FibPos", "FibPos [-]", ".4f"), Col("FibNeg", "FibNeg [-]", ".4f"),
           Col("ElaPos", "ElaPos [-]", ".4f"), Col("FibNet_J", "FibNet [J]", ".2f"),
           Col("FibPos_J", "FibPos [J]", ".2f"), Col("FibNeg_J", "FibNeg [J]", ".2f"),
           Col("ElaPos_J", "ElaPos [J]", ".2f")]


def mgl(e) -> float:
    """Body weight x leg length (N m) of the participant's model (the normalisation of eq. 15)."""
    from eom.params import standing_hip_height, total_mass
    from neuromech.params import PARAM_NAMES

    P = dict(zip(PARAM_NAMES, e.params))
    return float(total_mass(P) * P["g"] * standing_hip_height(P))


def values(e) -> dict:
    def en(*path):
        return summary_value(e, "energetics", *path, section="energetics")

    out = {"ankle_knee": en("energy_transfer", "AKP->knee")}
    khp, kha = en("energy_transfer", "KHP->hip"), en("energy_transfer", "KHA->hip")
    out["knee_hip"] = (khp[0] + kha[0], None) if khp[0] is not None and kha[0] is not None else (None, khp[1] or kha[1])
    w = mgl(e) if e.walks else None
    for k in ("ankle_knee", "knee_hip"):
        v, why = out[k]
        out[f"{k}_J"] = (None if v is None else v * w, why)
    out["recovery"] = en("recovery_percent")
    out["recovery_elastic"] = en("recovery_with_elastic_percent")
    for k in ("FibNet", "FibPos", "FibNeg", "ElaPos"):
        out[k] = en("fibre_work", k)
        out[f"{k}_J"] = en("fibre_work", f"{k}_J")
    return out


def table(study: Study):
    p1 = reference.PAPER_TRANSFER_P1_J
    paper = {"ankle_knee_J": f"{p1['ankle_knee']:g} (participant 1)",
             "knee_hip_J": f"{p1['knee_hip']:g} (participant 1)",
             "ankle_knee": "'small' for all participants", "knee_hip": "'relatively small'",
             "recovery_elastic": "value " + reference.NOT_RECOVERED,
             "FibNet": "smaller than the literature [4]-[6]", "FibPos": "smaller than the literature",
             "FibNeg": "smaller than the literature", "ElaPos": "larger than the literature"}
    return participant_table(
        study, "table3_energetics", TITLE, COLUMNS, values, reference={"paper (model)": paper},
        notes=["Per gait cycle (mean over the analysed right-leg strides), neuromech.metrics.energetics. Transfer "
               "(eq. 15): net work of each biarticular unit at its proximal joint (+ = distal to proximal), "
               "normalised by M g L (L = hip-joint height standing); [J] = that times M g L.",
               "Recovery: Cavagna's between potential and kinetic energy, and eq. 18 between the potential+kinetic "
               "and the elastic curve (our reconstruction).",
               "Fibre works: positive, negative and net work of the Hill contractile elements (both legs); ElaPos: "
               "positive work of every elastic element (tendons, clutch springs, hip ligament).",
               "Human: the paper cites no human values for these measures; its Table III values were not "
               "recovered."])


def build(study: Study, out: Path) -> list[Path]:
    return table(study).write(out)


def main(argv=None) -> int:
    return script_main("python -m studies.table3", __doc__.splitlines()[0], build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
