"""The walk search's cost as it was before the search moved into optim/ (a frozen copy of
``studies/walk_search.py`` at commit e6cd5ca: unit coordinates, ``run_one``, ``perturbations`` and
``evaluate``), kept only as the oracle of ``tests/test_walk_search_cost.py``: the cost description
of ``optim.cost.walk_search_cost`` must give the same cost.  Not for use elsewhere; do not edit.
"""

from __future__ import annotations

import numpy as np

from neuromech import mechanisms as M
from neuromech.params import ALL_PARAMS, OPTIMISED, PARAM_NAMES, nominal_params, with_values

SPECS = [s for s in ALL_PARAMS if s.name in OPTIMISED]
LOG = np.array([s.lower > 0 and s.upper / s.lower >= 10 for s in SPECS])
LO = np.array([s.lower for s in SPECS], float)
HI = np.array([s.upper for s in SPECS], float)
BAND = (1.2, 1.35)


def to_unit(values: np.ndarray) -> np.ndarray:
    v = np.asarray(values, float)
    with np.errstate(divide="ignore", invalid="ignore"):  # the log branch is used only where LO > 0
        return np.where(LOG, np.log(np.clip(v, LO, HI) / LO) / np.log(HI / LO), (v - LO) / (HI - LO))


def from_unit(u: np.ndarray) -> np.ndarray:
    u = np.clip(np.asarray(u, float), 0.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(LOG, LO * np.exp(u * np.log(HI / LO)), LO + u * (HI - LO))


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
    cost = min(2.9, 5.0 * band(v) + w["cot"] * min(cot, 10.0) + w["r"] * (1.0 - r_mean) + w["w"] * mech
               + w["shape"] * shape)
    return {"cost": cost, "t": t_end, "d": d, "v": v, "cot": cot, "R": r_mean, "mech": mech, "shape": shape}


def perturbations(u: np.ndarray, sigma: float, n: int) -> np.ndarray:
    """``n`` copies of the unit coordinates ``u`` with independent normal perturbations of SD
    ``sigma`` (clipped to [0, 1]); the draw is seeded by ``u`` itself, so an evaluation is
    reproducible while different candidates see different perturbations."""
    rng = np.random.default_rng(np.frombuffer(np.asarray(u, np.float64).tobytes(), np.uint64))
    return np.clip(u + sigma * rng.standard_normal((n, len(u))), 0.0, 1.0)


def perturbed_runs(u: np.ndarray, body: str, duration: float, speed: float, sigma: float, n: int) -> list[dict]:
    """:func:`run_one` (default step) of each of the ``n`` :func:`perturbations` of ``u``."""
    return [run_one(dict(zip(OPTIMISED, from_unit(up))), body, duration, speed=speed)
            for up in perturbations(u, sigma, n)]


def evaluate(args) -> tuple[float, list]:
    """Cost of the unit coordinates ``u``: the worst of its runs (module docstring), plus, with
    ``perturb = (sigma, n, weight)``, ``weight`` times the mean excess cost of ``n`` runs of
    perturbed copies (:func:`perturbations`; first body, first initial speed, default step):
    a walker that falls when its parameters move by ``sigma`` in unit coordinates costs more."""
    u, bodies, duration, robust_dt, speeds, weights, *rest = args
    perturb = rest[0] if rest else None
    MECH_WEIGHT.update(weights)
    values = dict(zip(OPTIMISED, from_unit(u)))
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
