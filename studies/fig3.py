"""Fig. 3: metabolic COT against mean R for every walker in the speed band (``archive.csv``),
the human COT band shaded, the optimum (``run.json``) marked, one panel per participant.

    python -m studies.fig3 --results results --out OUT
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from studies.common import Study, dig, number, placeholder_png, script_main

NAME = "fig3"
TITLE = "Fig. 3: COT against mean R of the band walkers"


def panel(e) -> tuple[tuple | None, str]:
    """``((participant label, cot, r, optimum index, re-simulated optimum), note)`` from the
    committed archive: the archive's COTs are those the search recorded (before the session-5
    energetics fix: fibre velocity of the force-velocity rule, start force for a step's work), the
    re-simulated optimum's ``(cot, mean R)`` today's (None if it cannot be computed)."""
    if e.archive is None:
        return None, e.file_notes.get("archive.csv") or e.reason or "no archive.csv"
    rows = [r for r in e.archive if number(r.get("cot_krishnaswamy2011")) is not None
            and number(r.get("r_mean")) is not None]
    cot = np.array([r["cot_krishnaswamy2011"] for r in rows], float)
    r = np.array([r["r_mean"] for r in rows], float)
    opt, note = None, f"{len(rows)} band walkers"
    o = (e.run or {}).get("optimum")
    if isinstance(o, dict):
        for k, row in enumerate(rows):
            if row.get("generation") == number(o.get("generation")) and row.get("idx") == number(o.get("idx")):
                opt = k
                break
        else:
            note += "; the optimum of run.json is not in archive.csv"
    else:
        note += "; no optimum in run.json" if e.run is not None else "; no run.json"
    resim = None
    if opt is not None and e.walks:  # the optimum re-simulated with today's walker and energetics
        c = number(dig(e.summary, "cot_J_per_N_m", "krishnaswamy2011"))
        rs = [number(dig(e.summary, "R", f"angle_{j}")) for j in ("ankle", "knee", "hip")]
        if c is not None and None not in rs:
            resim = (c, float(np.mean(rs)))
            note += (f"; optimum COT {cot[opt]:.3f} as the search recorded it, {c:.3f} re-simulated today "
                     f"(R {r[opt]:.3f}, {resim[1]:.3f})")
    label = e.name if rows else f"{e.name} (no band walkers)"
    return (label, cot, r, opt, resim), note


def build(study: Study, out: Path) -> list[Path]:
    from neuromech.figures import fig3_cot_r

    panels, lines, missing = [], [], []
    for e in study.entries():
        p, note = panel(e)
        lines.append(f"{e.name}: {note}")
        if p is None:
            missing.append(e.name)
        else:
            panels.append(p)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path, txt = out / "fig3.png", out / "fig3.txt"
    txt.write_text("\n".join(lines) + "\n", encoding="utf-8")
    if not panels:
        return [placeholder_png(path, TITLE + ": no participant has an archive.csv", lines), txt]
    title = ("Fig. 3: COT (Krishnaswamy, eq. 13) against mean R of the walkers in the speed band\n"
             "(COTs as the searches recorded them; the open circle: the optimum re-simulated today)")
    if missing:
        title += f"\nno archive.csv: {', '.join(missing)} (fig3.txt says why)"
    fig3_cot_r(panels, path, title=title)
    return [path, txt]


def main(argv=None) -> int:
    return script_main("python -m studies.fig3", __doc__.splitlines()[0], build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
