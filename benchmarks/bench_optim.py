"""Benchmark of the optimisation machinery (prints figures).

    python benchmarks/bench_optim.py [--n 40] [--participant WBDS01] [--pop 40] [--first-walk-budget 2000]

1. Evaluations per second, serial and with 2 local processes, on the same batch of random
   design vectors (the paper's random start; 20-s simulations that end at the fall), after
   the workers are warm; scaling = rate(2) / rate(1) (target >= 1.8).
2. Overhead per evaluation beyond the chunked simulation: the wall time of
   ``optim.problem.evaluate_point`` minus the time spent inside the compiled chunk calls
   (initial state, fall checks, records, summary, objectives), in ms and as a share of the
   compiled chunks of a 20-s walk (40 chunks of 0.5 s; target <= 10 %).
3. Optimiser overhead per generation (pymoo selection/variation/survival, stop rule,
   checkpoint; and the store writes) as a share of the evaluation time, from a short serial
   run with population ``--pop``.
4. With ``--first-walk-budget N``: evaluations until the first 20-s walk in the speed band,
   NSGA-II (population 100, 2 processes) from the paper's random start and from a start seeded
   with the participant's nominal parameter set.

Best of 3 where it is timed, on a shared machine (other processes add noise).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from optim.backends import ProcessBackend, SerialBackend  # noqa: E402
from optim.cost import paper_cost  # noqa: E402
from optim.problem import ProblemSpec, context, evaluate_point  # noqa: E402


def _batch(spec: ProblemSpec, n: int, seed: int = 0) -> list[np.ndarray]:
    s = context(spec).scaling
    rng = np.random.default_rng(seed)
    return [s.xl + rng.random(len(s.xl)) * (s.xu - s.xl) for _ in range(n)]


def rates(spec: ProblemSpec, X) -> tuple[float, float]:
    serial = SerialBackend(spec)
    serial.map(X[:2])
    t_serial = min(_timed(serial.map, X) for _ in range(3))
    with ProcessBackend(spec, workers=2) as pb:
        pb.map(X[:4])  # workers spawned and warm
        t_par = min(_timed(pb.map, X) for _ in range(3))
    return len(X) / t_serial, len(X) / t_par


def _timed(f, *a) -> float:
    t0 = time.perf_counter()
    f(*a)
    return time.perf_counter() - t0


def overhead(spec: ProblemSpec, X) -> dict:
    """Per evaluation: total wall time, time inside compiled chunks, the rest."""
    from neuromech.runner import initial_state
    from neuromech.walker import load_walker

    ctx = context(spec)
    cfg = spec.cost.trials[0].config()
    fns = load_walker(cfg, "auto")  # the memoised dict simulate() uses (same call signature)
    chunk = fns["chunk"]
    spent = [0.0]

    def timed_chunk(*a):
        t0 = time.perf_counter()
        try:
            return chunk(*a)
        finally:
            spent[0] += time.perf_counter() - t0

    import neuromech.runner as sim

    start_state = sim.start_state
    in_start = [0.0]

    def timed_start(*a, **k):
        t0 = time.perf_counter()
        try:
            return start_state(*a, **k)
        finally:
            in_start[0] += time.perf_counter() - t0

    fns["chunk"] = timed_chunk
    sim.start_state = timed_start
    try:
        rows = []
        for x in X:
            spent[0] = in_start[0] = 0.0
            t0 = time.perf_counter()
            evaluate_point(spec, x)
            rows.append((time.perf_counter() - t0, spent[0], in_start[0]))
        # a 20-s walk's compiled chunks: 40 chunk calls, timed on a real state
        p = ctx.params(X[0])
        x0 = initial_state(p, cfg)
        n_chunks = int(round(20.0 / (cfg.record_dt * cfg.n_record)))
        walk = min(_timed(lambda: [chunk(x0, p) for _ in range(n_chunks)]) for _ in range(3))
    finally:
        fns["chunk"] = chunk
        sim.start_state = start_state
    start = np.array([r[2] for r in rows])
    total = np.array([r[0] for r in rows])
    inside = np.array([r[1] for r in rows])
    extra = total - inside
    return {"total_ms": 1e3 * statistics.median(total), "chunks_ms": 1e3 * statistics.median(inside),
            "overhead_ms": 1e3 * statistics.median(extra), "walk20_chunks_ms": 1e3 * walk,
            "start_ms": 1e3 * statistics.median(start), "rest_ms": 1e3 * statistics.median(extra - start),
            "share_of_20s_walk": statistics.median(extra) / walk}


def optimiser_share(participant: str, pop: int, gens: int = 3) -> dict:
    from optim.config import parse_config
    from optim.nsga import run
    from optim.store import Store

    with tempfile.TemporaryDirectory() as tmp:
        cfg = parse_config({"participant": participant, "out": "run", "seed": 1, "duration": 20.0,
                            "pop_size": pop, "backend": "serial", "budget": {"generations": gens}}, Path(tmp))
        run(cfg, out=open(os.devnull, "w"))
        store = Store(cfg.out)
        g = store.generations()
        store.close()
    ev = np.array([r["eval_s"] for r in g])
    st = np.array([r["store_s"] for r in g])
    op = np.array([r["optimiser_s"] for r in g])
    return {"eval_s": ev.mean(), "store_s": st.mean(), "optimiser_s": op.mean(),
            "optimiser_share": float(np.mean(op / ev)), "store_share": float(np.mean(st / ev))}


def first_walk(participant: str, budget: int, pop: int, workers: int = 2) -> dict[str, int | None]:
    """Evaluations until the first completed 20-s walk in the speed band, for NSGA-II from the
    paper's random start and from a start seeded with the nominal parameter set (the rest
    random); None if none within ``budget``."""
    import json

    from optim.config import parse_config
    from optim.nsga import run
    from optim.store import Store

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        nominal = Path(tmp) / "nominal.json"
        nominal.write_text(json.dumps({}))
        for name, start in (("random", "random"), ("seeded with the nominal set", [str(nominal)])):
            cfg = parse_config({"participant": participant, "out": name.split()[0], "seed": 1, "duration": 20.0,
                                "pop_size": pop, "backend": "processes", "workers": workers, "start": start,
                                "budget": {"evaluations": budget, "stall_generations": 10**6}}, Path(tmp))
            run(cfg, out=open(os.devnull, "w"))
            store = Store(cfg.out)
            row = store.db.execute("SELECT COUNT(*) FROM evaluations e WHERE e.id <= (SELECT MIN(id) FROM "
                                   "evaluations WHERE status = 'completed' AND g <= 0)").fetchone()
            first = store.db.execute("SELECT MIN(id) FROM evaluations WHERE status = 'completed' AND g <= 0"
                                     ).fetchone()[0]
            out[name] = int(row[0]) if first is not None else None
            out[name + " max time walked"] = store.db.execute("SELECT MAX(time_walked) FROM evaluations").fetchone()[0]
            store.close()
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=40, help="evaluations per timed batch")
    ap.add_argument("--participant", default="WBDS01")
    ap.add_argument("--pop", type=int, default=40, help="population of the optimiser-overhead run")
    ap.add_argument("--first-walk-budget", type=int, default=0,
                    help="also run NSGA-II (pop 100, 2 processes) from the random and from the nominal-seeded "
                         "start until the first 20-s walk in the band, at most this many evaluations each")
    args = ap.parse_args(argv)
    load = os.getloadavg()[0]  # before we add our own
    spec = ProblemSpec(participant=args.participant, cost=paper_cost(duration=20.0))
    context(spec).warm_up()
    X = _batch(spec, args.n)
    o = overhead(spec, X)
    walked = [evaluate_point(spec, x)["metrics"]["time_walked"] for x in X]
    print(f"random start ({args.participant}, 20-s runs ending at the fall): median time walked "
          f"{statistics.median(walked):.2f} s, max {max(walked):.2f} s")
    print(f"per evaluation: {o['total_ms']:.1f} ms, of which compiled chunks {o['chunks_ms']:.1f} ms; "
          f"overhead beyond the chunks {o['overhead_ms']:.1f} ms = {100 * o['share_of_20s_walk']:.0f} % "
          f"of a 20-s walk's chunks ({o['walk20_chunks_ms']:.0f} ms): initial state {o['start_ms']:.1f} ms, "
          f"the rest (checks, records, summary, objectives) {o['rest_ms']:.1f} ms")
    r1, r2 = rates(spec, X)
    busy = " -- shared machine, scaling not meaningful" if load > 0.5 else ""
    print(f"evaluations/s: serial {r1:.1f}, 2 processes {r2:.1f} (scaling {r2 / r1:.2f}x; load average "
          f"{load:.1f} from other processes at the start, on {os.cpu_count()} cores{busy})")
    s = optimiser_share(args.participant, args.pop)
    print(f"per generation (pop {args.pop}, serial): evaluation {s['eval_s']:.2f} s, store writes "
          f"{1e3 * s['store_s']:.1f} ms ({100 * s['store_share']:.2f} %), optimiser {1e3 * s['optimiser_s']:.1f} ms "
          f"({100 * s['optimiser_share']:.2f} % of evaluation)")
    if args.first_walk_budget:
        fw = first_walk(args.participant, args.first_walk_budget, 100)
        for k in ("random", "seeded with the nominal set"):
            n = fw[k]
            print(f"first 20-s walk in the band, {k} start: "
                  + (f"after {n} evaluations" if n else f"none in {args.first_walk_budget} evaluations")
                  + f" (longest run {fw[k + ' max time walked']:.2f} s)")


if __name__ == "__main__":
    main()
