"""Fit a walker to any body, in one command:

    python -m optim.fit --participant my.toml --out DIR            # a participant TOML
    python -m optim.fit --participant WBDS01 --out DIR             # or a shipped name
    python -m optim.fit --scenario fit.toml --out DIR              # stages of your own (optim/scenario.py)
    python -m optim.fit --participant WBDS01 --out DIR --scheduler tcp://HOST:PORT   # on a Dask cluster

then ``python -m neuromech.simulate --participant my.toml --params DIR/optimum.json`` walks it.

The body is checked first: a participant that cannot be loaded (a missing field, a 3-m or 500-kg
person: the limits of :mod:`eom.participant`) is refused by name, exit status 2, before any
search.  The start is the closest shipped walker scaled to the body (:mod:`optim.walkers`); the
stages of the scenario (default :func:`optim.scenario.default_scenario`: CMA-ES on the walk
search's cost until a robust walker is found, then the paper's NSGA-II from it) run in order,
each from the best design of the one before, printing one progress line per generation.

``DIR`` holds ``scenario.json`` (what the fit runs), ``start.json`` (the start and where it
comes from), one folder per stage (its store, ``best.json``, and a ``done`` marker; the NSGA-II
stage also ``results/``, as :func:`optim.results.write_results` writes them), ``optimum.json``
(the walker: every non-body parameter, for ``neuromech.simulate --params``; written as soon as the
first walker is found, then replaced by each stage's best walker -- an NSGA-II stage's only by its
robustness-checked optimum) and ``fit.json`` (the stages' summaries -- evaluations and minutes to
the first walker -- and the final check of ``optimum.json``: 20 s as ``neuromech.simulate`` runs
it, 20 s at dt = 0.25 ms, and 40 s, each completed inside the speed band).  Running the same command
again resumes: finished stages are skipped, an interrupted one continues from its store
(:mod:`optim.search`), so a killed fit loses at most the evaluations in flight.

Exit status: 0 when ``optimum.json`` passes the final check, 1 when no walker was found (or it
fails the check) within the budgets, 2 for a bad participant, scenario or output folder.
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from optim.config import ConfigError, participant_field, scheduler_address
from optim.scenario import Scenario, default_scenario, load_scenario
from optim.search import SearchError, best_row, fmt_time, run_stage

#: the bodies the fit is made and benchmarked for (height m, mass kg); outside them it warns
TESTED_HEIGHT_M, TESTED_MASS_KG = (1.50, 1.95), (45.0, 110.0)


class FitError(ValueError):
    """A fit that cannot start or resume; the message says why."""


def check_body(participant: str | None, params: str | None = None) -> np.ndarray:
    """The full parameter vector of the participant's body (nominal values elsewhere);
    ValueError naming what is wrong with the participant."""
    from optim.problem import base_params, read_param_file

    fixed = read_param_file(params) if params else None
    return base_params(participant, fixed)


def tested_range_warning(participant: str | None) -> str | None:
    """A warning when the participant lies outside the tested heights and masses."""
    from neuromech.inputs import load_body

    body = None if participant is None else load_body(participant)
    if body is None:
        return None
    h, m = body.height_m, body.body_mass_kg
    if TESTED_HEIGHT_M[0] <= h <= TESTED_HEIGHT_M[1] and TESTED_MASS_KG[0] <= m <= TESTED_MASS_KG[1]:
        return None
    return (f"warning: {body.name}: {h:g} m, {m:g} kg lies outside the bodies the fit was tested on "
            f"({TESTED_HEIGHT_M[0]}-{TESTED_HEIGHT_M[1]} m, {TESTED_MASS_KG[0]:g}-{TESTED_MASS_KG[1]:g} kg)")


def _write_json(path: Path, data) -> None:
    path.write_text(json.dumps(data, indent=1, default=str) + "\n")


def _diff(a: dict, b: dict, prefix: str = "") -> list[str]:
    keys = sorted(set(a) | set(b))
    out = []
    for k in keys:
        if isinstance(a.get(k), dict) and isinstance(b.get(k), dict):
            out += _diff(a[k], b[k], f"{prefix}{k}.")
        elif a.get(k) != b.get(k):
            out.append(f"{prefix}{k}")
    return out


def optimum_values(scenario: Scenario, values: dict[str, float]) -> dict[str, float]:
    """Every non-body parameter of the walker with optimisation ``values`` on the scenario's
    body, with the body recorded (``"_participant"``, :mod:`neuromech.paramfile`): what
    ``neuromech.simulate --params`` reads."""
    from eom.params import BODY_PARAM_NAMES
    from neuromech.inputs import load_body
    from neuromech.paramfile import with_body
    from neuromech.params import PARAM_NAMES, with_values

    p = with_values(check_body(scenario.participant, scenario.params), values)
    body = None if scenario.participant is None else load_body(scenario.participant)
    return with_body({n: float(v) for n, v in zip(PARAM_NAMES, p) if n not in BODY_PARAM_NAMES}, body)


def final_check(scenario: Scenario, optimum: dict[str, float], band: tuple[float, float]) -> dict:
    """Re-simulate the walker: 20 s as ``neuromech.simulate`` runs it, 20 s at dt = 0.25 ms, 40 s;
    ``walks`` when each completed at a speed inside ``band``."""
    from neuromech.paramfile import split_meta
    from neuromech.params import with_values
    from optim.evaluate import Trial, run_trial

    p = with_values(check_body(scenario.participant, scenario.params), split_meta(optimum)[0])
    out: dict = {}
    for name, trial in (("20s", Trial()), ("20s_dt_0.25ms", Trial(dt=2.5e-4)), ("40s", Trial(duration=40.0))):
        m = run_trial(p, trial, 20.0).metrics
        out[name] = {"status": m.status, "time_walked": m.time_walked, "speed": m.speed,
                     "cot": m.cot.get("krishnaswamy2011"), "r_mean": m.r_mean}
    out["walks"] = all(c["status"] == "completed" and c["speed"] is not None and band[0] <= c["speed"] <= band[1]
                       for c in out.values() if isinstance(c, dict))
    return out


def fit(scenario: Scenario, out: str | Path, log=None, command: str | None = None) -> dict:
    """Run (or resume) the fit of ``scenario`` into ``out`` (module docstring); returns
    ``fit.json``.  ValueError for a body that cannot be loaded, FitError for a folder holding
    another fit."""
    from optim.problem import ProblemSpec, read_param_file
    from optim.walkers import body_size, start_for

    log = sys.stdout if log is None else log
    p = check_body(scenario.participant, scenario.params)  # before anything is written
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    want = scenario.as_json()
    sfile = out / "scenario.json"
    if sfile.exists():
        diff = _diff(json.loads(sfile.read_text()), json.loads(json.dumps(want)))
        if diff:
            raise FitError(f"{out} holds a fit of another scenario (it differs in {diff}); use another --out")
    else:
        _write_json(sfile, want)
    start_file = out / "start.json"
    if not start_file.exists():
        values, source = start_for(p, scenario.start, scenario.scale_start)
        _write_json(start_file, {"source": source, "values": values})
    start = json.loads(start_file.read_text())
    mass, hip = body_size(p)
    print(f"fit: {scenario.participant or 'nominal'} ({mass:.1f} kg, hip height {hip:.3f} m) from {start['source']}; "
          f"stages {', '.join(f'{s.name} ({s.algorithm})' for s in scenario.stages)}; out {out}", file=log, flush=True)
    fixed = tuple(sorted(read_param_file(scenario.params).items())) if scenario.params else ()
    values, summaries = start["values"], []
    opt_file = out / "optimum.json"
    for stage in scenario.stages:
        body = blended_body(stage.body_blend, scenario.participant) if stage.body_blend else {}
        stage_fixed = tuple(sorted({**dict(fixed), **body}.items()))
        spec = ProblemSpec(participant=scenario.participant, fixed=stage_fixed, cost=stage.cost, design=stage.design)
        summaries.append(_fit_stage(scenario, stage, spec, out, values, log, command))
        values = json.loads((out / stage.name / "best.json").read_text())["values"]
    band = scenario.stages[-1].cost.band
    info = {"participant": scenario.participant, "mass_kg": mass, "hip_height_m": hip, "start": start["source"],
            "command": command, "stages": summaries, "optimum": None, "check": None, "walker": False}
    if opt_file.exists():
        info["optimum"] = str(opt_file)
        info["check"] = final_check(scenario, json.loads(opt_file.read_text()), band)
        info["walker"] = info["check"]["walks"]
    info["first_walker"] = first_walker_of(summaries)
    _write_json(out / "fit.json", info)
    fw = info["first_walker"]
    print(("fit: a walker" if info["walker"] else "fit: no walker passing the final check")
          + ("" if fw is None else f"; the first after {fw['evaluations']} evaluations, {fmt_time(fw['elapsed_s'])}")
          + (f"; {opt_file}" if info["optimum"] else ""), file=log, flush=True)
    return info


def blended_body(blend: tuple[str, float], participant: str | None) -> dict[str, float]:
    """The body parameters ``(1 - alpha) from + alpha participant`` of ``blend = (from, alpha)``
    (``from``: a shipped name or "nominal"), as ``{name: value}`` overriding the participant's: a
    body continuation's stage (``continuation = {param = "body", ...}``, :mod:`optim.scenario`)."""
    from eom.params import BODY_PARAMS
    from optim.problem import base_params

    src, alpha = blend
    a, b = base_params(src), base_params(participant)
    return {s.name: float((1.0 - alpha) * a[i] + alpha * b[i]) for i, s in enumerate(BODY_PARAMS)}


