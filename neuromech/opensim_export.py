"""Export a participant's body, a simulated walk and its ground reaction forces for OpenSim.

Writes, into an output folder (``NAME`` = ``--name``, default ``walker``):

* ``NAME.osim`` -- the planar 7-segment body as an OpenSim 4 model: the same segments,
  masses, COMs, inertias and joints (:mod:`eom.derive`); a ``PlanarJoint`` between ground and
  the HAT (whose origin is the hip joint), ``PinJoint`` s at hips, knees and ankles, and
  markers at the joints, shoulder, heels and balls;
* ``NAME.mot`` -- the simulated motion (coordinates; rotations in degrees, ``inDegrees=yes``);
* ``NAME_grf.sto`` -- the ground reaction force of each foot: force, point of application and
  (zero) free torque, in ground;
* ``NAME_grf.xml`` -- the ``ExternalLoads`` that bind those columns to ``foot_r``/``foot_l``;
* ``NAME_id_setup.xml`` -- an ``InverseDynamicsTool`` setup running inverse dynamics on the
  three files (no filtering), writing ``NAME_id.sto``.

All XML is written with :mod:`xml.etree.ElementTree`: this module imports neither ``opensim``
nor ``casadi`` (the command line imports the simulator lazily), so it also runs inside an
``opensim`` process (OpenSim's bundled libcasadi clashes with the ``casadi`` package).

Coordinates (OpenSim name, ours, sign)
--------------------------------------
=================  =============  ====  =============================================
OpenSim            ours           sign  note
=================  =============  ====  =============================================
``pelvis_tilt``    ``pitch``      -1    PlanarJoint rotation about +z (counter-clockwise;
                                        + = trunk leaning *back*, OpenSim's usual sign)
``x``              ``x``          +1    hip joint, forward (m)
``y``              ``y``          +1    hip joint, up (m)
``hip_r`` ...      ``hip_r`` ...  +1    hip flexion +
``knee_r`` ...     ``knee_r``     +1    knee flexion + (the knee joint frames are turned
                                        180 deg about x, so the pin axis is -z)
``ankle_r`` ...    ``ankle_r``    +1    dorsiflexion +
=================  =============  ====  =============================================

Only the HAT rotation cannot keep our sign: a ``PlanarJoint`` rotates about its frames' z
and translates along their x and y, and turning z round would turn x or y round too.
Inverse dynamics (``NAME_id.sto``) therefore gives ``hip_r_moment`` ... ``ankle_l_moment`` =
our ``tau_hip_r`` ... ``tau_ankle_l`` directly, and residual loads ``x_force``,
``y_force``, ``pelvis_tilt_moment`` on the floating base.

Ground reaction forces
----------------------
Per foot, the resultant ``F = F_heel + F_ball`` of the recorded heel and ball forces
(``grf_*`` outputs of :func:`neuromech.walker.output_layout`), applied at the point where its
line of action crosses the floor ``y = 0`` (the centre of pressure of a force plate), so that
with zero free torque it has the moment of the two point forces about every point:
``p_x = sum(x_i Fy_i - y_i Fx_i) / Fy``.  While a foot carries less than ``COP_MIN_FY`` the
point is interpolated between its neighbouring loaded values (held at the ends), so it stays
continuous for OpenSim's splines; the force there is (at most ``COP_MIN_FY``) applied on the
same line of action (the point of that line nearest to the interpolated one).

The recorded forces are those of the contact laws at the state of each sample.  The walker's
step takes them linearly implicitly, ``(M + dt D) qdd = F``, i.e. the contact forces it
integrates differ from the recorded ones by ``-dt (c + dt k) J qdd`` (a few N in stance, more
at impacts; see ``tests/test_opensim_export.py`` for the measured effect on the torques).

Command line::

    python -m neuromech.opensim_export --participant 1 --params FILE --duration D --out DIR
"""

from __future__ import annotations

import math
import re
import sys
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from eom.params import BODY_PARAM_NAMES, N_BODY_PARAMS

