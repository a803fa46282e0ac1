"""Net COT of each participant's optimum under the three metabolic models (Section III-C):
Krishnaswamy et al. 2011 (eq. 13, the optimiser's), Umberger et al. 2003 and Bhargava et al.
2004 / Anderson & Pandy, beside the human net COT.

    python -m studies.cot_models --results results --out OUT
"""

from __future__ import annotations

from pathlib import Path

from studies import reference
from studies.common import Col, Study, participant_table, script_main, summary_value

NAME = "cot_models"
TITLE = "Metabolic COT under three metabolic models (Section III-C)"
MODELS = {"krishnaswamy2011": "Krishnaswamy 2011 (eq. 13)", "umberger2003": "Umberger 2003",
          "bhargava2004": "Bhargava 2004 / Anderson-Pandy"}
#: the Krishnaswamy COT's shares (both legs): the Hill muscles, and the six clutch units together
SHARES = {"APF": "soleus APF", "HE": "hip extensor HE", "HF": "hip flexor HF"}
CLUTCHES = ("AD", "AKP", "KE", "KF", "KHP", "KHA")
COLUMNS = ([Col(k, f"{v} [J/(N m)]", ".3f") for k, v in MODELS.items()]
           + [Col(f"kr_{k}", f"Krishnaswamy: {v}", ".3f") for k, v in SHARES.items()]
           + [Col("kr_clutches", "Krishnaswamy: the six clutch units", ".3f")])


def values(e) -> dict:
    out = {k: summary_value(e, "cot_J_per_N_m", k) for k in MODELS}
    out.update({f"kr_{k}": summary_value(e, "cot_by_muscle", k) for k in SHARES})
    parts = [summary_value(e, "cot_by_muscle", k) for k in CLUTCHES]
    missing = next((p for p in parts if p[0] is None), None)
    out["kr_clutches"] = missing if missing is not None else (sum(p[0] for p in parts), None)
    return out


def table(study: Study):
    human = {k: reference.human_cot_text() for k in MODELS}  # the shares' columns have no human value
    paper = {"krishnaswamy2011": "within 1 SD of the human COT (value not recovered)",
             "umberger2003": "'good agreement' with human (value not recovered)",
             "bhargava2004": "'good agreement' with human (Anderson & Pandy's method; value not recovered)"}
    return participant_table(
        study, "cot_models", TITLE, COLUMNS, values, reference={"human (net)": human, "paper (model)": paper},
        notes=["Net muscle metabolic energy over the analysed strides (no basal rate) / (body weight x distance); "
               "Krishnaswamy integrated every step inside the walker, Umberger and Bhargava from the 5-ms records "
               "(neuromech.metrics)."])


def build(study: Study, out: Path) -> list[Path]:
    return table(study).write(out)


def main(argv=None) -> int:
    return script_main("python -m studies.cot_models", __doc__.splitlines()[0], build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
