"""Is a parameter on its bound because the bound binds?  A cost along each bound parameter, and
how many random perturbations of a set fall: diagnostics of a search's result.

The paper's rule (Section II-E) is to widen a bound the optimisation reached and to rerun.  A
parameter can also sit on a bound because the cost does not depend on it there (a clutch whose
tendon is so compliant that it carries no force is off, whatever its exact stiffness).  This
tells the two apart.  For every optimisation parameter of a set within ``--near`` of a bound, in
the unit coordinates of the design space (:mod:`optim.space`: [0, 1] per bound, log-scaled for
stiffnesses), it evaluates a cost (:mod:`optim.cost`) with only that parameter moved inward by
each of ``--steps``, and reports

* ``binds``: moving inward costs more than ``--tol``: the optimum is at or past the bound;
* ``flat``: the cost changes by at most ``--tol``: the bound does not matter there;
* ``interior``: moving inward costs less (the set is not a local optimum along it).

``--random N --sigma SD`` also runs the first trial of N copies with every unit coordinate
perturbed by a normal draw of SD (:func:`optim.space.perturbations`) and reports how many fall
(:func:`perturbation_falls`): how wide the set's basin is.

``--names`` probes the named parameters on both sides instead (for a set found before a bound
was widened: does the cost fall past the old bound?), each side reported as ``rises``, ``flat``
or ``falls``.

The cost: the first objective of a stage of a scenario (``--scenario FILE --stage NAME``), or the
walk search's cost (:func:`optim.cost.walk_search_cost`) from the options below::

    python -m optim.bound_check --values results/p01/walker.json --body p01 --duration 20 \\
        --robust-dt 1e-4 --robust-speeds 1.25,1.3,1.4 --mech-weight 1 --shape-weight 1 --r-weight 2 \\
        --stride-range none

prints a table and, with ``--out FILE``, writes it as JSON.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from neuromech.params import OPTIMISED
from optim.cost import Perturbation, walk_search_cost
from optim.problem import ProblemSpec, evaluate_point
from optim.space import Scaling, perturbations

__all__ = ["add_cost_arguments", "cost_from_arguments", "main", "near_bounds", "perturbation_falls", "side",
           "verdict"]


def near_bounds(u: np.ndarray, near: float) -> list[tuple[int, int]]:
    """(index, inward direction +1 from the lower / -1 from the upper bound) of each unit
    coordinate within ``near`` of 0 or 1."""
    return [(i, 1 if ui <= 0.5 else -1) for i, ui in enumerate(np.asarray(u, float))
            if ui <= near or ui >= 1.0 - near]


def side(base: float, costs: list[float], tol: float) -> str:
    """``rises``, ``flat`` or ``falls``: the cost along one direction from the set."""
    d = np.asarray(costs, float) - base
    if np.min(d) < -tol:
        return "falls"
    return "flat" if np.all(np.abs(d) <= tol) else "rises"


def verdict(base: float, inward: list[float], tol: float) -> str:
    """``binds``, ``flat`` or ``interior`` (module docstring): :func:`side` along the inward
    steps from a bound."""
    return {"rises": "binds", "flat": "flat", "falls": "interior"}[side(base, inward, tol)]


def add_cost_arguments(ap: argparse.ArgumentParser) -> None:
    """The options that define the cost (module docstring)."""
    ap.add_argument("--scenario", default=None, help="take the cost of a stage of this scenario TOML")
    ap.add_argument("--stage", default=None, help="with --scenario: the stage (default: the first)")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--robust-dt", type=float, default=0.0, help="also require walking at this dt (s)")
    ap.add_argument("--robust-speeds", default="1.3", help="initial speeds (m/s), comma separated")
    ap.add_argument("--mech-weight", type=float, default=0.5, help="weight of the mechanism penalty")
    ap.add_argument("--shape-weight", type=float, default=0.0, help="weight of the stance-shape penalty")
    ap.add_argument("--r-weight", type=float, default=0.5, help="weight of 1 - R in a completed walk's cost")
    ap.add_argument("--cot-weight", type=float, default=0.1, help="weight of the COT in a completed walk's cost")
    ap.add_argument("--stride-range", default="1.0,1.25",
                    help="shape penalty: the stride time range (s), 'lo,hi', or 'none' for no stride term")
    ap.add_argument("--perturb", type=float, default=0.0,
                    help="SD of the perturbed runs in the cost (unit coordinates; 0: none)")
    ap.add_argument("--perturb-n", type=int, default=2, help="perturbed runs per evaluation")
    ap.add_argument("--perturb-weight", type=float, default=0.5, help="weight of their mean excess cost")


def cost_from_arguments(args: argparse.Namespace, body: str):
    """The cost of the options of :func:`add_cost_arguments` on ``body``; ValueError naming a bad option."""
    if args.scenario:
        from optim.scenario import load_scenario

        stages = load_scenario(args.scenario, participant=body, override=True).stages
        named = [s for s in stages if s.name == args.stage] if args.stage else stages[:1]
        if not named:
            raise ValueError(f"--stage {args.stage!r}: not a stage of {args.scenario}; "
                             f"stages: {[s.name for s in stages]}")
        return named[0].cost
    if args.perturb < 0 or args.perturb_n < 0 or args.perturb_weight < 0:
        raise ValueError(f"--perturb, --perturb-n, --perturb-weight must be >= 0, got {args.perturb}, "
                         f"{args.perturb_n}, {args.perturb_weight}")
    stride = None if args.stride_range == "none" else tuple(float(v) for v in args.stride_range.split(","))
    perturb = Perturbation(args.perturb, args.perturb_n, args.perturb_weight) if args.perturb > 0 else None
    return walk_search_cost(speeds=[float(s) for s in args.robust_speeds.split(",")], robust_dt=args.robust_dt,
                            duration=args.duration, stride_s=stride, perturb=perturb,
                            weights={"mechanism": args.mech_weight, "shape": args.shape_weight,
                                     "one_minus_r": args.r_weight, "cot": args.cot_weight})


def perturbation_falls(spec: ProblemSpec, u: np.ndarray, sigma: float, n: int) -> dict:
    """The first trial of ``n`` :func:`~optim.space.perturbations` of design ``u`` (SD ``sigma``):
    ``{"sigma", "n", "fell", "costs", "completed"}``, ``fell`` the number that did not complete."""
    first = ProblemSpec(participant=spec.participant, fixed=spec.fixed,
                        cost=replace(spec.cost, trials=spec.cost.trials[:1], perturb=None))
    recs = [evaluate_point(first, up) for up in perturbations(u, sigma, n)]
    completed = [r["metrics"]["status"] == "completed" for r in recs]
    return {"sigma": sigma, "n": n, "fell": completed.count(False), "costs": [float(r["F"][0]) for r in recs],
            "completed": completed}


def main(argv: list[str] | None = None) -> int:
    from neuromech.cli import Parser, run

    ap = Parser(prog="python -m optim.bound_check", description=__doc__)
    ap.add_argument("--values", required=True, help="JSON {name: value} (or a search's best.json)")
    ap.add_argument("--body", default="nominal", help="nominal, p01, WBDS01, ...")
    ap.add_argument("--near", type=float, default=0.03, help="distance to a bound in unit coordinates")
    ap.add_argument("--steps", default="0.01,0.03", help="inward steps in unit coordinates, comma separated")
    ap.add_argument("--tol", type=float, default=0.02, help="cost change that counts")
    ap.add_argument("--names", default=None, help="probe these parameters on both sides (comma separated)")
    ap.add_argument("--random", type=int, default=0, help="random perturbed runs (0: none)")
    ap.add_argument("--sigma", type=float, default=0.01, help="SD of the random perturbations (unit coordinates)")
    ap.add_argument("--out", default=None, help="write the table as JSON here")
    add_cost_arguments(ap)
    return run(ap.prog, lambda: _main(ap.parse_args(argv)))


def _checked(args: argparse.Namespace) -> tuple[dict, list[str], list[float], ProblemSpec]:
    """The values, probed names, steps and problem of the arguments, every one checked
    (:class:`neuromech.cli.UsageError` naming the argument)."""
    from neuromech.cli import UsageError, choices, integer, json_file, number, numbers, output_file

    for flag, v in vars(args).items():
        if isinstance(v, float):
            number(f"--{flag.replace('_', '-')}", v, 0.0)
    number("--near", args.near, 0.0, 0.5)
    number("--sigma", args.sigma, 0.0, 1.0, lo_open=True)
    integer("--random", args.random, 0, 100000)
    integer("--perturb-n", args.perturb_n, 1, 1000)
    steps = numbers("--steps", args.steps, 0.0, 1.0)
    if args.out is not None:
        output_file("--out", args.out, (".json",))
    data = json_file("--values", args.values)
    values = data.get("values", data) if isinstance(data, dict) else None
    if not isinstance(values, dict):
        raise UsageError(f"--values: {args.values!r}: expected a JSON object of parameter names to values")
    missing = [n for n in OPTIMISED if n not in values]
    if missing:
        raise UsageError(f"--values: {args.values}: missing optimisation parameters {missing}")
    bad = [n for n in OPTIMISED if isinstance(values[n], bool) or not isinstance(values[n], int | float)
           or not np.isfinite(values[n])]
    if bad:
        raise UsageError(f"--values: {args.values}: parameters {bad} must be finite numbers")
    names = choices("--names", args.names, OPTIMISED) if args.names else []
    try:
        spec = ProblemSpec(participant=args.body, cost=cost_from_arguments(args, args.body))
    except ValueError as e:
        raise UsageError(str(e)) from None
    return values, names, steps, spec


def _main(args: argparse.Namespace) -> int:
    values, names, steps, spec = _checked(args)
    scaling = Scaling()
    u0 = scaling.encode(np.array([values[n] for n in OPTIMISED], float))

    def cost(u: np.ndarray) -> float:
        return float(evaluate_point(spec, u)["F"][0])

    base = cost(u0)
    print(f"cost of the set: {base:.4f}")
    probes = ([(OPTIMISED.index(n), d) for n in names for d in (1, -1)] if names
              else near_bounds(u0, args.near))
    rows = []
    for i, direction in probes:
        costs, x = [], []
        for s in steps:
            u = u0.copy()
            u[i] = np.clip(u0[i] + direction * s, 0.0, 1.0)
            costs.append(cost(u))
            x.append(float(scaling.decode(u)[i]))
        row = {"name": OPTIMISED[i], "value": float(values[OPTIMISED[i]]), "u": float(u0[i]),
               "direction": "up" if direction > 0 else "down", "values": x, "costs": costs,
               "verdict": side(base, costs, args.tol) if names else verdict(base, costs, args.tol)}
        rows.append(row)
        print(f"{row['name']:14s} {row['value']:12.5g} u={row['u']:.3f} {row['direction']:4s}  "
              + "  ".join(f"{xi:.4g}: {c:.4f}" for xi, c in zip(x, costs)) + f"  -> {row['verdict']}",
              flush=True)
    table = {"base_cost": base, "rows": rows}
    if args.random > 0:
        rnd = table["random"] = perturbation_falls(spec, u0, args.sigma, args.random)
        walked = [c for c, ok in zip(rnd["costs"], rnd["completed"]) if ok]
        print(f"random perturbations, SD {args.sigma:g}: {rnd['fell']} of {args.random} fell; "
              f"median cost of the others {np.median(walked or [np.nan]):.4f}")
    if args.out:
        Path(args.out).write_text(json.dumps(table, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
