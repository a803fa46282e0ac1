"""Table IV: re-optimised series-tendon stiffness and metabolic COT contribution of each
clutch-spring unit of each participant's optimum (Section IV-B; :mod:`optim.stiffness`).

Writes ``table4_stiffness`` (per unit: stiffness ratio and COT-contribution ratio, mean ± SD over
participants, beside the paper's ranges), ``table4_units`` (every participant and unit with
Ipopt's iterations, status and solve time; a failed solve shows its status and no numbers) and
``table4_cot`` (per participant: the walker's COT and its re-estimate).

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
            return None, f"no mean cycle: {exc}"
        except RuntimeError as exc:       # CasADi/Ipopt errors other than a failed solve
            return None, f"re-optimisation failed: {exc}"
        tab["wall_s"] = time.perf_counter() - t0
        return tab, None

    return study.cached(f"table4:{e.name}", run)


def tables(study: Study) -> list[Table]:
    from optim.stiffness import CLUTCH_UNITS

    solved = {e.name: solve(study, e) for e in study.entries()}
    units = Table("table4_units", "Table IV per participant and unit (optim.stiffness)", [
        Col("unit", "unit", aggregate=False), Col("stiffness_ratio", "k ratio", ".3f"),
        Col("cot_ratio", "COT ratio", ".3f"), Col("k_given", "k NSGA-II [N/m]", ".4g"),
        Col("k_opt", "k re-opt [N/m]", ".4g"),
        Col("energy_iso_J", "E_iso [J]", ".3f"), Col("energy_opt_J", "E_opt [J]", ".3f"),
        Col("smoothing_change", "smoothing change", ".1e"), Col("iterations", "Ipopt iterations", "d"),
        Col("status", "Ipopt status", aggregate=False), Col("solve_time_s", "solve time [s]", ".3f")],
        aggregate=False)
    cot = Table("table4_cot", "Table IV: total COT, walker and re-estimated", [
        Col("cot_total", "walker COT [J/(N m)]", ".4f"), Col("cot_reestimated", "re-estimated COT [J/(N m)]", ".4f"),
        Col("strides", "strides", "d", aggregate=False), Col("stride_time", "stride time [s]", ".3f"),
        Col("solve_s", "wall time [s]", ".2f")])
    per_unit: dict[str, dict[str, list]] = {u: {"stiffness_ratio": [], "cot_ratio": []} for u in CLUTCH_UNITS}
    for name, (tab, why) in solved.items():
        if tab is None:
            units.add(name, {}, why)
            cot.add(name, {}, why)
            continue
        for r in tab["rows"]:
            row = r.row()
            units.add(name, {k: row.get(k) for k in (c.key for c in units.columns)},
                      None if r.success else f"solve failed: {r.status}")
            for k in ("stiffness_ratio", "cot_ratio"):
                per_unit[r.unit][k].append(row.get(k) if r.success else None)
        note = None if tab["cot_reestimated"] is not None else "re-estimate n/a: a unit's solve failed or no COT"
        cot.add(name, {"cot_total": tab["cot_total"], "cot_reestimated": tab["cot_reestimated"],
                       "strides": tab["strides"], "stride_time": tab["stride_time"], "solve_s": tab.get("wall_s")},
                note)
    cot.reference = {"paper (model)": {
        "cot_total": "the optimum's (Fig. 3a; value not recovered)",
        "cot_reestimated": "'no significant energetic difference' (value not recovered)"}}
    walking = sum(e.walks for e in study.entries())
    head = (f"{walking} of {len(study.participants)} participants' optima walk the {study.duration:g} s "
            "re-simulation; the others are n/a.")
    cot.notes = [head, "Re-estimate: the walker's COT with each unit's isometric energy replaced by its re-optimised "
                       "one, on both legs (optim.stiffness.stiffness_table)."]
    units.notes = [head]
    lo_k, hi_k = reference.PAPER_TABLE4["stiffness_ratio"]
    lo_c, hi_c = reference.PAPER_TABLE4["cot_ratio"]
    summary = Table("table4_stiffness", TITLE, [
        Col("stiffness_ratio", "stiffness ratio (re-opt / NSGA-II)"), Col("cot_ratio", "COT-contribution ratio"),
        Col("paper_stiffness", "paper: stiffness ratio"), Col("paper_cot", "paper: COT ratio")],
        label_header="unit", aggregate=False)
    for u in CLUTCH_UNITS:
        cells = {}
        for k in ("stiffness_ratio", "cot_ratio"):
            vals = per_unit[u][k]
            m, s, n = mean_sd(vals)
            cells[k] = fmt_mean_sd(m, s, n, ".3f")
        cells.update(paper_stiffness=f"{lo_k:g}-{hi_k:g} over the six units", paper_cot=f"{lo_c:g}-{hi_c:g}")
        failed = sum(v is None for v in per_unit[u]["stiffness_ratio"])
        summary.add(u, cells, f"{failed} solve(s) failed (table4_units)" if failed else None)
    summary.notes = [head, "Per unit: mean ± SD over participants of the re-optimised over the NSGA-II stiffness, and "
                           "of the re-optimised over the isometric metabolic energy (= ratio of the unit's COT "
                           "contributions); right leg's mean gait cycle; direct collocation with Ipopt "
                           "(optim.stiffness; smoothing of f_V and phi at v = 0 changes the energy by < 1 %).",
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
