"""Fuzz the simulator with in-bounds parameter vectors; print counts per status and failures.

    .venv/bin/python benchmarks/fuzz_simulate.py [--n 10000] [--seed 2026] [--duration 5]

Fixed seed.  The vectors: every parameter at its lower and at its upper bound (the others
nominal), then alternately uniform draws inside all bounds (log-uniform where a positive range
spans a factor 10 or more) and near-nominal draws (each parameter moved by N(0, 10 %) of its
range, clipped to the bounds).  Each vector runs ``simulate(p, duration)`` and ``summarize``
in one worker process (the compiled walker is loaded once); a run that takes longer than
``--timeout`` seconds of wall-clock time is a hang (the worker is killed and restarted).

Printed: counts per status, exceptions (the simulation or the summary raised, or the summary
is not strict JSON), hangs, misclassifications, median and maximum wall time per run.  A run is
misclassified when an independent check of its recorded states and outputs (written here, not
:class:`neuromech.outcome.SampleChecker`) disagrees with its status: a completed run with a
non-finite or unphysical sample or short of its duration, a fell/blew_up run whose samples
before the last fail or whose last sample does not show the fall or the blow-up, an
infeasible start whose initial state passes every check.
"""

from __future__ import annotations

import argparse
import collections
import multiprocessing as mp
import re
import statistics
import sys
import time
import traceback
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def draw_vectors(n: int, seed: int) -> list[tuple[str, np.ndarray]]:
    """``n`` (kind, vector) pairs, deterministic in ``seed`` (see module docstring)."""
    from neuromech.params import ALL_PARAMS, nominal_params

    rng = np.random.default_rng(seed)
    lo = np.array([s.lower for s in ALL_PARAMS])
    hi = np.array([s.upper for s in ALL_PARAMS])
    nom = nominal_params()
    out: list[tuple[str, np.ndarray]] = []
    for i, s in enumerate(ALL_PARAMS):
        for side, v in (("lower", s.lower), ("upper", s.upper)):
            p = nom.copy()
            p[i] = v
            out.append((f"{s.name}@{side}", p))
    logu = (lo > 0) & (hi / np.where(lo > 0, lo, 1.0) >= 10.0)
    k = 0
    while len(out) < n:
        if k % 2 == 0:
            u = rng.random(len(lo))
            safe_lo = np.where(lo > 0, lo, 1.0)
            p = np.where(logu, safe_lo * (np.maximum(hi, safe_lo) / safe_lo) ** u, lo + u * (hi - lo))
            out.append(("uniform", np.clip(p, lo, hi)))
        else:  # 10 % of the range, or a factor exp(N(0, 0.1)) where the range is log-uniform
            z = rng.standard_normal(len(lo))
            p = np.where(logu, nom * np.exp(0.1 * z), nom + 0.1 * (hi - lo) * z)
            out.append(("near-nominal", np.clip(p, lo, hi)))
        k += 1
    return out[:n]


# --- the independent check of a result ------------------------------------------------------

def _column_groups(x_names: list[str], y_names: list[str], P: dict) -> list:
    """(which, columns, test(values) -> bad mask, reason) groups, from the column names."""
    from neuromech import muscle, outcome

    def cols(names, pattern):
        return np.array([k for k, n in enumerate(names) if re.fullmatch(pattern, n)], int)

    def allowed(vals):
        return lambda v: ~np.isin(v, vals)

    g = []
    lce = cols(x_names, r"lce_(\w+)_[rl]")
    lo = np.array([muscle.L_NORM_MIN * P[f"{x_names[k].split('_')[1]}_l_opt"] for k in lce]) * (1 - 1e-9)
    hi = np.array([muscle.L_NORM_MAX * P[f"{x_names[k].split('_')[1]}_l_opt"] for k in lce]) * (1 + 1e-9)
    g.append(("x", lce, lambda v: (v < lo) | (v > hi), "fibre length"))
    g.append(("x", cols(x_names, r"act_\w+"), lambda v: (v < -1e-9) | (v > 1 + 1e-9), "activation"))
    g.append(("x", cols(x_names, r"(x|y|pitch|(hip|knee|ankle)_[rl])_d"),
              lambda v: np.abs(v) > outcome.RUNAWAY_SPEED, "speed"))
    g.append(("x", cols(x_names, r"(hip|knee|ankle)_[rl]"), lambda v: np.abs(v) > outcome.RUNAWAY_JOINT_ANGLE,
              "joint angle"))
    g.append(("x", cols(x_names, r"fsm_ankle_[rl]"), allowed([1, 2, 3]), "ankle state"))
    g.append(("x", cols(x_names, r"fsm_knee_[rl]"), allowed([1, 2, 3, 4]), "knee state"))
    g.append(("x", cols(x_names, r"fsm_hip_[rl]"), allowed([1, 2]), "hip state"))
    g.append(("x", cols(x_names, r"clutch_mode_\w+"), allowed([0, 1, 2]), "clutch mode"))
    g.append(("x", cols(x_names, r"(foot_loaded|sliding|knee_swing_flexed)_\w+"), allowed([0, 1]), "flag"))
    g.append(("x", cols(x_names, r"\w+_time_[rl]|W_(ce|el|joint)_pos_\w+"), lambda v: v < -1e-9, "sign"))
    g.append(("x", cols(x_names, r"W_(ce|joint)_neg_\w+"), lambda v: v > 1e-9, "sign"))
    g.append(("y", cols(y_names, r"stim_\w+"), lambda v: (v < -1e-9) | (v > 1 + 1e-9), "stimulation"))
    for pattern, lim, what in ((r"vce_\w+", outcome.RUNAWAY_FIBRE_SPEED, "fibre velocity"),
                               (r"(force|grf)_\w+", outcome.RUNAWAY_FORCE, "force"),
                               (r"tau_\w+", outcome.RUNAWAY_TORQUE, "torque"),
                               (r"P_met_\w+", outcome.RUNAWAY_POWER, "power"),
                               (r"E_(kinetic|potential|elastic)", outcome.RUNAWAY_ENERGY, "energy")):
        g.append(("y", cols(y_names, pattern), lambda v, lim=lim: np.abs(v) > lim, f"runaway {what}"))
    g.append(("y", cols(y_names, r"E_kinetic"), lambda v: v < -1e-6, "negative kinetic energy"))
    return g


