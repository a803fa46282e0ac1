"""Results of a run: the paper's optimum, the Pareto front, the archive for Fig. 3, run facts.

:func:`pick_optimum` applies Endo & Herr's rule (Section III-A): among the walkers in the speed
band (completed, 1.2-1.35 m/s), those whose net COT (Krishnaswamy et al. 2011, eq. 13) lies
within one SD of the human net COT near 1.25 m/s; of those, the one with the highest mean R.

The human value: the paper takes it from Herr & Grabowski (2012) [9] ("total 0.35 J/Nm minus
basal"), but the number and its SD were lost from our copy of the paper and were not found in
the source (Herr HM, Grabowski AM (2012) Bionic ankle-foot prosthesis normalizes walking gait for
persons with leg amputation, Proc R Soc B 279:457-464: only its first page was available to us,
without the non-amputee net COT at 1.25 m/s).  :data:`HUMAN_NET_COT` therefore uses the commonly
quoted human net COT at about 1.25-1.3 m/s, 0.20-0.24 J/(N m) (recalled, not verified against a
source): mean 0.22 J/(N m), SD 0.02 J/(N m) (half that range) -- an assumption, recorded
in every ``run.json``; pass ``human=(mean, sd, source)`` to use another value.

:func:`write_results` writes into a results folder (e.g. ``results/WBDS01/``):

* ``optimum.json``: ``{name: value}`` of every non-body parameter of the optimum, accepted as it
  is by ``python -m neuromech.simulate --participant P --params optimum.json``;
* ``front.csv``: the Pareto front (non-dominated band walkers of the whole archive: f1 = COT,
  f2 = 1 - mean R) with their 28 parameter values;
* ``archive.csv``: every band walker (generation, COT under the three models, R per joint,
  mean R, speed, and the mechanism measure m with its two parts, :func:`optim.evaluate.mechanism_measure`;
  empty for rows stored before m was recorded), enough to redraw Fig. 3;
* ``run.json``: commands, seed, generations, evaluations, wall time, stop reason, the human COT
  used, the optimum and how it was chosen, and its re-simulation at half the step and for twice
  the duration (:func:`robustness`).

"Band walker" means a feasible evaluation (completed, constraint ``g <= 0``): with the run's
optional ``mechanism_max`` (:mod:`optim.problem`) a walker in the speed band whose mechanism
measure exceeds the limit is not one, so it is neither in the archive and front nor a candidate
for the optimum; and the optimum's re-simulations must then keep m within the limit too
(:func:`robust`).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from optim.store import CONSTRAINTS_MET, Store

HUMAN_NET_COT: tuple[float, float, str] = (
    0.22, 0.02,
    "assumed: commonly quoted human net COT 0.20-0.24 J/(N m) near 1.25-1.3 m/s (recalled, not verified "
    "against a source); mean = mid-range, SD = half the range. The paper's value "
    "(Herr & Grabowski 2012, its ref. [9]) was not found")

#: the files of a results folder (written together, atomically, by :func:`write_results`)
RESULT_FILES = ("optimum.json", "front.csv", "archive.csv", "run.json")
ARCHIVE_COLUMNS = ("generation", "idx", "speed", "cot_krishnaswamy2011", "cot_umberger2003", "cot_bhargava2004",
                   "r_ankle", "r_knee", "r_hip", "r_mean", "f1", "f2", "steps", "distance", "mechanism",
                   "mechanism_penalty", "shape_penalty")


def band_walkers(store: Store) -> list:
    """Rows of every completed walk inside the speed band (constraint satisfied: with the run's
    ``mechanism_max``, also within the mechanism limit) that meets every other constraint of its
    run too (a fit stage's ``tendon``, ...): the ``g`` column holds the first constraint only, the
    row's ``objectives`` all of them."""
    return store.evaluations(f"status = 'completed' AND g <= 0 AND {CONSTRAINTS_MET}")


def pareto_rows(rows) -> list:
    """The non-dominated rows on (f1, f2)."""
    if not rows:
        return []
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    F = np.array([[r["f1"], r["f2"]] for r in rows])
    nd = NonDominatedSorting().do(F, only_non_dominated_front=True)
    return sorted((rows[k] for k in nd), key=lambda r: (r["f1"], r["f2"]))


def pick_optimum(rows, human: tuple[float, float, str] = HUMAN_NET_COT) -> tuple[object | None, str]:
    """``(row, rule)``: the paper's optimum among band-walker ``rows`` (see module docstring).

    If no band walker's COT is within one SD, the same rule is applied one SD around the COT
    nearest the human value (the best the search found): the highest mean R among band walkers
    whose COT lies within ``sd`` of it; ``rule`` says so.  ``(None, reason)`` without band
    walkers."""
    ranked = ranked_candidates(rows, human)
    if not ranked:
        return None, "no walker in the speed band with a COT and R"
    best = ranked[0]
    if abs(best["cot_krishnaswamy2011"] - human[0]) <= human[1]:
        return best, "paper"
    near = _nearest_cot(rows, human)
    return best, (f"fallback: no band walker within {human[0]:g} +- {human[1]:g} J/(N m); the paper's rule "
                  f"applied within {human[1]:g} of the nearest COT found ({near:.3f})")


def _nearest_cot(rows, human) -> float:
    cots = [r["cot_krishnaswamy2011"] for r in rows if r["cot_krishnaswamy2011"] is not None]
    return min(cots, key=lambda c: abs(c - human[0]))


def ranked_candidates(rows, human: tuple[float, float, str] = HUMAN_NET_COT) -> list:
    """Band walkers in the order :func:`pick_optimum` prefers them: those whose COT lies within
    one SD of the target by mean R (highest first), then the others by distance of their COT
    from that window (ties: highest mean R).  The target is the human COT if any walker is
    within one SD of it, else the COT nearest to it that the search found."""
    mean, sd = human[0], human[1]
    rows = [r for r in rows if r["cot_krishnaswamy2011"] is not None and r["r_mean"] is not None]
    if not rows:
        return []
    if not any(abs(r["cot_krishnaswamy2011"] - mean) <= sd for r in rows):
        mean = _nearest_cot(rows, human)
    inside = sorted((r for r in rows if abs(r["cot_krishnaswamy2011"] - mean) <= sd),
                    key=lambda r: (-r["r_mean"], r["generation"], r["idx"]))
    outside = sorted((r for r in rows if abs(r["cot_krishnaswamy2011"] - mean) > sd),
                     key=lambda r: (abs(r["cot_krishnaswamy2011"] - mean) - sd, -r["r_mean"]))
    return inside + outside


def robust(check: dict, band: tuple[float, float], mechanism_max: float | None = None) -> bool:
    """A :func:`robustness` record that walked the whole time at half the step and for twice
    the duration, at a speed inside ``band`` widened by 0.05 m/s (and, with ``mechanism_max``,
    with a mechanism measure within it)."""
    return all(c["status"] == "completed" and c["speed"] is not None
               and band[0] - 0.05 <= c["speed"] <= band[1] + 0.05
               and (mechanism_max is None or (c.get("mechanism") is not None and c["mechanism"] <= mechanism_max))
               for c in check.values())


def stored_spec(store: Store):
    """The :class:`optim.problem.ProblemSpec` of the run in ``store`` (also of a store written
    before costs were recorded: the paper's problem of its flat settings)."""
    from optim.cost import Cost, paper_cost
    from optim.problem import ProblemSpec

    s = store.get("spec")
    fixed = tuple((k, v) for k, v in s["fixed"])
    if "cost" in s:
        cost = Cost.from_json(s["cost"])
    else:
        cost = paper_cost(duration=s["duration"], dt=s["dt"], band=tuple(s["band"]),
                          mechanism_max=s.get("mechanism_max"), shape_weight=s.get("shape_weight", 0.0))
    return ProblemSpec(participant=s["participant"], fixed=fixed, cost=cost)


def _stage_config(store: Store) -> dict | None:
    """The configuration of a fit stage's run (``python -m optim.fit``, whose store holds a
    ``spec`` and no flat ``config``): the stage's algorithm settings and the cost's settings that
    decide what was feasible (mechanism limit, shape weight, band, duration, the trials' steps),
    in the keys of ``optim.nsga``'s configuration; None for a store without a spec."""
    s = store.get("spec")
    if not s or "cost" not in s:
        return None
    cost, stage = s["cost"], s.get("stage") or {}
    return {"participant": s.get("participant"), **stage, "duration": cost["duration"],
            "dt": [t["dt"] for t in cost["trials"]], "band": cost["band"],
            "mechanism_max": cost.get("mechanism_max"), "shape_weight": cost.get("shape_weight", 0.0),
            "design": s.get("design"), "budget": store.get("budget")}


def _seed(store: Store):
    s = store.get("spec", {})
    return (s.get("stage") or {}).get("seed", s.get("seed"))


def optimum_params(store: Store, row) -> dict[str, float]:
    """``{name: value}`` of every non-body parameter of the evaluated ``row``: the run's base
    values with the row's stored parameter values (decoded once, by its evaluation)."""
    from eom.params import BODY_PARAM_NAMES
    from neuromech.params import PARAM_NAMES, with_values
    from optim.problem import base_params

    spec = stored_spec(store)
    p = with_values(base_params(spec.participant, dict(spec.fixed)), json.loads(row["params"]))
    return {n: float(v) for n, v in zip(PARAM_NAMES, p) if n not in BODY_PARAM_NAMES}


def robustness(store: Store, row, duration: float = 20.0) -> dict:
    """Re-simulate the evaluated ``row``: at half the step of the run's first trial (and the same
    5-ms records) for ``duration``, and at its step for twice ``duration``.  A gait that exists
    only at one step or only for ``duration`` is a numerical accident (issue 8)."""
    from neuromech.params import PARAM_INDEX
    from optim.evaluate import Trial, run_trial
    from optim.problem import base_params

    spec = stored_spec(store)
    p = base_params(spec.participant, dict(spec.fixed))
    for k, v in json.loads(row["params"]).items():
        p[PARAM_INDEX[k]] = v
    dt = spec.cost.trials[0].dt
    out = {}
    for name, trial in (("half_step", Trial(dt=dt / 2, duration=duration)),
                        ("double_duration", Trial(dt=dt, duration=2 * duration))):
        kw = {} if spec.cost.reference is None else {"reference": spec.cost.reference}
        m = run_trial(p, trial, duration, spec.cost.shape_weight, **kw).metrics
        out[name] = {"dt": trial.dt, "duration": trial.duration, "status": m.status, "cause": m.cause,
                     "time_walked": m.time_walked, "speed": m.speed, "cot_krishnaswamy2011": m.cot["krishnaswamy2011"],
                     "r_mean": m.r_mean, "mechanism": m.mechanism}
    return out


def _write_csv(path: Path, header, rows) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow(["" if v is None else (f"{v:.10g}" if isinstance(v, float) else v) for v in r])


def write_results(run_dir: str | Path, results_dir: str | Path, command: str | None = None,
                  human: tuple[float, float, str] = HUMAN_NET_COT, check: bool = True,
                  max_checks: int = 30) -> dict:
    """Write optimum.json, front.csv, archive.csv and run.json (see module docstring); return run.json.

    ``check``: re-simulate candidates at half the step and for twice the duration
    (:func:`robustness`, recorded in run.json; the half step compiles a walker once) and publish
    as the optimum the first of :func:`ranked_candidates` (at most ``max_checks`` tried) that
    keeps walking in the band in both (:func:`robust`; within the run's ``mechanism_max`` too):
    a gait that exists only at one step or only for 20 s is a numerical accident.  If none
    does, the paper's pick is kept and run.json says so."""
    from neuromech.atomic import atomic_folder

    store = Store(run_dir)
    try:
        with atomic_folder(results_dir, RESULT_FILES) as tmp:
            return _write_into(store, tmp, command, human, check, max_checks)
    finally:
        store.close()


def _write_into(store: Store, results_dir: Path, command: str | None, human: tuple[float, float, str],
                check: bool, max_checks: int) -> dict:
    """The files of :func:`write_results`, written into the (temporary) folder ``results_dir``."""
    rows = band_walkers(store)
    _write_csv(results_dir / "archive.csv", ARCHIVE_COLUMNS, ([r[c] for c in ARCHIVE_COLUMNS] for r in rows))
    front = pareto_rows(rows)
    names = list(json.loads(front[0]["params"])) if front else []
    _write_csv(results_dir / "front.csv", (*ARCHIVE_COLUMNS, *names),
               ([r[c] for c in ARCHIVE_COLUMNS] + list(json.loads(r["params"]).values()) for r in front))
    best, rule = pick_optimum(rows, human)
    gens = store.generations()
    sessions = int(store.get("sessions", 0))
    info = {
        "commands": _commands(store, sessions, command),
        "seed": _seed(store),
        "participant": store.get("spec", {}).get("participant"),
        "config": store.get("config") or _stage_config(store),
        "generations": gens[-1]["generation"] if gens else 0,
        "evaluations": store.count(),
        "wall_time_s": gens[-1]["elapsed_s"] if gens else 0.0,
        "stop": (store.get("summary") or {}).get("stop"),
        "band_walkers": len(rows),
        "front_size": len(front),
        "human_net_cot": {"mean": human[0], "sd": human[1], "source": human[2]},
        "optimum_rule": rule,
        "optimum": None,
    }
    opt_file = results_dir / "optimum.json"
    if best is not None:
        rob = None
        if check:
            cost = stored_spec(store).cost
            band, duration, mech_max = cost.band, cost.duration, cost.mechanism_max
            rejected = []
            for cand in ranked_candidates(rows, human)[:max_checks]:
                c = robustness(store, cand, duration)
                if robust(c, band, mech_max):
                    best, rob = cand, c
                    break
                rejected.append({"generation": cand["generation"], "idx": cand["idx"],
                                 "half_step": c["half_step"]["status"],
                                 "double_duration": c["double_duration"]["status"]})
            if rob is None:
                rob = robustness(store, best, duration)
                info["optimum_rule"] = rule + f"; none of {len(rejected)} ranked candidates kept walking " \
                    "at half the step and for twice the duration: the paper's pick is kept"
            else:
                info["optimum_rule"] = rule + (f"; the first of the ranked candidates that keeps walking at half "
                                               f"the step and for twice the duration ({len(rejected)} rejected)")
            info["robustness_rejected"] = rejected
        params = optimum_params(store, best)
        opt_file.write_text(json.dumps(_with_body(params, stored_spec(store).participant), indent=1) + "\n")
        info["optimum"] = {c: best[c] for c in (*ARCHIVE_COLUMNS, "status", "time_walked")}
        if rob is not None:
            info["robustness"] = rob
    (results_dir / "run.json").write_text(json.dumps(info, indent=1, default=_default) + "\n")
    return info


def _with_body(params: dict[str, float], participant: str | None) -> dict:
    """``params`` with the body they were fitted for recorded (:mod:`neuromech.paramfile`)."""
    from neuromech.inputs import load_body
    from neuromech.paramfile import with_body

    return with_body(params, None if participant is None else load_body(participant))


def _commands(store: Store, sessions: int, command: str | None) -> list[str]:
    cmds = [store.get(f"command_{k}") for k in range(1, sessions + 1)]
    return cmds + ([command] if command and command not in cmds else [])


def _default(o):
    if isinstance(o, np.floating | np.integer):
        return o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return str(o)
