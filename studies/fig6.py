"""Fig. 6: potential + kinetic, elastic and total mechanical energy over the gait cycle (mean ± SD
over strides).

Writes ``fig6.png`` (the representative participant: the first listed whose optimum walks),
``fig6_<participant>.png`` for every walking participant, ``fig6.txt`` (each participant's
strides, or why it has none) and the table ``fig6_peaks`` (where in the cycle the mean elastic
and potential + kinetic energies peak, beside the paper's 45/95 % and 28/78 %).

    python -m studies.fig6 --results results --out OUT
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from studies import reference
from studies.common import Col, Study, cycles, participant_table, script_main
from studies.figcycle import build_cycle_figure

NAME = "fig6"
TITLE = "Fig. 6: mechanical energy"


def peaks(pct: np.ndarray, curve: np.ndarray, k: int = 2) -> list[float]:
    """Gait-cycle positions (%) of the ``k`` highest local maxima of a periodic ``curve`` sampled
    at ``pct`` (0..100, last sample = first), in cycle order."""
    y = np.asarray(curve, float)[:-1]
    x = np.asarray(pct, float)[:-1]
    is_max = (y >= np.roll(y, 1)) & (y > np.roll(y, -1))
    idx = np.flatnonzero(is_max)
    top = idx[np.argsort(y[idx])[::-1][:k]]
    return sorted(float(x[i]) for i in top)


COLUMNS = [Col("elastic_1", "elastic peak 1 [%]", ".0f"), Col("elastic_2", "elastic peak 2 [%]", ".0f"),
           Col("pk_1", "potential+kinetic peak 1 [%]", ".0f"), Col("pk_2", "potential+kinetic peak 2 [%]", ".0f"),
           Col("elastic_range_J", "elastic energy range [J]", ".1f"),
           Col("pk_range_J", "potential+kinetic range [J]", ".1f")]


def peak_values(study: Study, e) -> dict:
    cd, why = cycles(e, study)
    if cd is None:
        return {c.key: (None, why) for c in COLUMNS}
    pct = cd["E_potential"].pct
    curves = {"elastic": cd["E_elastic"].mean, "pk": cd["E_potential"].mean + cd["E_kinetic"].mean}
    out = {}
    for key, c in curves.items():
        p = peaks(pct, c)
        for j in (1, 2):
            out[f"{key}_{j}"] = (p[j - 1], None) if len(p) >= j else (None, f"fewer than {j} maxima of {key}")
        out[f"{key}_range_J"] = (float(np.ptp(c)), None)
    return out


def peaks_table(study: Study):
    pe, pk = reference.PAPER_FIG6_PEAKS["elastic"], reference.PAPER_FIG6_PEAKS["potential + kinetic"]
    paper = {"elastic_1": f"{pe[0]:g}", "elastic_2": f"{pe[1]:g}", "pk_1": f"{pk[0]:g}", "pk_2": f"{pk[1]:g}"}
    return participant_table(
        study, "fig6_peaks", "Fig. 6: where the mean energies peak in the gait cycle", COLUMNS,
        lambda e: peak_values(study, e), reference={"paper (model, participant 1)": paper},
        notes=["The two highest local maxima of the mean curve over the analysed strides (right heel strike = 0 %); "
               "the paper: elastic energy storage peaks around 45 and 95 %, potential/kinetic energy at 28 and 78 % "
               "(phase-shifted: exchange between the domains)."])


def build(study: Study, out: Path) -> list[Path]:
    from neuromech.figures import fig6_energy

    paths = build_cycle_figure(study, out, NAME, TITLE, lambda cd, path, title: fig6_energy(cd, path, title=title))
    return paths + peaks_table(study).write(out)


def main(argv=None) -> int:
    return script_main("python -m studies.fig6", __doc__.splitlines()[0], build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
