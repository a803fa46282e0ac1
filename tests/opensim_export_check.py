"""Load the files of :mod:`neuromech.opensim_export` with the ``opensim`` package.

Standalone script, run in a subprocess by ``tests/test_opensim_export.py`` (OpenSim's bundled
libcasadi cannot share a process with the ``casadi`` package; this file imports ``opensim``,
``numpy``, ``json`` and the casadi-free :mod:`neuromech.opensim_export` only).

Usage::

    python tests/opensim_export_check.py request.json reply.json

(the reply goes to a file: OpenSim's tools print to stdout)

Request: ``{"dir": folder, "name": stem, "tasks": [...]}`` with tasks

* ``"replay"``: set every row of ``NAME.mot`` and report per row the segment COM positions
  (14: x, y of each segment), segment angles (7, counter-clockwise) and the heel/ball markers
  (8), all in ground;
* ``"id_tool"``: run ``NAME_id_setup.xml`` and return its output columns;
* ``{"id_solver": {"t": [...], "q": [[9]...], "u": [[9]...], "udot": [[9]...]}}``: with the
  ExternalLoads of ``NAME_grf.xml`` added to the model, OpenSim's InverseDynamicsSolver at the
  given times, coordinates, speeds and accelerations (OpenSim coordinate order and units: rad,
  m); returns the generalized forces per coordinate name.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import opensim as osim

from neuromech.opensim_export import OPENSIM_COORDINATES, SEGMENTS

MARKERS = ("heel_r", "ball_r", "heel_l", "ball_l")


def _read_table(path: Path) -> tuple[list[str], np.ndarray]:
    lines = path.read_text().splitlines()
    i = lines.index("endheader")
    return lines[i + 1].split(), np.atleast_2d(np.loadtxt(lines[i + 2:]))


def replay(model_path: Path, mot: Path) -> dict:
    model = osim.Model(str(model_path))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    labels, data = _read_table(mot)
    coords = [(cs.get(n), labels.index(n), cs.get(n).getMotionType() == 1) for n in OPENSIM_COORDINATES]
    bodies = [model.getBodySet().get(s) for s in SEGMENTS]
    markers = [model.getMarkerSet().get(m) for m in MARKERS]
    out = {"t": data[:, 0].tolist(), "com_pos": [], "angle": [], "markers": []}
    for row in data:
        for c, col, rot in coords:
            c.setValue(state, float(np.radians(row[col]) if rot else row[col]), False)
        model.realizePosition(state)
        pos, ang = [], []
        for b in bodies:
            p = b.findStationLocationInGround(state, b.getMassCenter())
            pos += [p.get(0), p.get(1)]
            R = b.getTransformInGround(state).R()
            ang.append(float(np.arctan2(R.get(1, 0), R.get(0, 0))))
        mk = []
        for m in markers:
            p = m.getLocationInGround(state)
            mk += [p.get(0), p.get(1)]
        out["com_pos"].append(pos)
        out["angle"].append(ang)
        out["markers"].append(mk)
    return out


def id_tool(setup: Path) -> dict:
    tool = osim.InverseDynamicsTool(str(setup))
    if not tool.run():
        raise RuntimeError("InverseDynamicsTool failed")
    out = Path(tool.getResultsDir()) / tool.getOutputGenForceFileName()
    labels, data = _read_table(out if out.is_absolute() else setup.parent / out)
    return {k: data[:, i].tolist() for i, k in enumerate(labels)}


def id_solver(model_path: Path, loads_xml: Path, req: dict) -> dict:
    model = osim.Model(str(model_path))
    model.addModelComponent(osim.ExternalLoads(str(loads_xml), True))  # reads its datafile on connect
    state = model.initSystem()
    cs = model.getCoordinateSet()
    coords = [cs.get(n) for n in OPENSIM_COORDINATES]
    # index of each coordinate in the state's mobilities (Simbody's tree order)
    for k, c in enumerate(coords):
        c.setSpeedValue(state, float(k + 1))
    u = state.getU()
    order = [int(round(u.get(i))) - 1 for i in range(u.size())]  # mobility i -> coordinate order[i]
    solver = osim.InverseDynamicsSolver(model)
    res = {n: [] for n in OPENSIM_COORDINATES}
    for t, q, qd, qdd in zip(req["t"], req["q"], req["u"], req["udot"], strict=True):
        state.setTime(float(t))
        for k, c in enumerate(coords):
            c.setValue(state, float(q[k]), False)
            c.setSpeedValue(state, float(qd[k]))
        model.realizeVelocity(state)
        udot = osim.Vector(len(order), 0.0)
        for i, k in enumerate(order):
            udot.set(i, float(qdd[k]))
        gen = solver.solve(state, udot)
        for i, k in enumerate(order):
            res[OPENSIM_COORDINATES[k]].append(gen.get(i))
    return res


def main(argv: list[str]) -> int:
    req = json.loads(Path(argv[1]).read_text())
    folder, name = Path(req["dir"]).resolve(), req["name"]
    osim.Logger.setLevelString("error")
    os.chdir(folder)  # OpenSim resolves the data file of an ExternalLoads against the cwd
    reply = {"opensim_version": osim.__version__}
    for task in req["tasks"]:
        if task == "replay":
            reply["replay"] = replay(folder / f"{name}.osim", folder / f"{name}.mot")
        elif task == "id_tool":
            reply["id_tool"] = id_tool(folder / f"{name}_id_setup.xml")
        elif isinstance(task, dict) and "id_solver" in task:
            reply["id_solver"] = id_solver(folder / f"{name}.osim", folder / f"{name}_grf.xml", task["id_solver"])
        else:
            raise ValueError(f"unknown task {task!r}")
    Path(argv[2]).write_text(json.dumps(reply))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
