"""Independent forward dynamics of the planar 7-segment body in OpenSim (Simbody).

Standalone script, run in a subprocess by ``tests/test_opensim_oracle.py``: the ``opensim``
pip package ships its own libcasadi, which cannot live in one process with the ``casadi``
pip package, so this file imports only ``opensim``, ``numpy``, ``json`` and the casadi-free
:mod:`neuromech.opensim_export` (never casadi or anything of ``eom`` that pulls it in).

Usage::

    python tests/opensim_oracle.py [request.json]     # request on stdin if no file

Request (JSON)::

    {"params": {name: value, ...},          # every name of eom.params.BODY_PARAM_NAMES
     "cases": [{"q": [9], "qd": [9], "tau": [6], "fext": [8]}, ...]}

with the coordinates, torques and contact forces ordered and signed as in
``eom/derive.py``.  Reply (JSON on stdout)::

    {"opensim_version": str,
     "cases": [{"qdd": [9],              # our generalized accelerations
                "com_pos": [14], "com_vel": [14], "com_acc": [14],   # segment COMs, world
                "angle": [7], "omega": [7], "alpha": [7]},           # segment rotation
               ...]}

Segments in the order hat, thigh_r, shank_r, foot_r, thigh_l, shank_l, foot_l.

OpenSim model: the ``.osim`` that :mod:`neuromech.opensim_export` writes (ground ->
PlanarJoint -> HAT whose origin is the hip joint; PinJoints at hips, knees and ankles), loaded
from a temporary file, so this oracle also checks the exported model.  Coordinate map
(``neuromech.opensim_export.COORD_MAP``)::

    pelvis_tilt = -pitch, x = x, y = y, hip/knee/ankle pins = +hip/+knee/+ankle

Joint torques are CoordinateActuators (optimal force 1) whose actuation is overridden
with the torque times the same sign; contact forces are PrescribedForces on the feet at
the heel/ball station (foot frame), with the force given in ground.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import opensim as osim

from neuromech.opensim_export import COORD_MAP as _EXPORT_MAP
from neuromech.opensim_export import SEGMENTS, write_model

#: (OpenSim coordinate name, our coordinate index, sign): value_opensim = sign * ours
COORD_MAP = tuple((name, idx, sign) for name, idx, sign, _ in _EXPORT_MAP)
#: (actuated OpenSim coordinate, index in tau, sign)
TAU_MAP = tuple((name, idx - 3, sign) for name, idx, sign in COORD_MAP[3:])


def _v3(x: float, y: float, z: float = 0.0) -> osim.Vec3:
    return osim.Vec3(float(x), float(y), float(z))


def build_model(P: dict[str, float], fext: np.ndarray) -> tuple[osim.Model, dict, dict]:
    """The exported OpenSim model for parameters ``P``, plus constant contact forces ``fext``
    (8,) and one actuator per joint coordinate."""
    with tempfile.TemporaryDirectory() as tmp:
        model = osim.Model(str(write_model(P, Path(tmp) / "planar7.osim")))
    bodies = {s: model.updBodySet().get(s) for s in SEGMENTS}
    fidx = 0
    for side in ("r", "l"):
        ft = bodies[f"foot_{side}"]
        for pt in ("heel", "ball"):
            pf = osim.PrescribedForce(f"{pt}_{side}_force", ft)
            pf.setPointIsInGlobalFrame(False)
            pf.setForceIsInGlobalFrame(True)
            pf.setPointFunctions(osim.Constant(P[f"{pt}_x"]), osim.Constant(P[f"{pt}_y"]),
                                 osim.Constant(0.0))
            pf.setForceFunctions(osim.Constant(float(fext[fidx])), osim.Constant(float(fext[fidx + 1])),
                                 osim.Constant(0.0))
            fidx += 2
            model.addForce(pf)
    actuators = {}
    for name, _, _ in TAU_MAP:
        act = osim.CoordinateActuator(name)
        act.setName(f"act_{name}")
        act.setOptimalForce(1.0)
        act.setMinControl(-np.inf)
        act.setMaxControl(np.inf)
        model.addForce(act)
        actuators[name] = act
    return model, bodies, actuators


def solve_case(P: dict[str, float], case: dict) -> dict:
    q, qd = np.asarray(case["q"], float), np.asarray(case["qd"], float)
    tau, fext = np.asarray(case["tau"], float), np.asarray(case["fext"], float)
    model, bodies, actuators = build_model(P, fext)
    state = model.initSystem()
    cs = model.getCoordinateSet()
    for name, idx, sign in COORD_MAP:
        c = cs.get(name)
        c.setClamped(state, False)
        c.setLocked(state, False)
        c.setValue(state, sign * q[idx], False)
        c.setSpeedValue(state, sign * qd[idx])
    for name, idx, sign in TAU_MAP:
        act = osim.CoordinateActuator.safeDownCast(model.getForceSet().get(f"act_{name}"))
        act.overrideActuation(state, True)
        act.setOverrideActuation(state, sign * tau[idx])
    model.realizeAcceleration(state)
    qdd = np.empty(9)
    for name, idx, sign in COORD_MAP:
        qdd[idx] = sign * cs.get(name).getAccelerationValue(state)
    out = {"qdd": qdd.tolist(), "com_pos": [], "com_vel": [], "com_acc": [],
           "angle": [], "omega": [], "alpha": []}
    for seg in SEGMENTS:
        b = bodies[seg]
        com = b.getMassCenter()
        p = b.findStationLocationInGround(state, com)
        v = b.findStationVelocityInGround(state, com)
        a = b.findStationAccelerationInGround(state, com)
        out["com_pos"] += [p.get(0), p.get(1)]
        out["com_vel"] += [v.get(0), v.get(1)]
        out["com_acc"] += [a.get(0), a.get(1)]
        R = b.getTransformInGround(state).R()
        out["angle"].append(float(np.arctan2(R.get(1, 0), R.get(0, 0))))
        out["omega"].append(b.getAngularVelocityInGround(state).get(2))
        out["alpha"].append(b.getAngularAccelerationInGround(state).get(2))
    return out


def main(argv: list[str]) -> int:
    text = open(argv[1]).read() if len(argv) > 1 else sys.stdin.read()
    req = json.loads(text)
    P = {k: float(v) for k, v in req["params"].items()}
    osim.Logger.setLevelString("error")
    reply = {"opensim_version": osim.__version__,
             "cases": [solve_case(P, c) for c in req["cases"]]}
    json.dump(reply, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