OPENSIM_DOCUMENT_VERSION = "40000"
SEGMENTS: tuple[str, ...] = ("hat", "thigh_r", "shank_r", "foot_r", "thigh_l", "shank_l", "foot_l")
#: our coordinate order (eom.derive.COORDINATES)
OUR_COORDINATES: tuple[str, ...] = ("x", "y", "pitch", "hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l")
#: (OpenSim coordinate, index in our q, sign, rotational): value_opensim = sign * ours
COORD_MAP: tuple[tuple[str, int, float, bool], ...] = (
    ("pelvis_tilt", 2, -1.0, True), ("x", 0, 1.0, False), ("y", 1, 1.0, False),
    ("hip_r", 3, 1.0, True), ("knee_r", 4, 1.0, True), ("ankle_r", 5, 1.0, True),
    ("hip_l", 6, 1.0, True), ("knee_l", 7, 1.0, True), ("ankle_l", 8, 1.0, True),
)
#: OpenSim coordinate order in the PlanarJoint and in the files
OPENSIM_COORDINATES: tuple[str, ...] = tuple(c[0] for c in COORD_MAP)
#: (OpenSim joint name, index of its coordinate in our tau)
JOINT_TAU = (("hip_r", 0), ("knee_r", 1), ("ankle_r", 2), ("hip_l", 3), ("knee_l", 4), ("ankle_l", 5))
#: a foot carrying less vertical force (N) has its point of application interpolated
COP_MIN_FY = 1.0
_ROT_RANGE = (-math.pi, math.pi)
_RANGES = {"x": (-10.0, 200.0), "y": (-0.5, 3.0)}


def _fmt(*v: float) -> str:
    return " ".join(repr(float(a)) for a in v)


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attrib) -> ET.Element:
    e = ET.SubElement(parent, tag, attrib)
    if text is not None:
        e.text = text
    return e


def _params(P) -> dict[str, float]:
    if isinstance(P, Mapping):
        return {k: float(P[k]) for k in BODY_PARAM_NAMES}
    p = np.asarray(P, float).ravel()[:N_BODY_PARAMS]
    if p.shape != (N_BODY_PARAMS,):
        raise ValueError(f"need the {N_BODY_PARAMS} body parameters, got {p.shape}")
    return dict(zip(BODY_PARAM_NAMES, p.tolist()))


def segment_geometry(P) -> dict[str, dict]:
    """Per segment: parent, joint name, joint location in the parent frame, mass, COM in the
    segment frame, moment of inertia about the COM (z) -- from body parameters ``P``
    (mapping or vector, ordered as :data:`eom.params.BODY_PARAM_NAMES`)."""
    P = _params(P)
    geo = {"hat": dict(parent="ground", joint="pelvis", at=(0.0, 0.0), mass=P["m_hat"], com=(0.0, P["c_hat"]),
                       izz=P["i_hat"])}
    for s in ("r", "l"):
        geo[f"thigh_{s}"] = dict(parent="hat", joint=f"hip_{s}", at=(0.0, 0.0), mass=P["m_thigh"],
                                 com=(0.0, -P["c_thigh"]), izz=P["i_thigh"])
        geo[f"shank_{s}"] = dict(parent=f"thigh_{s}", joint=f"knee_{s}", at=(0.0, -P["l_thigh"]),
                                 mass=P["m_shank"], com=(0.0, -P["c_shank"]), izz=P["i_shank"])
        geo[f"foot_{s}"] = dict(parent=f"shank_{s}", joint=f"ankle_{s}", at=(0.0, -P["l_shank"]),
                                mass=P["m_foot"], com=(P["foot_com_x"], P["foot_com_y"]), izz=P["i_foot"])
    return geo


def _frame(parent: ET.Element, name: str, socket_parent: str, translation, orientation) -> None:
    f = _sub(parent, "PhysicalOffsetFrame", name=name)
    _sub(f, "socket_parent", socket_parent)
    _sub(f, "translation", _fmt(*translation))
    _sub(f, "orientation", _fmt(*orientation))


def _coordinate(parent: ET.Element, name: str) -> None:
    c = _sub(parent, "Coordinate", name=name)
    _sub(c, "default_value", "0")
    _sub(c, "default_speed_value", "0")
    _sub(c, "range", _fmt(*_RANGES.get(name, _ROT_RANGE)))
    _sub(c, "clamped", "false")
    _sub(c, "locked", "false")