def row_failures(res, stand: float, P: dict) -> list[str | None]:
    """For each recorded sample: what is wrong with it (None if nothing), by column name."""
    from neuromech import outcome

    X, Y = res.X, res.Y
    n = len(res.t)
    why: list[str | None] = [None] * n

    def mark(mask, reason):
        for i in np.flatnonzero(mask):
            if why[i] is None:
                why[i] = reason

    mark(~np.all(np.isfinite(X), axis=1), "non-finite state")
    mark(~np.all(np.isfinite(Y), axis=1), "non-finite output")
    for which, c, test, reason in _column_groups(res.x_names, res.y_names, P):
        if c.size:
            M = (X if which == "x" else Y)[:, c]
            mark(np.any(test(M), axis=1), reason)
    xi, yi = {k: i for i, k in enumerate(res.x_names)}, {k: i for i, k in enumerate(res.y_names)}
    for k, i in xi.items():
        m = re.fullmatch(r"lce_(\w+_[rl])", k)
        if m and f"lmtu_{m.group(1)}" in yi:
            lm = Y[:, yi[f"lmtu_{m.group(1)}"]]
            mark((lm <= 0) | (lm < X[:, i]), "MTU or tendon length")
    mark(X[:, xi["y"]] > outcome.RUNAWAY_HEIGHT_FACTOR * stand, "hip height")
    acc = np.array([i for k, i in xi.items() if k.startswith(("E_met", "W_"))], int)
    if n > 1:
        rate = np.abs(np.diff(X[:, acc], axis=0)) / np.diff(res.t)[:, None]
        mark(np.concatenate([[False], np.any(rate > outcome.RUNAWAY_POWER, axis=1)]), "runaway accumulator")
    return why


def falls(res, stand: float) -> np.ndarray:
    from neuromech import outcome

    return ((res.X[:, res.x_names.index("y")] < outcome.FALL_HIP_FRACTION * stand)
            | (np.abs(res.X[:, res.x_names.index("pitch")]) > outcome.FALL_PITCH))


def misclassification(res, duration: float) -> str | None:
    """Why ``res``'s status disagrees with its recorded samples (None if it agrees)."""
    from eom.params import standing_hip_height
    from neuromech.params import PARAM_NAMES

    P = dict(zip(PARAM_NAMES, res.p))
    stand = float(standing_hip_height(P))
    n = len(res.t)
    if res.t[-1] > duration + 1e-9 or res.t_end > duration + 1e-9:
        return f"samples beyond the duration ({res.t[-1]} > {duration})"
    if np.any(np.diff(res.t) <= 0):
        return "time not strictly increasing"
    with np.errstate(all="ignore"):
        why, fall = row_failures(res, stand, P), falls(res, stand)
    if res.status == "infeasible_start":
        if n != 1:
            return f"infeasible start with {n} samples"
        if why[0] is None and not fall[0] and "equilibrium" not in res.cause and "could not be built" not in res.cause:
            return f"infeasible start, but its initial state passes every check ({res.cause})"
        return None
    for i in range(n - (0 if res.status == "completed" else 1)):
        if why[i] or fall[i]:
            return f"{res.status} run, but sample {i} (t = {res.t[i]:.4f}) fails: {why[i] or 'fall'}"
    last = n - 1
    if res.status == "completed":
        if abs(res.t[-1] - duration) > res.cfg.dt + 1e-9:
            return f"completed at t = {res.t[-1]} short of the duration {duration}"
    elif res.status == "fell":
        if not fall[last]:
            return f"fell, but the last sample shows no fall ({res.cause})"
        if why[last]:
            return f"fell, but the last sample has blown up: {why[last]}"
    elif res.status == "blew_up":
        if not why[last]:
            return f"blew_up, but the last sample passes every check ({res.cause})"
    elif res.status != "timed_out":
        return f"unknown status {res.status!r}"
    if res.status != "completed" and abs(res.t_end - res.t[-1]) > 1e-12:
        return f"t_end {res.t_end} is not the last sample's time {res.t[-1]}"
    return None


