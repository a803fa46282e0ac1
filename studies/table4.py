"""Table IV: re-optimised series-tendon stiffness and metabolic COT contribution of each
clutch-spring unit of each participant's optimum (Section IV-B; :mod:`optim.stiffness`).

Writes ``table4_stiffness`` (per unit: stiffness ratio and COT-contribution ratio, mean ± SD over
participants, beside the paper's ranges, with the side of the stiffness change and the ridges),
``table4_units`` (every participant and unit with both sides' cost gap, ridge, defect, the
isometric point's constraint violation, Ipopt's iterations, status and solve time; a failed solve
shows its status and no numbers) and ``table4_cot`` (per participant: the walker's COT and its
re-estimate).  A unit whose ratio is above its isometric point's (a defect, not a result), whose
stiffness ratio ends at the NLP's bound or whose solve failed is left out of the means and named
in the notes.

    python -m studies.table4 --results results --out OUT
"""

from __future__ import annotations

import time
from pathlib import Path

from studies import reference
from studies.common import Col, Study, Table, fmt_mean_sd, mean_sd, script_main

NAME = "table4"
TITLE = "Table IV: re-optimised SEE stiffness and metabolic COT contribution"


def solve(study: Study, e) -> tuple[dict | None, str | None]:
    """``(optim.stiffness.table_from_simulation of the re-simulation, reason)``, once per study."""
    if not e.walks:
        return None, e.reason

    def run():
        from optim.stiffness import table_from_simulation

        t0 = time.perf_counter()
        try:
            tab = table_from_simulation(e.res)
        except ValueError as exc:
            return None, f"no record of the clutch units: {exc}"
        except RuntimeError as exc:       # CasADi/Ipopt errors other than a failed solve
            return None, f"re-optimisation failed: {exc}"
        tab["wall_s"] = time.perf_counter() - t0
        return tab, None

    return study.cached(f"table4:{e.name}", run)


def _yes_no(v: bool | None) -> str | None:
    return None if v is None else ("yes" if v else "no")


def _unit_note(r) -> str | None:
    """Why a row is not a result (failed solve, defect, stiffness at the NLP's bound), else None."""
    from optim.stiffness import KAPPA_MAX, KAPPA_MIN

    if not r.success:
        return f"solve failed: {r.status}"
    if r.defect:
        return f"defect, not a result: {r.defect}"
    if r.k_at_bound:
        return (f"not a result: stiffness ratio at the NLP's bound ({KAPPA_MIN:g}-{KAPPA_MAX:g}); "
                f"{r.episodes} episodes of {r.energy_iso_J:.3g} J/stride in all")
    return None


def _direction(rows: list) -> str:
    """``"up 5, down 3, ridge 2 (WBDS04, WBDS11)"`` over ``(participant, UnitResult)`` results."""
    up = sum(r.stiffness_ratio > 1.0 for _, r in rows)
    ridge = [name for name, r in rows if r.ridge]
    text = f"k up {up}, down {len(rows) - up}"
    return text + (f"; ridge {len(ridge)} ({', '.join(ridge)})" if ridge else "; no ridge")


