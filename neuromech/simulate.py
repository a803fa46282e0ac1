"""Run the compiled walker: initial state, chunked simulation with fall detection, records.

``simulate(p, duration)`` runs compiled chunks (:func:`neuromech.walker.load_walker`) and
checks, between chunks only, whether the walker fell: hip lower than ``FALL_HIP_FRACTION``
of its standing height, |HAT pitch| beyond ``FALL_PITCH``, a non-finite state or a runaway
velocity.  A blow-up ends the run as a fall with its time and cause; it never raises.

Command line::

    python -m neuromech.simulate --participant 1 --params FILE --duration 20 --out DIR
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from eom.params import standing_hip_height
from neuromech import mtu, muscle
from neuromech.params import PARAM_NAMES, nominal_params, validate
from neuromech.walker import LEG_Q, LEGS, SimConfig, load_walker, output_layout, state_layout

FALL_HIP_FRACTION = 0.6
FALL_PITCH = math.radians(60.0)
RUNAWAY_SPEED = 50.0  # m/s or rad/s


@dataclass
class SimResult:
    """Recorded samples (``t``, states ``X`` [n x nx], outputs ``Y`` [n x ny]) and outcome."""

    t: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    fell: bool
    cause: str
    t_end: float
    cfg: SimConfig
    p: np.ndarray
    x_names: list[str] = field(default_factory=list)
    y_names: list[str] = field(default_factory=list)

    def x(self, name: str) -> np.ndarray:
        return self.X[:, self.x_names.index(name)]

    def y(self, name: str) -> np.ndarray:
        return self.Y[:, self.y_names.index(name)]


def _winter_pose(pct: float) -> tuple[np.ndarray, np.ndarray]:
    """Winter (1991) hip, knee, ankle angles (rad) and rates (rad per % cycle) at ``pct``."""
    from neuromech.reference_data import load_reference

    ref = load_reference("winter1991")
    g = np.asarray(ref.gait_cycle_pct, float)
    ang, rate = [], []
    for name in ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg"):
        m = np.radians(np.asarray(ref.mean[name], float))
        ang.append(np.interp(pct % 100, g, m))
        rate.append(np.interp(pct % 100, g, np.gradient(m, g)))
    return np.array(ang), np.array(rate)


def initial_state(p: np.ndarray, cfg: SimConfig, speed: float = 1.3, stride_time: float = 1.14,
                  joint_rates: float = 1.0) -> np.ndarray:
    """A start at right heel strike: joint angles and rates from Winter's data (right leg at
    0 %, left at 50 %; hip angles + HAT pitch, so the thighs keep Winter's orientation in the
    world; the left ankle adjusted so its ball is level with the right heel), HAT
    at its reference pitch, right heel and left ball pressed in by half the static penetration,
    forward speed ``speed`` (m/s), joint rates ``joint_rates`` x Winter's; right leg in late
    swing (its heel-strike events fire on touch-down), left leg in push-off; muscles at
    isometric equilibrium with pre-stimulation."""
    from eom.body import load_body
    from eom.params import N_BODY_PARAMS
    from neuromech.walker import _hill_params

    L = state_layout(cfg)
    x = np.zeros(L.size)
    P = dict(zip(PARAM_NAMES, p))
    q = np.zeros(9)
    qd = np.zeros(9)
    q[2] = P["hat_ref"]
    for leg, pct in (("r", 0.0), ("l", 50.0)):
        a, r = _winter_pose(pct)
        # Winter's trunk is close to vertical, ours leans forward by hat_ref: keep his thigh
        # orientation in the world (hip + pitch), else both legs are rotated back by hat_ref
        # and the trailing foot hangs ~7 cm above the ground at the double-support start
        a = a + np.array([q[2], 0.0, 0.0])
        q[LEG_Q[leg]] = a
        qd[LEG_Q[leg]] = joint_rates * r * 100.0 / stride_time
    body = load_body()
    pb = p[:N_BODY_PARAMS]

    def contacts(q_, qd_):
        return (np.array(v).ravel() for v in body["contact_points"](q_, qd_, pb))

    # trailing (left) ankle such that its ball is level with the leading (right) heel
    lo, hi = -0.6, 0.6
    for _ in range(60):
        q[8] = 0.5 * (lo + hi)
        cpos, _ = contacts(q, qd)
        # dorsiflexion (+) lifts the ball: a ball above the heel needs a smaller ankle angle
        lo, hi = (lo, q[8]) if cpos[7] > cpos[1] else (q[8], hi)
    # both points a little into the ground (about the static penetration under body weight)
    cpos, _ = contacts(q, qd)
    q[1] = -cpos[1] - 0.5 / (2.0 * P["contact_ky_bw"])  # static penetration, two points: 1/(2 k_bw)
    # forward speed ``speed`` with the trailing ball at rest: its velocity is speed + s c, where
    # c is what the joint (and pitch) rates contribute, so scale those rates by s = -speed / c
    # (Winter's rates at a stride time matching this speed on this body)
    qd[0] = 0.0
    _, cvel = contacts(q, qd)
    if cvel[6] < -1e-6:
        qd[2:] *= -speed / cvel[6]
    qd[0] = speed
    cpos, cvel = contacts(q, qd)
    x[L["q"]], x[L["qd"]] = q, qd
    # ankle, knee, hip state, swing-flexed flag, time in the knee state (s)
    fsm_init = {"r": (3.0, 4.0, 2.0, 1.0, 1.0), "l": (2.0, 2.0, 1.0, 0.0, 1.0)}
    for li, leg in enumerate(LEGS):
        x[L[f"fsm_{leg}"]] = fsm_init[leg]
        # loaded flag, unloaded time, swing time (the right foot is in late swing)
        x[L[f"loaded_{leg}"]] = (1.0, 0.0, 0.0) if leg == "l" else (0.0, 1.0, 1.0)
        x[L[f"anchor_{leg}"]] = cpos[4 * li: 4 * li + 4: 2]
        ang = q[LEG_Q[leg]]
        lce, act = [], []
        for u in mtu.HILL:
            hp = _hill_params(u.name, P)
            lce.append(_isometric_lce(hp, P["prestim"], float(mtu.hill_mtu_length(u, ang, P))))
            act.append(P["prestim"])
            if u.name == "APF":  # steady soleus feedback histories: force and length now, no velocity
                _, f0 = muscle.fibre_velocity(lce[-1], act[-1], float(mtu.hill_mtu_length(u, ang, P)), hp)
                x[L[f"buf_apf_F_{leg}"]] = float(f0)
                x[L[f"buf_apf_l_{leg}"]] = lce[-1]
        x[L[f"lce_{leg}"]], x[L[f"act_{leg}"]] = lce, act
        # the trailing leg's gastrocnemius (knee state 2) is engaged, locked where it stands
        if leg == "l":
            k = [u.name for u in mtu.CLUTCH].index("AKP")
            x[L[f"cmode_{leg}"].start + k] = 1.0
            x[L[f"clock_{leg}"].start + k] = float(mtu.length_change(mtu.CLUTCH[k], ang, P))
    # steady delay histories
    for leg in LEGS:
        hip = q[LEG_Q[leg]][0]
        x[L[f"buf_thigh_{leg}"]] = hip - q[2]
        x[L[f"buf_thigh_rate_{leg}"]] = qd[LEG_Q[leg]][0] - qd[2]
    x[L["buf_pitch"]] = q[2]
    return x


def _isometric_lce(hp, act: float, l_mtu: float) -> float:
    """Fibre length at which the unit is in isometric equilibrium (bisection on v_ce)."""
    lo, hi = 0.2 * hp.l_opt, min(2.0 * hp.l_opt, l_mtu - 1e-6)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        v, _ = muscle.fibre_velocity(mid, act, l_mtu, hp)
        if float(v) > 0:  # fibre would lengthen: tendon force too high -> longer fibre
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _fall_check(t: np.ndarray, X: np.ndarray, L, stand_height: float) -> tuple[int, str] | None:
    """Index of the first sample that counts as a fall, and why; None if none does."""
    q, qd = X[:, L["q"]], X[:, L["qd"]]
    finite = np.all(np.isfinite(X), axis=1)
    checks = (
        (~finite, "numerical blow-up (non-finite state)"),
        (np.any(np.abs(qd) > RUNAWAY_SPEED, axis=1) & finite, "runaway velocity"),
        (q[:, 1] < FALL_HIP_FRACTION * stand_height, "hip too low"),
        (np.abs(q[:, 2]) > FALL_PITCH, "HAT pitch beyond 60 deg"),
    )
    first = None
    for mask, why in checks:
        idx = np.flatnonzero(mask)
        if idx.size and (first is None or idx[0] < first[0]):
            first = (int(idx[0]), why)
    return first


def simulate(p: np.ndarray, duration: float = 20.0, cfg: SimConfig | None = None,
             x0: np.ndarray | None = None, backend: str = "auto") -> SimResult:
    """Simulate ``duration`` seconds (or until a fall) with parameters ``p``."""
    p = validate(p)
    cfg = cfg or SimConfig()
    if not (0 < duration <= 3600):
        raise ValueError(f"duration = {duration} s is outside the allowed range (0, 3600] s")
    fns = load_walker(cfg, backend)
    chunk = fns["chunk"]
    L = state_layout(cfg)
    x = initial_state(p, cfg) if x0 is None else np.asarray(x0, float)
    if x.shape != (L.size,):
        raise ValueError(f"x0 must have shape ({L.size},), got {x.shape}")
    stand = standing_hip_height(dict(zip(PARAM_NAMES, p)))
    t_chunk = cfg.record_dt * cfg.n_record
    n_chunks = int(math.ceil(duration / t_chunk - 1e-9))
    Xs, Ys = [x[None, :]], []
    y0 = np.array(fns["outputs"](x, p)).ravel()
    Ys.append(y0[None, :])
    fell, cause, t_end = False, "completed", duration
    with np.errstate(all="ignore"):
        for _ in range(n_chunks):
            Xc, Yc = chunk(x, p)
            Xc, Yc = np.array(Xc).T, np.array(Yc).T
            tc = Xc[:, L["time"].start]
            hit = _fall_check(tc, Xc, L, stand)
            if hit is not None:
                i, cause = hit
                Xs.append(Xc[: i + 1])
                Ys.append(Yc[: i + 1])
                fell = True
                t_end = float(Xs[-2][-1, L["time"].start] + (i + 1) * cfg.record_dt)
                break
            Xs.append(Xc)
            Ys.append(Yc)
            x = Xc[-1]
    X, Y = np.vstack(Xs), np.vstack(Ys)
    t = np.arange(X.shape[0]) * cfg.record_dt
    keep = t <= duration + 1e-9
    return SimResult(t=t[keep], X=X[keep], Y=Y[keep], fell=fell, cause=cause, t_end=min(t_end, duration),
                     cfg=cfg, p=p, x_names=state_layout(cfg).element_names, y_names=output_layout().element_names)


def load_params(path: str | Path | None, body: np.ndarray | None = None) -> np.ndarray:
    """Parameters: nominal (with ``body`` segments), overridden by a JSON file
    ``{"name": value, ...}``; unknown names and out-of-bounds values raise ValueError."""
    from neuromech.params import with_values

    p = nominal_params(body)
    if path is not None:
        values = json.loads(Path(path).read_text())
        if not isinstance(values, dict):
            raise ValueError(f"{path}: expected a JSON object of parameter names to values")
        p = with_values(p, values)
    return validate(p)


def main(argv: list[str] | None = None) -> None:
    from eom.participant import body_params, load_participant, participant_file

    ap = argparse.ArgumentParser(prog="python -m neuromech.simulate", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--participant", default="1", help="shipped participant number or name (1, WBDS01) or a TOML file")
    ap.add_argument("--params", default=None, help="JSON {name: value} overriding the nominal parameters")
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time, s")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--plot", action="store_true", help="also write run.png (angles, GRF, pitch)")
    ap.add_argument("--dt", type=float, default=SimConfig.dt, help="integrator step, s (delays must be multiples)")
    ap.add_argument("--record-every", type=int, default=SimConfig.substeps, help="steps per recorded sample")
    args = ap.parse_args(argv)
    try:
        cfg = SimConfig(dt=args.dt, substeps=args.record_every)
        src = Path(args.participant) if args.participant.endswith(".toml") else participant_file(args.participant)
        part = load_participant(src)
        p = load_params(args.params, body_params(part))
    except (ValueError, FileNotFoundError) as e:
        ap.error(str(e))
    res = simulate(p, args.duration, cfg)
    from neuromech.report import plot_run, write_outputs

    summary = write_outputs(res, Path(args.out), part)
    if args.plot:
        plot_run(res, Path(args.out) / "run.png")
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
