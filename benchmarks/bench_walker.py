"""Benchmark of the closed-loop walker: a 20-s simulation on one core, as times real time, for
this tree and a baseline commit (before the speed work of issue 9), measured in the same run.

    python benchmarks/bench_walker.py [--seconds 20] [--repeat 7] [--baseline REV]

Every measurement runs in a fresh worker process (this script with ``--worker``) on one source
tree: this one, or ``git archive REV`` of the baseline in a temporary folder (its own compiled
walker, from the shared content-addressed cache).  Rounds alternate between the trees and the
best of ``--repeat`` rounds is kept, so a slow spell of a shared machine does not favour one of
them.  Reported per tree: SX instructions of ``walker_step`` and of the chunk per step, and the
time of a 20-s walk in compiled chunks at the default step (called as a CasADi function, and
through its function buffer as :func:`neuromech.simulate.simulate` does); for this tree also with
``-march=native``, at ``--dt 0.001`` and with one Python call per step.  The chunked runs step
20 s whatever happens (no early stop at a fall), so the figures do not depend on how long the
walker stays up.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: the tree before the speed work of issue 9 (the restructured step, same numerics)
BASELINE = "3799967"


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def _worker(seconds: float, python_seconds: float, full: bool) -> dict:
    """One round of timings on the tree this process imports."""
    from dataclasses import asdict

    import numpy as np

    import neuromech
    from eom.compile import load_or_build
    from neuromech import walker
    from neuromech.params import nominal_params
    try:
        from neuromech.runner import initial_state
    except ImportError:  # the baseline
        from neuromech.simulate import initial_state
    from neuromech.walker import WALKER_SOURCES, SimConfig, chunk_functions, load_walker, step_function

    p = nominal_params()
    default = SimConfig()
    cases = {"default": (default, load_walker(default))}
    if full:
        native = ("-O2", "-march=native", "-fno-math-errno", "-fPIC", "-shared")
        coarse = SimConfig(dt=1e-3, substeps=5)
        cases["native"] = (default, load_or_build("walker", lambda: chunk_functions(default), WALKER_SOURCES,
                                                  extra=asdict(default), flags=native))
        cases["dt1ms"] = (coarse, load_walker(coarse))
    out = {"tree": str(Path(neuromech.__file__).resolve().parent.parent),
           "instructions": step_function(default).n_instructions()}
    # instructions of everything a sample runs (its steps and its outputs), per step
    per_step = getattr(walker, "instructions_per_step", None)
    out["chunk_instructions_per_step"] = (per_step(default) if per_step else out["instructions"]
                                          + walker.output_function(default).n_instructions() / default.substeps)
    out["times"] = {}
    for name, (cfg, fns) in cases.items():
        chunk, x0 = fns["chunk"], initial_state(p, cfg)
        n = int(round(seconds / (cfg.record_dt * cfg.n_record)))

        def run(chunk=chunk, x0=x0, n=n):
            x = x0
            for _ in range(n):
                X, _ = chunk(x, p)
                x = np.array(X[:, -1]).ravel()
        out["times"][name] = _timed(run)
        if name == "default":  # the chunk called through its function buffer, as simulate does
            buf, trigger = chunk.buffer()
            xa, pa = np.array(x0, float), np.tile(p, chunk.nnz_in(1) // p.size)
            Xa, Ya = np.zeros(chunk.nnz_out(0)), np.zeros(chunk.nnz_out(1))
            for i, a in enumerate((xa, pa)):
                buf.set_arg(i, memoryview(a))
            for i, a in enumerate((Xa, Ya)):
                buf.set_res(i, memoryview(a))

            def run_buffered(trigger=trigger, n=n, xa=xa, Xa=Xa, nx=x0.size, keep=(buf, pa, Ya)):
                for _ in range(n):
                    trigger()
                    xa[:] = Xa[-nx:]
            out["times"]["buffered"] = _timed(run_buffered)
    if full:
        step, x0 = cases["default"][1]["step"], initial_state(p, default)
        n_py = int(round(python_seconds / default.dt))

        def per_call():
            x = x0
            for _ in range(n_py):
                x = step(x, p)
        out["times"]["per_call"] = _timed(per_call) * seconds / python_seconds
    return out


def _run_worker(tree: Path, args, full: bool) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--seconds", str(args.seconds),
           "--python-seconds", str(args.python_seconds)] + (["--full"] if full else [])
    res = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"worker on {tree} failed:\n{res.stderr}")
    out = json.loads(res.stdout.strip().splitlines()[-1])
    if Path(out["tree"]) != tree.resolve():
        raise RuntimeError(f"worker imported {out['tree']}, not {tree}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--python-seconds", type=float, default=2.0, help="simulated time for the per-call baseline")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--baseline", default=BASELINE, help="git revision to compare with (default: %(default)s)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--full", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(_worker(args.seconds, args.python_seconds, args.full)))
        return 0

    with tempfile.TemporaryDirectory(prefix="bench-walker-") as tmp:
        base = Path(tmp)
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.baseline, "eom", "neuromech"],
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
        t0 = time.perf_counter()
        first = {"baseline": _run_worker(base, args, False), "current": _run_worker(ROOT, args, True)}  # builds
        t_load = time.perf_counter() - t0
        best = {tree: dict(r["times"]) for tree, r in first.items()}
        for _ in range(args.repeat):
            for tree, path, full in (("baseline", base, False), ("current", ROOT, True)):
                r = _run_worker(path, args, full)
                for k, v in r["times"].items():
                    best[tree][k] = min(best[tree][k], v)

    def line(label, t, dt=5e-4):
        return (f"  {label}:\n    {args.seconds:.0f}-s walk in {t * 1e3:7.1f} ms = {args.seconds / t:6.0f}x real time, "
                f"{t / (args.seconds / dt) * 1e6:.2f} us per step")

    print(f"walker benchmark, best of {args.repeat + 1} rounds alternating between the trees, one worker process "
          f"per measurement (first round includes builds: {t_load:.0f} s)")
    for tree, label in (("baseline", f"baseline {args.baseline}"), ("current", "this tree")):
        r = first[tree]
        per = r["chunk_instructions_per_step"]
        print(f"{label}: walker_step {r['instructions']} SX instructions"
              + (f", {per:.0f} per step with the recorded outputs" if per else ""))
        print(line("compiled chunks, default (dt 0.5 ms)", best[tree]["default"]))
        print(line("the same, called through the function buffer (as neuromech.simulate does)",
                   best[tree]["buffered"]))
    b = best["current"]
    print("this tree, other settings:")
    print(line("compiled chunks, NEUROMECH_CFLAGS='-O2 -march=native -fno-math-errno'", b["native"]))
    print(line("compiled chunks, --dt 0.001", b["dt1ms"], 1e-3))
    print(line(f"one Python call per step (dt 0.5 ms, from {args.python_seconds:.0f} s)", b["per_call"]))
    print(f"speed-up at the default step, this tree / baseline: {best['baseline']['default'] / b['default']:.2f}x "
          f"({best['baseline']['buffered'] / b['buffered']:.2f}x buffered); "
          f"chunked / per-call: {b['per_call'] / b['default']:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