def _bone(body: ET.Element, seg: str, P: dict[str, float]) -> None:
    """Display geometry (no mass): a cylinder along the segment (a box for the foot), on an
    offset frame at its middle, so the model shows in the OpenSim GUI."""
    kind = seg.split("_")[0]
    if kind == "foot":
        x0, x1 = P["heel_x"], P["ball_x"]
        centre, shape = ((x0 + x1) / 2, P["heel_y"] / 2), ("Brick", {"half_lengths": _fmt((x1 - x0) / 2,
                                                                                         -P["heel_y"] / 2, 0.03)})
    else:
        length = {"hat": P["l_hat"], "thigh": P["l_thigh"], "shank": P["l_shank"]}[kind]
        radius = {"hat": 0.07, "thigh": 0.05, "shank": 0.04}[kind]
        centre = (0.0, length / 2 if kind == "hat" else -length / 2)
        shape = ("Cylinder", {"radius": repr(radius), "half_height": repr(length / 2)})
    comps = _sub(body, "components")
    f = _sub(comps, "PhysicalOffsetFrame", name=f"{seg}_geometry_frame")
    _sub(f, "socket_parent", "..")
    _sub(f, "translation", _fmt(*centre, 0.0))
    _sub(f, "orientation", "0 0 0")
    geo = _sub(_sub(f, "attached_geometry"), shape[0], name=f"{seg}_geometry")
    _sub(geo, "socket_frame", "..")
    for k, v in shape[1].items():
        _sub(geo, k, v)


def model_xml(P, name: str = "neuromech_planar7") -> ET.ElementTree:
    """The ``.osim`` document of the body with parameters ``P`` (see the module docstring)."""
    P = _params(P)
    geo = segment_geometry(P)
    doc = ET.Element("OpenSimDocument", Version=OPENSIM_DOCUMENT_VERSION)
    model = _sub(doc, "Model", name=name)
    _sub(model, "credits", "neuromech (Endo & Herr 2014 planar walker), eom body parameters")
    _sub(model, "publications", "Endo K, Herr H (2014) IEEE TNSRE 22(2):352-362")
    _sub(model, "length_units", "meters")
    _sub(model, "force_units", "N")
    _sub(model, "gravity", _fmt(0.0, -P["g"], 0.0))
    bodies = _sub(_sub(model, "BodySet", name="bodyset"), "objects")
    for seg in SEGMENTS:
        g = geo[seg]
        b = _sub(bodies, "Body", name=seg)
        _sub(b, "mass", repr(g["mass"]))
        _sub(b, "mass_center", _fmt(*g["com"], 0.0))
        # only Izz acts in the plane; Ixx = Iyy = Izz keeps the tensor physical
        _sub(b, "inertia", _fmt(g["izz"], g["izz"], g["izz"], 0.0, 0.0, 0.0))
        _bone(b, seg, P)
    joints = _sub(_sub(model, "JointSet", name="jointset"), "objects")
    for seg in SEGMENTS:
        g = geo[seg]
        if seg == "hat":
            j = _sub(joints, "PlanarJoint", name="pelvis")
            coords, turn = ("pelvis_tilt", "x", "y"), (0.0, 0.0, 0.0)
        else:
            j = _sub(joints, "PinJoint", name=g["joint"])
            coords = (g["joint"],)
            # knee flexion turns the shank clockwise: a pin about -z keeps our sign
            turn = (math.pi, 0.0, 0.0) if g["joint"].startswith("knee") else (0.0, 0.0, 0.0)
        parent_path = "/ground" if g["parent"] == "ground" else f"/bodyset/{g['parent']}"
        _sub(j, "socket_parent_frame", f"{g['parent']}_offset")
        _sub(j, "socket_child_frame", f"{seg}_offset")
        cs = _sub(j, "coordinates")
        for c in coords:
            _coordinate(cs, c)
        frames = _sub(j, "frames")
        _frame(frames, f"{g['parent']}_offset", parent_path, (*g["at"], 0.0), turn)
        _frame(frames, f"{seg}_offset", f"/bodyset/{seg}", (0.0, 0.0, 0.0), turn)
    markers = _sub(_sub(model, "MarkerSet", name="markerset"), "objects")
    spots = [("hip", "hat", (0.0, 0.0)), ("shoulder", "hat", (0.0, P["l_hat"])), ("hat_com", "hat", geo["hat"]["com"])]
    for s in ("r", "l"):
        spots += [(f"knee_{s}", f"shank_{s}", (0.0, 0.0)), (f"ankle_{s}", f"foot_{s}", (0.0, 0.0)),
                  (f"heel_{s}", f"foot_{s}", (P["heel_x"], P["heel_y"])),
                  (f"ball_{s}", f"foot_{s}", (P["ball_x"], P["ball_y"]))]
    for mname, body, loc in spots:
        m = _sub(markers, "Marker", name=mname)
        _sub(m, "socket_parent_frame", f"/bodyset/{body}")
        _sub(m, "location", _fmt(*loc, 0.0))
        _sub(m, "fixed", "false")
    ET.indent(doc, space="\t")
    return ET.ElementTree(doc)