# --- the worker ------------------------------------------------------------------------------

def _worker(conn, duration: float) -> None:
    import json

    from neuromech.metrics import summarize
    from neuromech.runner import simulate

    simulate(__import__("neuromech.params", fromlist=["nominal_params"]).nominal_params(), 0.01)  # warm up
    conn.send("ready")
    while True:
        msg = conn.recv()
        if msg is None:
            return
        i, p = msg
        t0 = time.perf_counter()
        out = {"i": i}
        try:
            res = simulate(p, duration)
            out.update(status=str(res.status), cause=res.cause, t_end=res.t_end)
            summary = summarize(res)
            json.dumps(summary, allow_nan=False)
            out["wall"] = time.perf_counter() - t0  # simulate + summarize
            out["misclassified"] = misclassification(res, duration)
        except Exception as e:  # noqa: BLE001 - every exception is a finding
            out["exception"] = f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}"
        out.setdefault("wall", time.perf_counter() - t0)
        conn.send(out)


class Worker:
    def __init__(self, duration: float):
        self.duration = duration
        self._start()

    def _start(self):
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child, self.duration), daemon=True)
        self.proc.start()
        if not self.conn.poll(600) or self.conn.recv() != "ready":
            raise RuntimeError("worker did not start")

    def run(self, i: int, p: np.ndarray, timeout: float) -> dict | None:
        """The worker's answer, or None if it took longer than ``timeout`` s (restarted)."""
        self.conn.send((i, p))
        if self.conn.poll(timeout):
            try:
                return self.conn.recv()
            except EOFError:
                pass
        self.proc.kill()
        self.proc.join()
        self._start()
        return None

    def close(self):
        self.conn.send(None)
        self.proc.join(5)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=10000, help="number of parameter vectors (default 10000)")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--duration", type=float, default=5.0, help="simulated seconds per run")
    ap.add_argument("--timeout", type=float, default=60.0, help="wall-clock seconds after which a run is a hang")
    ap.add_argument("--show", type=int, default=5, help="examples printed per kind of failure")
    args = ap.parse_args(argv)

    vectors = draw_vectors(args.n, args.seed)
    worker = Worker(args.duration)
    counts = collections.Counter()
    by_kind = collections.defaultdict(collections.Counter)
    causes = collections.Counter()
    exceptions, hangs, wrong, walls = [], [], [], []
    t0 = time.perf_counter()
    for i, (kind, p) in enumerate(vectors):
        r = worker.run(i, p, args.timeout)
        if r is None:
            hangs.append((i, kind))
            continue
        walls.append(r["wall"])
        if "exception" in r:
            exceptions.append((i, kind, r["exception"]))
            continue
        counts[r["status"]] += 1
        by_kind[kind.split("@")[0] if "@" not in kind else "at a bound"][r["status"]] += 1
        causes[re.sub(r"[-+]?\d[\d.e+-]*", "#", r["cause"])[:70]] += 1
        if r.get("misclassified"):
            wrong.append((i, kind, r["status"], r["misclassified"]))
        if (i + 1) % 500 == 0:
            print(f"  {i + 1}/{len(vectors)} runs, {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    worker.close()

    print(f"fuzz_simulate: {len(vectors)} vectors, seed {args.seed}, duration {args.duration} s, "
          f"per-run timeout {args.timeout} s, total {time.perf_counter() - t0:.0f} s")
    print("status counts:", ", ".join(f"{s} {counts.get(s, 0)}" for s in
                                      ("completed", "fell", "blew_up", "infeasible_start", "timed_out")))
    for kind, c in sorted(by_kind.items()):
        print(f"  {kind:>13}: " + ", ".join(f"{s} {n}" for s, n in sorted(c.items())))
    print("most frequent causes:")
    for c, n in causes.most_common(12):
        print(f"  {n:6d}  {c}")
    print(f"exceptions: {len(exceptions)}")
    for i, kind, e in exceptions[: args.show]:
        print(f"  #{i} ({kind}): {e.splitlines()[0]}")
    print(f"hangs: {len(hangs)}" + ("" if not hangs else f" (e.g. #{hangs[0][0]} {hangs[0][1]})"))
    print(f"misclassified: {len(wrong)}")
    for i, kind, status, why in wrong[: args.show]:
        print(f"  #{i} ({kind}) {status}: {why}")
    if walls:
        print(f"time per run (simulate + summarize): median {statistics.median(walls) * 1e3:.1f} ms, "
              f"max {max(walls) * 1e3:.1f} ms")
    return 0 if not (exceptions or hangs or wrong) else 1


if __name__ == "__main__":
    sys.exit(main())
