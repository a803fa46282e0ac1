"""Soleus (ankle plantar flexor) feedback contributions in stance (Section III-D): share of the
integrated |stimulation| from the force, velocity and length feedback terms, and their peaks.

    python -m studies.soleus --results results --out OUT
"""

from __future__ import annotations

from pathlib import Path

from studies import reference
from studies.common import Col, Study, participant_table, script_main, summary_value

NAME = "soleus"
TITLE = "Soleus feedback contributions in stance (Section III-D)"
KEYS = {"force": "force share", "velocity": "velocity share", "length": "length share",
        "peak_force": "peak force term", "peak_velocity": "peak velocity term", "peak_length": "peak length term"}
COLUMNS = [Col(k, v, ".3f") for k, v in KEYS.items()]


def values(e) -> dict:
    return {k: summary_value(e, "energetics", "apf_feedback_contributions", k, section="energetics") for k in KEYS}


def table(study: Study):
    paper = {"force": "dominant", "velocity": "small; rises modestly in terminal stance", "length": "nearly zero",
             "peak_force": f"{reference.PAPER_SOLEUS_PEAK_FORCE:g} at 50 % of the cycle (participant 1)",
             "peak_velocity": "value " + reference.NOT_RECOVERED}
    return participant_table(
        study, "soleus", TITLE, COLUMNS, values, reference={"paper (model)": paper},
        notes=["Right leg, samples in the ankle state machine's stance states; each term normalised as in the "
               "paper (force by F_max, velocity by v_max, length by l_opt) times its gain; share = integral of "
               "|term| over stance / sum over the three terms (our measure; neuromech.measures."
               "feedback_contributions).",
               "Human reference: Klint et al. found force feedback dominant in late stance (no number)."])


def build(study: Study, out: Path) -> list[Path]:
    return table(study).write(out)


def main(argv=None) -> int:
    return script_main("python -m studies.soleus", __doc__.splitlines()[0], build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