def _fit_stage(scenario: Scenario, stage, spec, out: Path, start: dict[str, float], log, command: str | None) -> dict:
    """Run (resume, or skip when done) one stage of a fit from ``start``; its summary.  Writes the
    stage's ``best.json``, ``summary.json`` and ``done``, and ``optimum.json`` at the first walker
    and from the stage's best walker -- not for a stage on a blended body (``body_blend``), whose
    walkers walk another body than the participant's."""
    folder, opt_file = out / stage.name, out / "optimum.json"
    own_body = stage.body_blend is None
    if (folder / "done").exists():
        summary = json.loads((folder / "summary.json").read_text())
        print(f"== {stage.name}: done before ({summary['stop']})", file=log, flush=True)
        return summary
    resume = (folder / "store.sqlite").exists()
    print(f"== {stage.name}: {stage.algorithm}, {stage.pop_size} per generation" + (", resumed" if resume else ""),
          file=log, flush=True)

    def first_walker(walker: dict[str, float]) -> None:  # a walker on disk as soon as there is one
        if own_body and not opt_file.exists():
            _write_json(opt_file, optimum_values(scenario, walker))

    try:
        s = run_stage(stage, spec, folder, scenario.backends, starts=[start], resume=resume, out=log,
                      command=command, on_walker=first_walker)
    except SearchError as exc:
        raise FitError(str(exc)) from None
    summary = s.as_json()
    best = _stage_best(stage, folder)
    _write_json(folder / "best.json", best)
    _write_json(folder / "summary.json", summary)
    if best["walker"] and own_body:
        _write_json(opt_file, optimum_values(scenario, best["values"]))
    (folder / "done").write_text(stage.name + "\n")
    return summary


