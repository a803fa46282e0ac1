"""Find a parameter set that walks: CMA-ES over the 28 optimisation parameters.

The search that chose the shipped nominal values (``neuromech/params.py`` ``TUNED``).  It
scores a parameter set by the *worse* of several bodies (default: the 80 kg nominal body and
participant 1), each simulated for ``--duration`` s, optionally also at a smaller time step
(``--robust-dt``) and from a slower and a faster start (``--robust-speeds``), so that what it
finds is a gait and not an accident of one step size, one body or one initial condition.

Cost of one simulation (lower is better; a fall always costs more than a completed walk):

* fell after t s, average speed v, mean R over its complete strides (0 if none):
  ``3 + 2 (1 - t/T) + band(v) + 0.5 (1 - R)``
* walked T s at speed v (over its second half), net COT c, mean R of the right leg's hip, knee
  and ankle angles against Winter 1991 (eq. 14, strides of the second half):
  and :func:`neuromech.mechanisms.mechanism_penalty` m (0 when the paper's gait cycle is there):
  and optionally :func:`neuromech.mechanisms.shape_penalty` s (0 when the stance has the paper's soleus peak, the
  human's loading-response knee flexion and stance fraction):
  ``min(2.9, 5 band(v) + w_c c + w_R (1 - R) + w m + w_s s)`` (``--mech-weight`` w, default
  0.5; ``--shape-weight`` w_s, default 0; ``--r-weight`` w_R, default 0.5; ``--cot-weight``
  w_c, default 0.1)

with ``band(v)`` the distance (m/s) of v outside 1.2-1.35 m/s.  ``--perturb sigma`` adds the
robustness of a set to its own parameters: ``--perturb-weight`` times the mean excess cost of
``--perturb-n`` runs with every unit coordinate moved by a normal draw of SD sigma.  Parameters are searched in
[0, 1] per bound, log-scaled where the upper bound is 10x the lower or more.  A checkpoint
(CMA state, best set) is written every generation; ``--resume`` continues from it.

    python -m studies.walk_search --out runs/walk --evals 20000
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pickle
import sys
import time
from pathlib import Path

import numpy as np

from neuromech import mechanisms as M
from neuromech.params import ALL_PARAMS, OPTIMISED, PARAM_NAMES, nominal_params, with_values

SPECS = [s for s in ALL_PARAMS if s.name in OPTIMISED]
LOG = np.array([s.lower > 0 and s.upper / s.lower >= 10 for s in SPECS])
LO = np.array([s.lower for s in SPECS], float)
HI = np.array([s.upper for s in SPECS], float)
BAND = (1.2, 1.35)
#: the searched parameters: the paper's 28, and those of ``--extra``
NAMES = list(OPTIMISED)
_SPACE_SET = False


def set_space(extra: str) -> None:
    """Add the parameters of ``extra`` (``NAME:LO:HI,...``: table parameters beyond the paper's 28,
    in the bounds given, which must lie within the table's) to the searched ones; one of the 28
    named there is searched in the (narrower) bounds given.  Each process
    of a search calls it with the same ``extra`` (:func:`evaluate`)."""
    global SPECS, LOG, LO, HI, NAMES, _SPACE_SET
    if not extra or _SPACE_SET:
        return
    import dataclasses

    table = {s.name: s for s in ALL_PARAMS}
    add, specs = [], list(SPECS)
    for item in extra.split(","):
        name, lo, hi = item.split(":")
        if name not in table:
            raise ValueError(f"--extra: {name!r} is not a table parameter")
        spec = table[name]
        lo, hi = float(lo), float(hi)
        if not (spec.lower <= lo < hi <= spec.upper):
            raise ValueError(f"--extra: {name} bounds [{lo}, {hi}] not within the table's [{spec.lower}, {spec.upper}]")
        if name in OPTIMISED:  # one of the paper's 28: searched in the narrower bounds given
            specs[OPTIMISED.index(name)] = dataclasses.replace(spec, lower=lo, upper=hi)
        else:
            add.append(dataclasses.replace(spec, lower=lo, upper=hi))
    SPECS = specs + add
    _SPACE_SET = True
    NAMES = NAMES + [s.name for s in add]
    LOG = np.array([s.lower > 0 and s.upper / s.lower >= 10 for s in SPECS])
    LO = np.array([s.lower for s in SPECS], float)
    HI = np.array([s.upper for s in SPECS], float)


def to_unit(values: np.ndarray) -> np.ndarray:
    v = np.asarray(values, float)
    with np.errstate(divide="ignore", invalid="ignore"):  # the log branch is used only where LO > 0
        return np.where(LOG, np.log(np.clip(v, LO, HI) / LO) / np.log(HI / LO), (v - LO) / (HI - LO))


def from_unit(u: np.ndarray) -> np.ndarray:
    u = np.clip(np.asarray(u, float), 0.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(LOG, LO * np.exp(u * np.log(HI / LO)), LO + u * (HI - LO))


def changed_bounds(lower: list[float], upper: list[float]) -> list[str]:
    """Names of the optimisation parameters whose bounds differ from ``lower``, ``upper`` (a
    checkpoint's)."""
    return [sp.name for sp, lo, hi in zip(SPECS, lower, upper) if (lo, hi) != (sp.lower, sp.upper)]


def band(v: float) -> float:
    return max(0.0, BAND[0] - v) + max(0.0, v - BAND[1])


_BODIES: dict = {}


def _body(name: str) -> np.ndarray | None:
    if name not in _BODIES:
        if name == "nominal":
            _BODIES[name] = None
        else:
            from eom.participant import body_params
            from neuromech.inputs import load_participant

            src = int(name[1:]) if name.startswith("p") and name[1:].isdigit() else name
            _BODIES[name] = body_params(load_participant(src))
    return _BODIES[name]


def _r_mean(res, t_from: float) -> float:
    """Mean R (eq. 14) of the right leg's joint angles over the strides after ``t_from``; 0 if
    there is no complete stride."""
    try:
        from neuromech.metrics import correlations, gait_events

        hs = gait_events(res)["r"].heel_strike
        hs = hs[hs >= t_from]
        if hs.size < 2:
            return 0.0
        rc = correlations(res, hs)
        r = float(np.mean([rc[f"angle_{j}"] for j in ("hip", "knee", "ankle")]))
    except Exception:
        return 0.0
    return r if np.isfinite(r) else 0.0


#: weights of the cost terms (mechanism, shape, 1 - R, COT), set per worker process
MECH_WEIGHT = {"w": 0.5, "shape": 0.0, "r": 0.5, "cot": 0.1, "stride": (1.0, 1.25)}


def run_one(values: dict, body: str, duration: float, dt: float = 5e-4, speed: float = 1.3) -> dict:
    """Simulate one body; returns time, distance, speed, COT and the cost above."""
    from neuromech.runner import initial_state, simulate
    from neuromech.walker import SimConfig

    p = with_values(nominal_params(_body(body)), values)
    cfg = SimConfig(dt=dt, substeps=max(1, round(5e-3 / dt)))
    try:
        x0 = initial_state(p, cfg, speed=speed)
        res = simulate(p, duration, cfg, x0=x0)
    except Exception as e:  # an evaluation never stops the search
        return {"cost": 10.0, "t": 0.0, "error": str(e)}
    x = res.x("x")
    t_end = float(res.t_end)
    d = float(x[-1] - x[0])
    # anything but a completed run (fell, blew up, infeasible start, timed out) is a failure
    fell = not res.completed or not np.isfinite(d)
    P = dict(zip(PARAM_NAMES, p))
    mass = P["m_hat"] + 2 * (P["m_thigh"] + P["m_shank"] + P["m_foot"])
    if fell:
        v = d / t_end if t_end > 0 and np.isfinite(d) else 0.0
        r_mean = _r_mean(res, 0.0)
        cost = 3.0 + 2.0 * (1.0 - t_end / duration) + min(band(v), 1.0) + 0.5 * (1.0 - r_mean)
        return {"cost": cost, "t": t_end, "d": d, "v": v, "R": r_mean, "cause": res.cause}
    half = len(x) // 2
    v = float((x[-1] - x[half]) / (res.t[-1] - res.t[half]))
    e = sum(res.x(n) for n in res.x_names if n.startswith("E_met_kr_"))
    cot = float((e[-1] - e[half]) / (mass * P["g"] * (x[-1] - x[half]))) if x[-1] > x[half] else 10.0
    r_mean = _r_mean(res, res.t[half])
    mech = M.mechanism_penalty(res, res.t[half])
    shape = M.shape_penalty(res, res.t[half], MECH_WEIGHT["stride"]) if MECH_WEIGHT["shape"] > 0 else 0.0
    w = MECH_WEIGHT
    human = M.human_penalty(res, res.t[half]) if w.get("human", 0.0) > 0 else 0.0
    cost = min(2.9, 5.0 * band(v) + w["cot"] * min(cot, 10.0) + w["r"] * (1.0 - r_mean) + w["w"] * mech
               + w["shape"] * shape + w.get("human", 0.0) * human)
    return {"cost": cost, "t": t_end, "d": d, "v": v, "cot": cot, "R": r_mean, "mech": mech, "shape": shape,
            "human": human}


def perturbations(u: np.ndarray, sigma: float, n: int) -> np.ndarray:
    """``n`` copies of the unit coordinates ``u`` with independent normal perturbations of SD
    ``sigma`` (clipped to [0, 1]); the draw is seeded by ``u`` itself, so an evaluation is
    reproducible while different candidates see different perturbations."""
    rng = np.random.default_rng(np.frombuffer(np.asarray(u, np.float64).tobytes(), np.uint64))
    return np.clip(u + sigma * rng.standard_normal((n, len(u))), 0.0, 1.0)


def perturbed_runs(u: np.ndarray, body: str, duration: float, speed: float, sigma: float, n: int) -> list[dict]:
    """:func:`run_one` (default step) of each of the ``n`` :func:`perturbations` of ``u``."""
    return [run_one(dict(zip(NAMES, from_unit(up))), body, duration, speed=speed)
            for up in perturbations(u, sigma, n)]


def evaluate(args) -> tuple[float, list]:
    """Cost of the unit coordinates ``u``: the worst of its runs (module docstring), plus, with
    ``perturb = (sigma, n, weight)``, ``weight`` times the mean excess cost of ``n`` runs of
    perturbed copies (:func:`perturbations`; first body, first initial speed, default step):
    a walker that falls when its parameters move by ``sigma`` in unit coordinates costs more."""
    u, bodies, duration, robust_dt, speeds, weights, *rest = args
    perturb = rest[0] if rest else None
    set_space(rest[1] if len(rest) > 1 else "")
    MECH_WEIGHT.update(weights)
    values = dict(zip(NAMES, from_unit(u)))
    runs = []
    for b in bodies:
        for s in speeds:
            runs.append(run_one(values, b, duration, speed=s))
            if runs[-1]["cost"] >= 3.0:  # a fall: the worse case is known, skip the rest
                return max(r["cost"] for r in runs), runs
    if robust_dt:
        for b in bodies:
            runs.append(run_one(values, b, duration, dt=robust_dt))
    cost = max(r["cost"] for r in runs)
    if perturb and perturb[1] > 0 and cost < 3.0:
        sigma, n, weight = perturb
        pruns = perturbed_runs(u, bodies[0], duration, speeds[0], sigma, int(n))
        for r in pruns:
            r["perturbed"] = True
        runs += pruns
        cost += weight * float(np.mean([max(r["cost"] - cost, 0.0) for r in pruns]))
    return cost, runs


def add_cost_arguments(ap: argparse.ArgumentParser) -> None:
    """The options that define the cost (module docstring), shared by the search and
    ``studies.bound_check``."""
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--robust-dt", type=float, default=0.0, help="also require walking at this dt (s)")
    ap.add_argument("--robust-speeds", default="1.3", help="initial speeds (m/s), comma separated")
    ap.add_argument("--mech-weight", type=float, default=0.5, help="weight of the mechanism penalty m")
    ap.add_argument("--shape-weight", type=float, default=0.0,
                    help="weight of the stance-shape penalty (soleus peak, stance knee, stance fraction)")
    ap.add_argument("--r-weight", type=float, default=0.5, help="weight of 1 - R in a completed walk's cost")
    ap.add_argument("--cot-weight", type=float, default=0.1, help="weight of the COT in a completed walk's cost")
    ap.add_argument("--stride-range", default="1.0,1.25",
                    help="shape penalty: the stride time range (s), 'lo,hi', or 'none' for no stride term")
    ap.add_argument("--human-weight", type=float, default=0.0,
                    help="weight of the human-energetics penalty (neuromech.mechanisms.human_penalty)")
    ap.add_argument("--extra", default="",
                    help="also search these table parameters, NAME:LO:HI,... (bounds within the table's)")
    ap.add_argument("--perturb", type=float, default=0.0,
                    help="SD of the parameter perturbations (unit coordinates; 0: none)")
    ap.add_argument("--perturb-n", type=int, default=2, help="perturbed runs per evaluation")
    ap.add_argument("--perturb-weight", type=float, default=0.5, help="weight of their mean excess cost")


def cost_settings(args: argparse.Namespace) -> tuple[list[float], dict, tuple | None]:
    """(initial speeds, cost weights, perturbation (sigma, n, weight) or None) from the options
    of :func:`add_cost_arguments`."""
    stride = None if args.stride_range == "none" else tuple(float(v) for v in args.stride_range.split(","))
    weights = {"w": args.mech_weight, "shape": args.shape_weight, "r": args.r_weight, "cot": args.cot_weight,
               "stride": stride, "human": args.human_weight}
    if args.perturb < 0 or args.perturb_n < 0 or args.perturb_weight < 0:
        raise ValueError(f"--perturb, --perturb-n, --perturb-weight must be >= 0, got {args.perturb}, "
                         f"{args.perturb_n}, {args.perturb_weight}")
    perturb = (args.perturb, args.perturb_n, args.perturb_weight) if args.perturb > 0 else None
    return [float(s) for s in args.robust_speeds.split(",")], weights, perturb


def main(argv: list[str] | None = None) -> int:
    import cma

    ap = argparse.ArgumentParser(prog="python -m studies.walk_search", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="run folder (checkpoint, best.json, log)")
    ap.add_argument("--bodies", default="nominal,p01")
    ap.add_argument("--evals", type=int, default=20000)
    ap.add_argument("--sigma", type=float, default=0.15)
    ap.add_argument("--popsize", type=int, default=16)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--start", default=None, help="JSON {name: value} start (default: nominal)")
    ap.add_argument("--target", type=float, default=0.0, help="stop once the best cost is at or below this")
    add_cost_arguments(ap)
    ap.add_argument("--resume", action="store_true")
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:  # a usage error (2) or --help (0)
        return int(e.code or 0)
    try:
        speeds, weights, perturb = cost_settings(args)
        set_space(args.extra)
    except ValueError as e:
        print(f"{ap.prog}: error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bodies = args.bodies.split(",")
    ckpt = out / "checkpoint.pkl"
    if args.resume and ckpt.exists():
        es, best, *bounds = pickle.loads(ckpt.read_bytes())
        if not bounds:
            print(f"{ap.prog}: warning: {ckpt} records no bounds (written before they were recorded): if "
                  "they changed since this search started, its CMA state is read on the new ones", file=sys.stderr)
        changed = changed_bounds(*bounds) if bounds else None
        if changed:  # the CMA state is in unit coordinates of the bounds it was started with
            print(f"{ap.prog}: error: {ckpt}: the bounds of {', '.join(changed)} changed since this search "
                  f"started; its CMA state would be read on the new ones. Start a new search from its "
                  f"best.json (--start) instead", file=sys.stderr)
            return 2
        print(f"resumed at {es.countevals} evaluations, best cost {best['cost']:.4f}", flush=True)
    else:
        p0 = nominal_params()
        if args.start:
            p0 = with_values(p0, {k: v for k, v in json.loads(Path(args.start).read_text()).items()
                                  if k in PARAM_NAMES})
        u0 = to_unit(np.array([p0[PARAM_NAMES.index(n)] for n in NAMES]))
        es = cma.CMAEvolutionStrategy(u0, args.sigma, {"bounds": [0, 1], "popsize": args.popsize,
                                                       "seed": args.seed, "verbose": -9})
        best = {"cost": math.inf}
    from multiprocessing import get_context

    t0 = time.time()
    with get_context("spawn").Pool(args.workers) as pool:
        while es.countevals < args.evals and not es.stop() and best["cost"] > args.target:
            U = es.ask()
            res = pool.map(evaluate, [(u, bodies, args.duration, args.robust_dt, speeds, weights, perturb,
                                       args.extra) for u in U])
            costs = [c for c, _ in res]
            es.tell(U, costs)
            i = int(np.argmin(costs))
            if costs[i] < best["cost"]:
                best = {"cost": costs[i], "runs": res[i][1],
                        "values": dict(zip(NAMES, map(float, from_unit(U[i]))))}
                (out / "best.json").write_text(json.dumps(best, indent=1))
            ckpt.write_bytes(pickle.dumps((es, best, LO.tolist(), HI.tolist())))
            walked = sum(c < 3.0 for c in costs)
            line = (f"evals {es.countevals:6d} gen best {costs[i]:.3f} overall {best['cost']:.3f} "
                    f"walkers {walked}/{len(costs)} t {max(r[1][0].get('t', 0) for r in res):5.2f} "
                    f"run {res[i][1][0]} elapsed {time.time() - t0:.0f}s")
            print(line, flush=True)
            with open(out / "log.txt", "a") as f:
                f.write(line + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


def scale_values(values: dict, body_from: str, body_to: str) -> dict:
    """Optimisation parameters of a walker found for ``body_from`` scaled to ``body_to`` by
    dimensional analysis (mass m, standing hip height L, g fixed): forces and linear stiffnesses
    k ~ m g / L (tendons), APF F_max ~ m g, APF l_opt ~ L, ligament (N m/rad) ~ m g L; the stance
    HAT gains drive muscles whose torque capacity does not scale, so ~ m L; the swing thigh gains
    likewise ~ m L^2 (the leg's inertia); the swing ankle PD (N m/rad) ~ m L^2; angles and the
    soleus reflex gains (on normalised signals) unchanged.  A starting point, not a result."""
    from eom.params import standing_hip_height, total_mass

    def ml(body):
        P = dict(zip(PARAM_NAMES, nominal_params(_body(body))))
        return total_mass(P), standing_hip_height(P)

    (m0, l0), (m1, l1) = ml(body_from), ml(body_to)
    rm, rl = m1 / m0, l1 / l0
    out = dict(values)
    for name, v in values.items():
        if name.endswith("_k") and name != "lig_k":
            f = rm / rl
        elif name == "APF_f_max":
            f = rm
        elif name == "APF_l_opt":
            f = rl
        elif name == "lig_k":
            f = rm * rl
        elif name in ("hat_Kp", "hat_Kd"):
            f = rm * rl
        elif name in ("thigh_Kp", "thigh_Kd", "ankle_Kp"):
            f = rm * rl * rl
        else:
            f = 1.0
        spec = SPECS[OPTIMISED.index(name)]
        out[name] = float(np.clip(v * f, spec.lower, spec.upper))
    return out
