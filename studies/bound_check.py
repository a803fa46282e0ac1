"""Is a parameter on its bound because the bound binds?  The walk search's cost along each bound
parameter.

The paper's rule (Section II-E) is to widen a bound the optimisation reached and to rerun.  A
parameter can also sit on a bound because the cost does not depend on it there (a clutch whose
tendon is so compliant that it carries no force is off, whatever its exact stiffness).  This
script tells the two apart.  For every optimisation parameter of a set within ``--near`` of a
bound, in the search's unit coordinates (``studies.walk_search.to_unit``: [0, 1] per bound,
log-scaled for stiffnesses), it evaluates the search's cost (same options as
``studies.walk_search``) with only that parameter moved inward by each of ``--steps``, and
reports

* ``binds``: moving inward costs more than ``--tol``: the optimum is at or past the bound;
* ``flat``: the cost changes by at most ``--tol``: the bound does not matter there;
* ``interior``: moving inward costs less (the set is not a local optimum along it).

``--random N --sigma SD`` also runs N copies with every unit coordinate perturbed by a normal
draw of SD (``studies.walk_search.perturbations``; first initial speed, default step) and reports
how many fall: how wide the set's basin is.

``--names`` probes the named parameters on both sides instead (for a set found before a bound
was widened: does the cost fall past the old bound?), each side reported as ``rises``, ``flat``
or ``falls``.

    python -m studies.bound_check --values results/p01/walker.json --body p01 --duration 20 \\
        --robust-dt 1e-4 --robust-speeds 1.25,1.3,1.4 --mech-weight 1 --shape-weight 1 --r-weight 2 \\
        --stride-range none

prints a table and, with ``--out FILE``, writes it as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from neuromech.params import OPTIMISED
from studies.walk_search import add_cost_arguments, cost_settings, evaluate, from_unit, perturbed_runs, to_unit

__all__ = ["near_bounds", "side", "verdict", "main"]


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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.bound_check", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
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
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:
        return int(e.code or 0)
    data = json.loads(Path(args.values).read_text())
    values = data.get("values", data)
    missing = [n for n in OPTIMISED if n not in values]
    names = args.names.split(",") if args.names else []
    unknown = [n for n in names if n not in OPTIMISED]
    if unknown:
        print(f"{ap.prog}: error: --names: {unknown} are not optimisation parameters", file=sys.stderr)
        return 2
    if missing:
        print(f"{ap.prog}: error: {args.values}: missing optimisation parameters {missing}", file=sys.stderr)
        return 2
    steps = [float(s) for s in args.steps.split(",")]
    try:
        speeds, weights, perturb = cost_settings(args)
    except ValueError as e:
        print(f"{ap.prog}: error: {e}", file=sys.stderr)
        return 2
    u0 = to_unit(np.array([values[n] for n in OPTIMISED], float))

    def cost(u: np.ndarray) -> float:
        return evaluate((u, [args.body], args.duration, args.robust_dt, speeds, weights, perturb))[0]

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
            x.append(float(from_unit(u)[i]))
        row = {"name": OPTIMISED[i], "value": float(values[OPTIMISED[i]]), "u": float(u0[i]),
               "direction": "up" if direction > 0 else "down", "values": x, "costs": costs,
               "verdict": side(base, costs, args.tol) if names else verdict(base, costs, args.tol)}
        rows.append(row)
        print(f"{row['name']:14s} {row['value']:12.5g} u={row['u']:.3f} {row['direction']:4s}  "
              + "  ".join(f"{xi:.4g}: {c:.4f}" for xi, c in zip(x, costs)) + f"  -> {row['verdict']}",
              flush=True)
    table = {"base_cost": base, "rows": rows}
    if args.random > 0:
        costs = [r["cost"] for r in perturbed_runs(u0, args.body, args.duration, speeds[0], args.sigma, args.random)]
        fell = sum(c >= 3.0 for c in costs)
        table["random"] = {"sigma": args.sigma, "n": args.random, "fell": fell, "costs": costs}
        print(f"random perturbations, SD {args.sigma:g}: {fell} of {args.random} fell; "
              f"median cost of the others {np.median([c for c in costs if c < 3.0] or [np.nan]):.4f}")
    if args.out:
        Path(args.out).write_text(json.dumps(table, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