def first_walker_of(summaries: list[dict]) -> dict | None:
    """The fit's first walker: its stage, and the evaluations and elapsed time (s) of the fit until
    the generation that found it ended."""
    evals, wall = 0, 0.0
    for s in summaries:
        fw = s.get("first_walker")
        if fw:
            return {"stage": s["name"], "evaluations": evals + fw["evaluations"],
                    "elapsed_s": wall + (fw["elapsed_s"] or 0.0)}
        evals, wall = evals + s["evaluations"], wall + s["wall_s"]
    return None


def _stage_best(stage, folder: Path) -> dict:
    """The stage's best design: the paper's optimum of an NSGA-II stage
    (:func:`optim.results.write_results`; a walker only when it keeps walking in the band at half
    the step and for twice the duration) when it has one, else the walker with the lowest first
    objective (any design when there is no walker)."""
    from optim.store import Store, row_is_feasible_walker

    if stage.algorithm == "nsga2":
        from optim.results import robust, write_results
        from optim.space import design_scaling

        info = write_results(folder, folder / "results")
        failed = {k: c.get("cause") for k, c in (info.get("robustness") or {}).items() if c.get("status") == "error"}
        if failed:  # the check could not run (not: the optimum fell); the stage is not done until it has
            raise FitError(f"{folder}: the optimum's re-simulation could not run ({failed}); the stage's evaluations "
                           "are kept: run the same command again to redo the check")
        if info.get("optimum"):
            opt = json.loads((folder / "results" / "optimum.json").read_text())
            checked = robust(info["robustness"], stage.cost.band, stage.cost.mechanism_max)
            # every design parameter: the 28 and the stage's added ones (hip_S0, swing_hf_GL, ...)
            return {"values": {n: opt[n] for n in design_scaling(stage.design).names}, "walker": checked,
                    "source": "results/optimum.json", "row": info["optimum"]}
    store = Store(folder)
    try:
        row = best_row(store)
        return {"values": json.loads(row["params"]), "walker": row_is_feasible_walker(row),
                "source": f"generation {row['generation']}, index {row['idx']}",
                "row": {"f1": row["f1"], "status": row["status"], "speed": row["speed"]}}
    finally:
        store.close()


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring): every argument and file checked before any
    search (exit 2 and one line naming it otherwise)."""
    from neuromech.cli import Parser, UsageError, input_file, integer, output_folder, run
    from optim.store import StoreError

    ap = Parser(prog="python -m optim.fit", description=__doc__)
    ap.add_argument("--participant", help="a participant TOML ([participant] table), a shipped name (WBDS01, p01) "
                    "or 'nominal'; with --scenario it replaces the scenario's")
    ap.add_argument("--scenario", help="a scenario TOML (optim/scenario.py); default: optim.scenario.default_scenario")
    ap.add_argument("--out", required=True, help="the fit's folder (run the same command again to resume)")
    ap.add_argument("--workers", default=None, help="evaluation processes, 1-1024 (default: all cores)")
    ap.add_argument("--backend", choices=("serial", "processes"), default=None,
                    help="where evaluations run: serial or processes (default: the scenario's, processes)")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="evaluate on the Dask scheduler at ADDRESS (tcp://host:port, as 'dask scheduler' prints it): "
                    "backend 'dask', overriding the scenario's backend")

    def body() -> int:
        args = ap.parse_args(argv)
        workers = None if args.workers is None else integer("--workers", args.workers, 1, 1024)
        output_folder("--out", args.out)
        if args.scenario is not None:
            input_file("--scenario", args.scenario, "scenario TOML file")
        command = "python -m optim.fit " + " ".join(argv if argv is not None else sys.argv[1:])
        if args.scheduler is not None and (args.backend is not None or args.workers is not None):
            raise UsageError("--scheduler: the workers are the Dask scheduler's; give no --backend or --workers")
        try:
            scheduler = None if args.scheduler is None else scheduler_address(args.scheduler, "--scheduler")
            participant = None if args.participant is None else participant_field(args.participant, Path.cwd())
            if args.scenario:
                scenario = load_scenario(args.scenario, participant=participant, override=args.participant is not None)
            elif args.participant is None:
                raise ConfigError("--participant or --scenario: one is needed")
            else:
                scenario = default_scenario(participant)
            if workers is not None or args.backend is not None:
                b = scenario.backends
                scenario = replace(scenario, backends=replace(b, backend=args.backend or b.backend,
                                                              workers=workers or b.workers))
            if scheduler is not None:
                scenario = replace(scenario, backends=replace(scenario.backends, backend="dask", scheduler=scheduler))
            try:
                check_body(scenario.participant, scenario.params)
            except ValueError as exc:
                raise ConfigError(f"participant {scenario.participant}: {exc}") from None
        except ConfigError as exc:
            raise UsageError(str(exc)) from None
        if scenario.backends.backend == "dask":  # a scheduler must answer before the fit's folder is touched
            from optim.backends import require_scheduler

            require_scheduler(scenario.backends.scheduler, "--scheduler" if scheduler else "--scenario")
        warning = tested_range_warning(scenario.participant)
        if warning:
            print(warning, file=sys.stderr)
        try:
            info = fit(scenario, args.out, command=command)
        except (ConfigError, FitError, StoreError) as exc:
            raise UsageError(str(exc)) from None
        except KeyboardInterrupt:
            print("interrupted: run the same command again to resume", file=sys.stderr)
            return 130
        return 0 if info["walker"] else 1

    return run(ap.prog, body)


if __name__ == "__main__":
    sys.exit(main())