def tables(study: Study) -> list[Table]:
    from optim.stiffness import CLUTCH_UNITS, DEFECT_TOL, RIDGE_RTOL

    solved = {e.name: solve(study, e) for e in study.entries()}
    units = Table("table4_units", "Table IV per participant and unit (optim.stiffness)", [
        Col("unit", "unit", aggregate=False), Col("stiffness_ratio", "k ratio", ".3f"),
        Col("cot_ratio", "COT ratio", ".4f"), Col("side_gap", "other side's cost gap", ".2%"),
        Col("ridge", "ridge", aggregate=False), Col("k_given", "k NSGA-II [N/m]", ".4g"),
        Col("k_opt", "k re-opt [N/m]", ".4g"), Col("episodes", "episodes", "d"),
        Col("energy_iso_J", "E_iso [J/stride]", ".3f"), Col("energy_opt_J", "E_opt [J/stride]", ".3f"),
        Col("iso_violation", "isometric point's violation", ".1e"),
        Col("smoothing_change", "smoothing change", ".1e"), Col("iterations", "Ipopt iterations", "d"),
        Col("status", "Ipopt status", aggregate=False), Col("solve_time_s", "solve time [s]", ".3f")],
        aggregate=False)
    cot = Table("table4_cot", "Table IV: total COT, walker and re-estimated", [
        Col("cot_total", "walker COT [J/(N m)]", ".4f"), Col("cot_reestimated", "re-estimated COT [J/(N m)]", ".4f"),
        Col("strides", "strides", "d", aggregate=False), Col("stride_time", "stride time [s]", ".3f"),
        Col("solve_s", "wall time [s]", ".2f")])
    results: dict[str, list] = {u: [] for u in CLUTCH_UNITS}   # (participant, UnitResult) of the results
    not_results: dict[str, list[str]] = {u: [] for u in CLUTCH_UNITS}
    for name, (tab, why) in solved.items():
        if tab is None:
            units.add(name, {}, why)
            cot.add(name, {}, why)
            continue
        for r in tab["rows"]:
            row = r.row()
            values = {k: row.get(k) for k in (c.key for c in units.columns)}
            values["ridge"] = _yes_no(r.ridge)
            note = _unit_note(r)
            units.add(name, values, note)
            if note is None:
                results[r.unit].append((name, r))
            else:
                not_results[r.unit].append(f"{name}: {note}")
        note = None if tab["cot_reestimated"] is not None else \
            "re-estimate n/a: a unit's solve failed or is a defect, or no COT"
        cot.add(name, {"cot_total": tab["cot_total"], "cot_reestimated": tab["cot_reestimated"],
                       "strides": tab["strides"], "stride_time": tab["stride_time"], "solve_s": tab.get("wall_s")},
                note)
    cot.reference = {"paper (model)": {
        "cot_total": "the optimum's (Fig. 3a; value not recovered)",
        "cot_reestimated": "'no significant energetic difference' (value not recovered)"}}
    walking = sum(e.walks for e in study.entries())
    head = (f"{walking} of {len(study.participants)} participants' optima walk the {study.duration:g} s "
            "re-simulation; the others are n/a.")
    method = ("Data: every loaded episode of the right leg's clutch unit over the analysed strides, each relative "
              "to its clutch's lock (nothing averaged); energies per stride.  Two Ipopt solves per unit, with "
              "k <= k_given and k >= k_given, both from the isometric point (walker's stiffness, fibre at l_opt), "
              f"the cheaper kept.  Ridge: both are minima off k_given within {RIDGE_RTOL:.1%} of each other's "
              "cost, so the direction of the stiffness ratio is not a finding.  A COT ratio above "
              f"1 + {DEFECT_TOL:g} is a defect, not a result, and so is a stiffness ratio at the NLP's bound "
              "(optim.stiffness).")
    cot.notes = [head, "Re-estimate: the walker's COT with each unit's isometric energy replaced by its re-optimised "
                       "one, on both legs (optim.stiffness.stiffness_table)."]
    units.notes = [head, method]
    lo_k, hi_k = reference.PAPER_TABLE4["stiffness_ratio"]
    lo_c, hi_c = reference.PAPER_TABLE4["cot_ratio"]
    summary = Table("table4_stiffness", TITLE, [
        Col("stiffness_ratio", "stiffness ratio (re-opt / NSGA-II)"), Col("cot_ratio", "COT-contribution ratio"),
        Col("direction", "side of k_given"),
        Col("paper_stiffness", "paper: stiffness ratio"), Col("paper_cot", "paper: COT ratio")],
        label_header="unit", aggregate=False)
    for u in CLUTCH_UNITS:
        cells = {}
        for k in ("stiffness_ratio", "cot_ratio"):
            m, s, n = mean_sd([getattr(r, k) for _, r in results[u]])
            cells[k] = fmt_mean_sd(m, s, n, ".3f" if k == "stiffness_ratio" else ".4f")
        cells["direction"] = _direction(results[u]) if results[u] else None
        cells.update(paper_stiffness=f"{lo_k:g}-{hi_k:g} over the six units", paper_cot=f"{lo_c:g}-{hi_c:g}")
        summary.add(u, cells, "; ".join(not_results[u]) or None)
    summary.notes = [head, "Per unit: mean ± SD over participants of the re-optimised over the NSGA-II stiffness, and "
                           "of the re-optimised over the isometric metabolic energy (= ratio of the unit's COT "
                           "contributions); direct collocation with Ipopt (optim.stiffness; smoothing of f_V and phi "
                           "at v = 0 changes the energy by < 1 %).", method,
                     "Paper: the six units' ranges (per-unit values not recovered), participant 1 only."]
    return [summary, units, cot]


def build(study: Study, out: Path) -> list[Path]:
    paths = []
    for t in tables(study):
        paths += t.write(out)
    return paths


def main(argv=None) -> int:
    return script_main("python -m studies.table4", __doc__.splitlines()[0], build, argv)


if __name__ == "__main__":
    raise SystemExit(main())
