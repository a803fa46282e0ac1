"""Human values and the paper's own numbers that the study tables are set beside.

Only values we hold are given, each with its source; where the paper cites a human value that
was lost from our copy of the paper (a text copy of Endo & Herr 2014 with its numbers stripped
in most places; Herr & Grabowski 2012, Proc R Soc B 279:457-464, was not found), the table
says "not recovered" instead of a number.

* Participants (Table I, human column of Table II's speed): the WBDS table shipped in
  ``eom/data/fukuchi2018_wbds/wbds_subjects.csv`` (Fukuchi et al. 2018): body mass, height,
  leg length (landmarks not stated in our copy), comfortable treadmill speed.
* Stride time and step length: Winter (1991) natural cadence, ``neuromech/data/
  winter1991_normal_cadence`` summary (stride time as stored, step length derived there as
  speed x stride time / 2); the WBDS per-participant cadences are not in our copy.
* Net COT: :data:`optim.results.HUMAN_NET_COT`, an assumption (0.22 ± 0.02 J/(N m)) recorded in
  every run.json; the paper's value (Herr & Grabowski 2012, its ref. [9], "total 0.35 J/Nm minus
  basal") was not recovered.
* The paper's model values that survive in its text (participant 1 or all nine): Table IV's
  ranges, the energy transfers of participant 1, the soleus force-feedback peak, the timing of the
  energy peaks of Fig. 6, and Neptune et al.'s eq. (21) efficiency.
"""

from __future__ import annotations

import csv
import io
from functools import cache
from importlib.resources import files

from optim.results import HUMAN_NET_COT

PAPER = "Endo & Herr 2014"
NOT_RECOVERED = "not recovered (numbers lost from our copy of the paper)"


@cache
def wbds() -> dict[str, dict]:
    """``{subject_id: row}`` of the shipped WBDS subject table (numbers as floats)."""
    text = (files("eom.data.fukuchi2018_wbds") / "wbds_subjects.csv").read_text(encoding="utf-8")
    out = {}
    for r in csv.DictReader(io.StringIO(text)):
        row = dict(r)
        for k in ("age_years", "body_height_m", "body_mass_kg", "leg_length_m", "comfortable_speed_m_per_s"):
            try:
                row[k] = float(r[k])
            except (TypeError, ValueError):
                row[k] = None
        out[r["subject_id"]] = row
    return out


def wbds_value(participant: str, key: str) -> float | None:
    """A WBDS value of a participant (None for a name not in the WBDS table, e.g. ``nominal``)."""
    row = wbds().get(participant)
    return None if row is None else row.get(key)


def winter_summary(quantity: str) -> tuple[float | None, float | None]:
    """``(value, sd)`` of Winter's (1991) summary (sd None where not given)."""
    import math

    from neuromech.reference_data import load_reference

    v = load_reference("winter1991").summary.get(quantity)
    if v is None or isinstance(v[0], str):
        return None, None
    return float(v[0]), (None if math.isnan(v[1]) else float(v[1]))


def human_cot_text() -> str:
    """The human net COT beside which the tables set the model's (J/(N m))."""
    return (f"{HUMAN_NET_COT[0]:g} ± {HUMAN_NET_COT[1]:g} (assumed, as in the optimiser: commonly quoted 0.20-0.24; "
            "the paper's value, Herr & Grabowski 'total 0.35 J/Nm minus basal', not recovered)")


#: Table IV of the paper: re-optimised over NSGA-II stiffness, and COT-contribution ratios (text, §IV-B)
PAPER_TABLE4 = {"stiffness_ratio": (1.05, 1.18), "cot_ratio": (0.58, 0.99)}
#: the paper's participant 1 (§III-C-2): ankle -> knee 0.13 J, knee -> hip 1.9 J per gait cycle
PAPER_TRANSFER_P1_J = {"ankle_knee": 0.13, "knee_hip": 1.9}
#: the paper's participant 1 (§III-D): peak normalised soleus force feedback 0.65 at 50 % of the cycle
PAPER_SOLEUS_PEAK_FORCE = 0.65
#: the paper's Fig. 6 (participant 1): elastic energy peaks at 45 and 95 %, potential + kinetic at 28 and 78 %
PAPER_FIG6_PEAKS = {"elastic": (45.0, 95.0), "potential + kinetic": (28.0, 78.0)}
#: Neptune et al. 2008 (the paper's ref. [4]), a simulation: eq. (21) efficiency 0.59
NEPTUNE_ETA21 = 0.59
