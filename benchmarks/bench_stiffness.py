"""Benchmark of the Table IV stiffness re-optimisation (optim.stiffness): Ipopt solve time per
clutch unit and in total for 6 units x 9 participants, on synthetic mean gait cycles.

    python benchmarks/bench_stiffness.py [--participants 9] [--n 101] [--seed 0]

Synthetic cycles (the walker does not walk steadily yet): each unit carries a force bump in
its engagement window of the paper's state machines (Fig. 2), of the size of the moment change
of its stiffness estimate (``STIFFNESS_ESTIMATES`` in neuromech/params.py), scaled by a
participant's body mass; the MTU takes the force up with the estimate's stiffness and gives
it back with a random 0.9-1.15 times that (a small force-length loop, as a mean over unsteady
strides has), and moves freely, slack, in the rest of the cycle.  Stride times 1.0-1.2 s.
The NLP is built per unit (its nodes are the unit's episodes; build time reported separately);
a loop whose unit does net positive work costs more than the isometric point, which the solver
reports as a defect (counted).  The walker's records are timed by ``python -m studies.table4``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

# engagement windows, fractions of the gait cycle from heel strike (Fig. 2 of the paper)
WINDOWS = {"AD": (0.0, 0.12), "AKP": (0.15, 0.55), "KE": (0.0, 0.22), "KF": (0.72, 1.0), "KHP": (0.70, 1.0),
           "KHA": (0.60, 0.80)}


def synthetic_cycle(unit: str, P: dict, mass: float, duration: float, rng: np.random.Generator, n: int = 101):
    from neuromech.params import STIFFNESS_ESTIMATES
    from optim.stiffness import unit_cycle_from_params

    dm, dth, r, _ = STIFFNESS_ESTIMATES[unit]
    a, b = WINDOWS[unit]
    s = np.linspace(0.0, 1.0, n)
    k = dm / (r * r * dth)  # the estimate's stiffness, not the tuned one (nominal KF_k would stretch 4 m)
    peak = dm / r * mass / 80.0 * rng.uniform(0.8, 1.2)
    skew = rng.uniform(-0.3, 0.3)
    x = np.clip((s - a) / (b - a), 0.0, 1.0)
    x = x + skew * x * (1.0 - x)  # asymmetric rise/fall, still 0 -> 1
    inside = (s > a) & (s < b)
    force = np.where(inside, peak * np.sin(np.pi * x) ** 2, 0.0)
    ip = int(np.argmax(force))
    k_back = k * rng.uniform(0.9, 1.15)
    dl = np.where(np.arange(n) <= ip, force / k, force[ip] / k + (force - force[ip]) / k_back)
    d_end = force[ip] / k - force[ip] / k_back
    # slack phase: return to the lock length, with a free excursion of twice the peak stretch
    y = np.where(s >= b, (s - b) / (1.0 - b + a), (s + 1.0 - b) / (1.0 - b + a))  # 0..1 over the slack phase
    slack = d_end * (1.0 - y) + 2.0 * peak / k * np.sin(np.pi * y) ** 2
    dl = np.where(inside, dl, np.where(s >= b, slack, np.where(s <= a, slack, dl)))
    dl[force == 0] = slack[force == 0]
    dl[-1], force[-1] = dl[0], force[0]
    return unit_cycle_from_params(unit, dl, force, duration, dict(P, **{f"{unit}_k": k}))


def _sd(v) -> float:
    return statistics.stdev(v) if len(v) > 1 else 0.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--participants", type=int, default=9)
    ap.add_argument("--n", type=int, default=101, help="samples per cycle (0..100 %%)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from neuromech.params import PARAM_NAMES, nominal_params
    from optim import stiffness

    P = dict(zip(PARAM_NAMES, nominal_params()))
    rng = np.random.default_rng(args.seed)
    participants = [(rng.uniform(60.0, 95.0), rng.uniform(1.0, 1.2)) for _ in range(args.participants)]

    rows = []
    t_all = time.perf_counter()
    for j, (mass, dur) in enumerate(participants):
        cycles = {u: synthetic_cycle(u, P, mass, dur, rng, args.n) for u in stiffness.CLUTCH_UNITS}
        for r in stiffness.stiffness_table(cycles)["rows"]:
            rows.append((j, r))
    wall = time.perf_counter() - t_all

    times = [r.solve_time_s for _, r in rows]
    iters = [r.iterations for _, r in rows]
    ok = [r for _, r in rows if r.success]
    builds = [r.build_time_s for _, r in rows]
    print(f"grid: {args.n} samples per cycle")
    print(f"build NLP + Ipopt solver per unit: median {statistics.median(builds) * 1e3:.1f} ms, "
          f"max {max(builds) * 1e3:.1f} ms")
    print(f"{len(rows)} units ({args.participants} participants x 6): {len(ok)} solved, "
          f"{len(rows) - len(ok)} failed {sorted({r.status for _, r in rows if not r.success})}")
    print(f"Ipopt solve time per unit: median {statistics.median(times) * 1e3:.1f} ms, "
          f"max {max(times) * 1e3:.1f} ms (target < 5 s)")
    print(f"iterations per unit (both sides): median {statistics.median(iters):.0f}, max {max(iters)}")
    print(f"defects (COT ratio above the isometric point's): {sum(r.defect is not None for r in ok)}, "
          f"ridges: {sum(bool(r.ridge) for r in ok)}")
    print(f"total for {len(rows)} units: {sum(times):.2f} s in Ipopt, {wall:.2f} s wall "
          "(incl. input checks, initial guesses, exact-curve re-evaluation)")
    print()
    print("| unit | k ratio (mean ± SD) | COT ratio (mean ± SD) | max smoothing change |")
    print("|---|---|---|---|")
    for u in stiffness.CLUTCH_UNITS:
        us = [r for r in ok if r.unit == u]
        if not us:
            print(f"| {u} | - | - | - |")
            continue
        kr = [r.stiffness_ratio for r in us]
        cr = [r.cot_ratio for r in us]
        print(f"| {u} | {statistics.mean(kr):.3f} ± {_sd(kr):.3f} | {statistics.mean(cr):.3f} ± {_sd(cr):.3f} | "
              f"{max(abs(r.smoothing_change) for r in us):.1e} |")


if __name__ == "__main__":
    main()
