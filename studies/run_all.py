"""Every table and figure of the study from the committed results, in one command.

    python -m studies.run_all --results results --out OUT [--duration 20] [--participants WBDS01,...]
        [--perturbations [quick]]

Reads ``<results>/<participant>/{optimum.json, front.csv, archive.csv, run.json}`` of each
participant (default: the nine WBDS participants), re-simulates each optimum once for
``--duration`` s (shared by every item), and writes into ``OUT``:

=====================  ====================================================================
``status``             each participant's results and re-simulation (``status.{md,json}``)
``table1``             participants, optimised parameters, optimisation runs
``table2``             speed, step length, stride time, COT vs human
``table3``             energy transfer, recovery, fibre and elastic works
``table4``             stiffness re-optimisation (Ipopt), per unit and participant
``efficiency``         eqs. (19)-(21)
``cot_models``         COT under the three metabolic models
``human_targets``      issue 15's human targets (COT, GRF, trunk, hip, ankle vs hip work, tendons)
``soleus``             soleus feedback contributions
``correlations``       R of angles, torques, GRF
``fig3`` ... ``fig6``  PNG figures (fig4-6 for the representative and every walking participant)
``perturbations``      only with ``--perturbations``: survival of pushes, steps, slopes, noise
                       (:mod:`studies.perturbations`, the issue's grid, ~2 min for nine
                       walkers; ``--perturbations quick``: one condition of each kind)
=====================  ====================================================================

and ``README.md``, an index of every file with the headline numbers.  One progress line per
item.  A participant whose results are missing or whose optimum does not walk is reported
(progress line, ``status.md``, the tables' notes) and shown as n/a, never filled from anything
else.  Exit status: 0 when every item was written (``--strict``: and every participant walks),
1 otherwise, 2 on bad arguments.
"""

from __future__ import annotations

import importlib
import json
import sys
import time
import traceback
from pathlib import Path

from studies.common import Col, Study, Table, parse, parser, study_from_args

ITEMS = ("table1", "table2", "table3", "table4", "efficiency", "cot_models", "human_targets", "soleus",
         "correlations", "fig3", "fig4", "fig5", "fig6")
#: items run only when asked for (``--perturbations``, or by name in ``--only``): they take minutes
OPTIONAL_ITEMS = ("perturbations",)


def status_table(study: Study) -> Table:
    cols = [Col("state", "state", aggregate=False), Col("time_walked", "time walked [s]", ".3g"),
            Col("speed", "speed [m/s]", ".3f"), Col("strides", "right-leg strides analysed", "d"),
            Col("files", "result files present", aggregate=False), Col("sim_wall_s", "simulation wall time [s]", ".2f")]
    t = Table("status", f"Participants: committed results and their {study.duration:g} s re-simulation", cols,
              aggregate=False)
    from optim.objectives import SPEED_BAND
    from studies.common import RESULT_FILES

    for e in study.entries():
        s = e.summary or {}
        present = [f for f in RESULT_FILES if (e.folder / f).is_file()]
        v = s.get("speed_m_s")
        band = ([f"speed {v:.3f} m/s outside the optimiser's band {SPEED_BAND[0]:g}-{SPEED_BAND[1]:g} m/s"]
                if e.walks and v is not None and not SPEED_BAND[0] <= v <= SPEED_BAND[1] else [])
        t.add(e.name, {"state": e.state.replace("_", " "), "time_walked": s.get("time_walked_s"),
                       "speed": s.get("speed_m_s") if e.walks else None,
                       "strides": s.get("strides_analysed") if e.walks else None,
                       "files": ", ".join(present) or "none",
                       "sim_wall_s": e.sim_wall_s if e.res is not None else None},
              "; ".join([x for x in [e.reason, *band, *e.file_notes.values()] if x]) or None)
    t.notes = [f"results folder: {study.results}", f"duration: {study.duration:g} s"]
    return t


def headline(out: Path) -> list[str]:
    """Mean ± SD lines of the main quantities, read back from the written JSON tables."""
    picks = [("table2_gait", ("speed", "step_length", "stride_time", "cot")),
             ("cot_models", ("umberger2003", "bhargava2004")),
             ("human_targets", ("met",)),
             ("correlations", ("r_mean", "torque_ankle", "grf_y")),
             ("table3_energetics", ("ankle_knee_J", "knee_hip_J", "recovery_elastic")),
             ("efficiency", ("eta19", "eta20", "eta21")), ("soleus", ("force", "peak_force")),
             ("table4_cot", ("cot_total", "cot_reestimated"))]
    lines = []
    for name, keys in picks:
        f = out / f"{name}.json"
        if not f.is_file():
            continue
        doc = json.loads(f.read_text())
        head = {c["key"]: c["header"] for c in doc["columns"]}
        for k in keys:
            st = doc["mean_sd"].get(k)
            if st is None:
                continue
            if st["mean"] is None:
                lines.append(f"- {name}: {head[k]}: n/a (no participant)")
            else:
                lines.append(f"- {name}: {head[k]}: {mean_sd_text(st['mean'], st['sd'])} (n = {st['n']})")
    return lines