def write_model(P, path: str | Path, name: str = "neuromech_planar7") -> Path:
    path = Path(path)
    model_xml(P, name).write(path, encoding="UTF-8", xml_declaration=True)
    return path


def _write_table(path: Path, title: str, labels: Sequence[str], data: np.ndarray, in_degrees: bool) -> Path:
    data = np.asarray(data, float)
    if data.ndim != 2 or data.shape[1] != len(labels):
        raise ValueError(f"{path.name}: {data.shape} data for {len(labels)} columns")
    if not np.all(np.isfinite(data)):
        raise ValueError(f"{path.name}: non-finite values")
    lines = [title, "version=1", f"nRows={data.shape[0]}", f"nColumns={data.shape[1]}",
             f"inDegrees={'yes' if in_degrees else 'no'}", "endheader", "\t".join(labels)]
    lines += ["\t".join(f"{v:.12g}" for v in row) for row in data]
    path.write_text("\n".join(lines) + "\n")
    return path


def opensim_coordinates(q: np.ndarray, degrees: bool = True) -> np.ndarray:
    """Our ``q`` (n x 9) as OpenSim coordinates in :data:`OPENSIM_COORDINATES` order."""
    q = np.atleast_2d(np.asarray(q, float))
    out = np.empty_like(q)
    for k, (_, idx, sign, rot) in enumerate(COORD_MAP):
        out[:, k] = sign * (np.degrees(q[:, idx]) if (rot and degrees) else q[:, idx])
    return out


def write_motion(path: str | Path, t: np.ndarray, q: np.ndarray) -> Path:
    """``.mot`` of our coordinates ``q`` (n x 9, rad and m) at times ``t``, rotations in degrees."""
    t = np.asarray(t, float).ravel()
    data = np.column_stack([t, opensim_coordinates(q)])
    return _write_table(Path(path), "motion", ("time", *OPENSIM_COORDINATES), data, in_degrees=True)


def foot_loads(grf: np.ndarray, contact_pos: np.ndarray,
               min_fy: float = COP_MIN_FY) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per foot ``{"r": (force (n x 2), point (n x 2)), "l": ...}`` in ground.

    ``grf`` (n x 8) and ``contact_pos`` (n x 8) are ordered as :data:`eom.derive.CONTACT_FORCES`
    (heel_r x, y, ball_r x, y, heel_l ..., ball_l ...); ``contact_pos`` are the heel and ball
    positions (``eom`` ``contact_points``).  The point is the force line's crossing of the
    floor y = 0 (see the module docstring)."""
    grf = np.atleast_2d(np.asarray(grf, float))
    n = grf.shape[0]
    cpos = np.atleast_2d(np.asarray(contact_pos, float))
    if cpos.shape != grf.shape:
        raise ValueError(f"contact positions {cpos.shape} do not match the forces {grf.shape}")
    out = {}
    for li, leg in enumerate(("r", "l")):
        f = grf[:, 4 * li: 4 * li + 4].reshape(n, 2, 2)          # (n, point, axis)
        r = cpos[:, 4 * li: 4 * li + 4].reshape(n, 2, 2)
        F = f.sum(axis=1)
        M = np.sum(r[:, :, 0] * f[:, :, 1] - r[:, :, 1] * f[:, :, 0], axis=1)  # moment about the origin
        loaded = F[:, 1] >= min_fy
        point = np.zeros((n, 2))
        point[loaded, 0] = M[loaded] / F[loaded, 1]
        if loaded.any():
            idx = np.flatnonzero(loaded)
            point[~loaded, 0] = np.interp(np.flatnonzero(~loaded), idx, point[idx, 0])
        else:
            point[:, 0] = r[:, :, 0].mean(axis=1)
        # a small force while unloaded: the point of its line of action nearest the filled one
        F2 = np.sum(F ** 2, axis=1)
        small = ~loaded & (F2 > 0)
        if small.any():
            c = point[small]
            cross = c[:, 0] * F[small, 1] - c[:, 1] * F[small, 0]
            s = (M[small] - cross) / F2[small]
            point[small] = c + s[:, None] * np.column_stack([F[small, 1], -F[small, 0]])
        out[leg] = (F, point)
    return out


def _grf_labels(leg: str) -> list[str]:
    return ([f"ground_force_{leg}_v{a}" for a in "xyz"] + [f"ground_force_{leg}_p{a}" for a in "xyz"]
            + [f"ground_torque_{leg}_{a}" for a in "xyz"])


def write_external_loads(sto: str | Path, xml: str | Path, t: np.ndarray, grf: np.ndarray,
                         contact_pos: np.ndarray) -> tuple[Path, Path]:
    """The GRF ``.sto`` (per foot: force, point, zero torque; ground) and the ``ExternalLoads``
    XML binding them to ``foot_r`` and ``foot_l`` (datafile named relative to the XML)."""
    sto, xml = Path(sto), Path(xml)
    t = np.asarray(t, float).ravel()
    loads = foot_loads(grf, contact_pos)
    n = t.size
    cols, labels = [t], ["time"]
    for leg in ("r", "l"):
        F, pt = loads[leg]
        z = np.zeros(n)
        cols += [F[:, 0], F[:, 1], z, pt[:, 0], pt[:, 1], z, z, z, z]
        labels += _grf_labels(leg)
    _write_table(sto, "external_loads", labels, np.column_stack(cols), in_degrees=False)
    doc = ET.Element("OpenSimDocument", Version=OPENSIM_DOCUMENT_VERSION)
    el = _sub(doc, "ExternalLoads", name="externalloads")
    objs = _sub(el, "objects")
    for leg in ("r", "l"):
        ef = _sub(objs, "ExternalForce", name=f"grf_{leg}")
        _sub(ef, "applied_to_body", f"foot_{leg}")
        _sub(ef, "force_expressed_in_body", "ground")
        _sub(ef, "point_expressed_in_body", "ground")
        _sub(ef, "force_identifier", f"ground_force_{leg}_v")
        _sub(ef, "point_identifier", f"ground_force_{leg}_p")
        _sub(ef, "torque_identifier", f"ground_torque_{leg}_")
        _sub(ef, "data_source_name", "Unassigned")
    _sub(el, "groups")
    _sub(el, "datafile", _relative(sto, xml.parent))
    ET.indent(doc, space="\t")
    ET.ElementTree(doc).write(xml, encoding="UTF-8", xml_declaration=True)
    return sto, xml


def _relative(path: Path, base: Path) -> str:
    try:
        return str(path.resolve().relative_to(base.resolve()))
    except ValueError:
        return str(path.resolve())


def write_id_setup(path: str | Path, model: Path, motion: Path, loads_xml: Path, out_sto: Path,
                   t0: float, t1: float) -> Path:
    """An ``InverseDynamicsTool`` setup over ``[t0, t1]`` (no filtering; files relative to it)."""
    path = Path(path)
    base = path.parent
    doc = ET.Element("OpenSimDocument", Version=OPENSIM_DOCUMENT_VERSION)
    tool = _sub(doc, "InverseDynamicsTool", name="inverse_dynamics")
    _sub(tool, "results_directory", ".")
    _sub(tool, "model_file", _relative(model, base))
    _sub(tool, "time_range", _fmt(t0, t1))
    _sub(tool, "forces_to_exclude", "Muscles")
    _sub(tool, "external_loads_file", _relative(loads_xml, base))
    _sub(tool, "coordinates_file", _relative(motion, base))
    _sub(tool, "lowpass_cutoff_frequency_for_coordinates", "-1")
    _sub(tool, "output_gen_force_file", out_sto.name)
    ET.indent(doc, space="\t")
    ET.ElementTree(doc).write(path, encoding="UTF-8", xml_declaration=True)
    return path


def export(out_dir: str | Path, p, t: np.ndarray, q: np.ndarray, grf: np.ndarray,
           contact_pos: np.ndarray, name: str = "walker") -> dict[str, Path]:
    """Write the five files for body parameters ``p`` (vector or mapping; a full walker vector
    is fine, its first entries are the body), motion ``q`` (n x 9) at ``t`` and recorded contact
    forces ``grf`` (n x 8) at heel/ball positions ``contact_pos`` (n x 8).  Returns the paths."""
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", name):
        raise ValueError(f"name = {name!r}: expected a file name stem (letters, digits, '_', '-', '.'; "
                         "no '/' or '..'), so that every file stays inside out_dir")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = np.asarray(t, float).ravel()
    paths = {"model": write_model(p, out / f"{name}.osim", name),
             "motion": write_motion(out / f"{name}.mot", t, q)}
    paths["grf"], paths["external_loads"] = write_external_loads(out / f"{name}_grf.sto", out / f"{name}_grf.xml",
                                                                 t, grf, contact_pos)
    paths["id_setup"] = write_id_setup(out / f"{name}_id_setup.xml", paths["model"], paths["motion"],
                                       paths["external_loads"], out / f"{name}_id.sto", float(t[0]), float(t[-1]))
    return paths


# --- from a simulation (imports casadi) -------------------------------------------------

GRF_COLUMNS = tuple(f"grf_{pt}_{ax}_{leg}" for leg in ("r", "l") for pt in ("heel", "ball") for ax in ("x", "y"))
TAU_COLUMNS = tuple(f"tau_{j}_{leg}" for leg in ("r", "l") for j in ("hip", "knee", "ankle"))


def every_step(res) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Re-run a :class:`~neuromech.runner.SimResult` at the integrator's step: from each
    recorded state, ``substeps`` calls of the compiled step (the same code the chunks fold).
    Returns time, states and outputs at every step."""
    from neuromech.walker import load_walker

    fns = load_walker(res.cfg)
    step, outputs = fns["step"], fns["outputs"]
    ts, Xs, Ys = [], [], []
    dt = res.cfg.dt
    for k in range(res.X.shape[0]):
        x = res.X[k]
        n = res.cfg.substeps if k + 1 < res.X.shape[0] else 1
        for i in range(n):
            ts.append(res.t[k] + i * dt)
            Xs.append(np.asarray(x, float).ravel())
            Ys.append(np.array(outputs(x, res.p)).ravel())
            if i + 1 < n:
                x = np.array(step(x, res.p)).ravel()
    return np.array(ts), np.vstack(Xs), np.vstack(Ys)