def mean_sd_text(mean: float, sd: float | None) -> str:
    """``"1.34 ± 0.02"``: the mean to 3 significant figures and the SD to the same decimal
    places (at least one significant figure of the SD), so both read at one precision."""
    import math

    mean_text = f"{mean:.3g}"
    if sd is None:
        return f"{mean_text} ± n/a"
    if "e" in mean_text or not math.isfinite(mean) or not math.isfinite(sd):
        return f"{mean_text} ± {sd:.1g}"
    decimals = len(mean_text.split(".")[1]) if "." in mean_text else 0
    if sd != 0:
        decimals = max(decimals, -math.floor(math.log10(abs(sd))))
    mean_text = f"{mean:.{decimals}f}"
    return f"{mean_text} ± {sd:.{decimals}f}"


def write_index(out: Path, study: Study, written: dict[str, list[Path]], failed: dict[str, str]) -> Path:
    lines = ["# Study tables and figures (Endo & Herr 2014 reproduction)", "",
             f"Generated by `python -m studies.run_all --results {study.results} --out {out} --duration "
             f"{study.duration:g}` from the committed results only.", "", "## Participants", ""]
    lines += [f"- {e.name}: {e.status_line()}" for e in study.entries()]
    lines += ["", "## Headline numbers (mean ± SD over the participants whose optimum walks)", ""]
    lines += headline(out) or ["- none"]
    lines += ["", "## Files", ""]
    for item, paths in written.items():
        lines.append(f"- {item}: " + ", ".join(f"[{p.name}]({p.name})" for p in paths))
    for item, err in failed.items():
        lines.append(f"- {item}: FAILED ({err})")
    path = out / "README.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def main(argv=None) -> int:
    ap = parser("python -m studies.run_all", "Every table and figure of the study from the committed results.")
    ap.add_argument("--only", default=None, help=f"comma-separated items (default all: {','.join(ITEMS)})")
    ap.add_argument("--strict", action="store_true", help="exit status 1 unless every participant walks")
    ap.add_argument("--perturbations", nargs="?", const="full", default=None, choices=("full", "quick"),
                    help="also run the perturbation study (studies.perturbations; off by default, it takes ~2 min "
                         "for nine walkers): 'full' (the default when given) the issue's grid, 'quick' one condition "
                         "of each kind")
    args = parse(ap, argv)
    if isinstance(args, int):
        return args
    items = ITEMS if args.only is None else tuple(s.strip() for s in args.only.split(",") if s.strip())
    if args.perturbations and "perturbations" not in items:
        items = (*items, "perturbations")
    bad = [i for i in items if i not in ITEMS + OPTIONAL_ITEMS]
    if bad or not items:
        print(f"{ap.prog}: error: --only: unknown item(s) {bad}; allowed: {', '.join(ITEMS + OPTIONAL_ITEMS)}",
              file=sys.stderr)
        return 2
    try:
        study = study_from_args(args, log=print)
    except ValueError as exc:
        print(f"{ap.prog}: error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    n = len(items) + 1
    print(f"[ 0/{n}] re-simulating {len(study.participants)} optima from {study.results} ({study.duration:g} s each)")
    t0 = time.perf_counter()
    study.entries()
    walking = len(study.walkers())
    written: dict[str, list[Path]] = {"status": status_table(study).write(out)}
    print(f"[ 1/{n}] status        {time.perf_counter() - t0:6.1f} s  {walking} of {len(study.participants)} walk; "
          f"wrote status.{{csv,md,json}}")
    failed: dict[str, str] = {}
    for k, item in enumerate(items, start=2):
        t0 = time.perf_counter()
        try:
            mod = importlib.import_module(f"studies.{item}")
            if item == "perturbations":
                paths = mod.build(study, out, mod.QUICK if args.perturbations == "quick" else mod.Grid())
            else:
                paths = mod.build(study, out)
        except Exception as exc:  # noqa: BLE001 -- one broken item must not stop the others
            failed[item] = f"{type(exc).__name__}: {exc}"
            print(f"[{k:2d}/{n}] {item:13s} {time.perf_counter() - t0:6.1f} s  FAILED: {failed[item]}")
            traceback.print_exc(file=sys.stderr)
            continue
        written[item] = paths
        names = ", ".join(p.name for p in paths[:6]) + (f", ... ({len(paths)} files)" if len(paths) > 6 else "")
        print(f"[{k:2d}/{n}] {item:13s} {time.perf_counter() - t0:6.1f} s  wrote {names}")
    index = write_index(out, study, written, failed)
    not_walking = [e for e in study.entries() if not e.walks]
    print(f"done in {time.perf_counter() - t_start:.1f} s: {sum(len(p) for p in written.values())} files in {out} "
          f"(index {index.name}); {walking} of {len(study.participants)} participants walk"
          + ("" if not not_walking else "; not walking or missing: " + ", ".join(e.name for e in not_walking)))
    for e in not_walking:
        print(f"  {e.name}: {e.state.replace('_', ' ')}: {e.reason}")
    if failed or (args.strict and not_walking):
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