def result_arrays(res, fine: bool = False) -> dict[str, np.ndarray]:
    """``t``, ``q`` (n x 9), ``grf`` (n x 8), ``contact_pos`` (n x 8), ``tau`` (n x 6) of a
    simulation, at the recording rate or (``fine``) at every integrator step."""
    from eom.body import load_body
    from neuromech.walker import output_layout, state_layout

    if fine:
        t, X, Y = every_step(res)
    else:
        t, X, Y = res.t, res.X, res.Y
    L, ynames = state_layout(res.cfg), output_layout().element_names
    q, qd = X[:, L["q"]], X[:, L["qd"]]
    body = load_body()
    pb = np.asarray(res.p, float)[:N_BODY_PARAMS]
    cpos = np.array(body["contact_points"].map(q.shape[0])(q.T, qd.T, pb)[0]).T
    return {"t": t, "q": q, "qd": qd, "contact_pos": cpos,
            "grf": Y[:, [ynames.index(c) for c in GRF_COLUMNS]],
            "tau": Y[:, [ynames.index(c) for c in TAU_COLUMNS]]}


def export_result(res, out_dir: str | Path, name: str = "walker", fine: bool = False) -> dict[str, Path]:
    """Export a simulation (see :func:`export`); ``fine`` writes every integrator step."""
    a = result_arrays(res, fine)
    return export(out_dir, res.p, a["t"], a["q"], a["grf"], a["contact_pos"], name)


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring): every argument checked before the simulation."""
    from neuromech.cli import name_stem, output_folder, run
    from neuromech.inputs import sim_inputs, sim_parser
    from neuromech.runner import simulate

    ap = sim_parser("python -m neuromech.opensim_export", __doc__.split("Coordinates (OpenSim")[0])
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--name", default="walker", help="file name stem inside --out (letters, digits, _ - .)")
    ap.add_argument("--every-step", action="store_true",
                    help="write every integrator step (default: the recorded samples, every 5 ms)")

    def body() -> int:
        args = ap.parse_args(argv)
        out = output_folder("--out", args.out)
        name = name_stem("--name", args.name)
        res = simulate(sim_inputs(args), args.duration)
        paths = export_result(res, out, name, fine=args.every_step)
        status = f"{res.t_end:.2f} s" if res.completed else f"{res.status} at {res.t_end:.2f} s ({res.cause})"
        print(f"simulated {status}; wrote " + ", ".join(str(v) for v in paths.values()))
        return 0

    return run(ap.prog, body)


if __name__ == "__main__":
    sys.exit(main())
