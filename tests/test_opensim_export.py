"""OpenSim export: files without opensim; with opensim (subprocess), the replayed motion
matches our segment kinematics and OpenSim's inverse dynamics with the exported loads gives
our joint torques.  (``tests/test_opensim_oracle.py`` runs its forward dynamics on the same
exported ``.osim``: accelerations agree to 1e-15.)

Tolerances, measured on participant 1's first 2 s (OpenSim 4.6; the run may fall earlier):

* Replay: the ``.mot`` holds 12 significant digits; COM, angles, heel/ball markers agree to
  ~5e-12; tolerance 1e-8.
* InverseDynamicsSolver at every integrator step with the step's exact accelerations
  ``(qd[n+1] - qd[n]) / dt`` (semi-implicit Euler: ``q[n+1] - 2 q[n] + q[n-1] = dt^2 qdd[n]``)
  against our inverse dynamics of the same accelerations and the recorded loads: same model,
  only the 12-digit files differ; measured 8e-10 N m, tolerance 1e-5 N m.
* Against the *recorded* torques the difference is not an export error: the walker's step
  takes contact and joint-limit forces linearly implicitly, ``(M + dt D) qdd = F``, so the
  forces it integrates differ from the recorded explicit ones by ``-dt D qdd`` (contact
  damping is capped at 3000 N s/m: 1.5 kg times the contact point's acceleration at 0.5 ms).
  Measured: median 0.001-0.2 N m, 90th percentile 0.07-0.5 N m, up to 58 N m at impacts.  The
  test bounds the difference per sample and coordinate by the largest ``|dt D qdd|`` the caps
  allow, ``dt sum_i (c_max + dt k) |J_ij| |J_i qdd|`` over the contact components in contact
  (plus the joint limits' term beyond a limit): it holds at every step (the differences use
  10 % of the bound in sum), and the median stays below 1 N m.
* InverseDynamicsTool on a smooth synthetic motion at 1 kHz (quintic splines, no filtering):
  measured 4e-5 N m (torques up to 350 N m); tolerance 1e-3 N m.
* InverseDynamicsTool on the exported 200 Hz simulation: OpenSim differentiates with natural
  quintic interpolating splines; our inverse dynamics of the same spline derivatives (SciPy)
  gives its torques to 3e-5 N m (tolerance 1e-4; the tool writes 8 decimals).  Against the
  recorded torques the splines' smoothing of the walker's step-to-step acceleration jumps
  (stick-slip, contact onsets) adds to the implicit-step difference: measured median
  0.1-1.4 N m, 90th percentile 1-8 N m, up to 500 N m at impacts (peak torques 90-260 N m);
  the test bounds the median (3 N m).
"""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from eom.derive import COORDINATES, SEGMENTS
from neuromech import opensim_export as ox

CHECK = Path(__file__).with_name("opensim_export_check.py")


@pytest.fixture(scope="module")
def opensim_available():
    res = subprocess.run([sys.executable, "-c", "import opensim"], capture_output=True, text=True, timeout=120)
    if res.returncode != 0:
        pytest.skip(f"`import opensim` fails in a subprocess: {res.stderr.strip()[-300:]}")


@pytest.fixture(scope="module")
def sim():
    from eom.participant import body_params, load_participant, participant_file
    from neuromech.inputs import load_params
    from neuromech.runner import simulate

    p = load_params(None, body_params(load_participant(participant_file(1))))
    return simulate(p, 2.0)


def run_check(folder: Path, name: str, tasks: list) -> dict:
    req = folder / "request.json"
    req.write_text(json.dumps({"dir": str(folder), "name": name, "tasks": tasks}))
    reply = folder / "reply.json"
    res = subprocess.run([sys.executable, str(CHECK), str(req), str(reply)], capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, f"OpenSim check failed:\n{res.stderr[-3000:]}"
    return json.loads(reply.read_text())


def _read_table(path: Path) -> tuple[dict[str, str], list[str], np.ndarray]:
    lines = path.read_text().splitlines()
    i = lines.index("endheader")
    head = dict(line.split("=", 1) for line in lines[1:i] if "=" in line)
    return head, lines[i + 1].split("\t"), np.loadtxt(lines[i + 2:])


def _our_id(p, q, qd, qdd, fext) -> tuple[np.ndarray, np.ndarray]:
    from eom.body import load_body

    f = load_body()["inverse_dynamics"].map(q.shape[0])
    tau, res = f(q.T, qd.T, qdd.T, fext.T, np.asarray(p, float)[:21])
    return np.array(tau).T, np.array(res).T


def test_conventions_match_eom():
    assert ox.SEGMENTS == SEGMENTS
    assert ox.OUR_COORDINATES == COORDINATES
    assert sorted(i for _, i, _, _ in ox.COORD_MAP) == list(range(9))


def test_foot_loads_keep_the_moment_and_put_the_point_on_the_floor():
    rng = np.random.default_rng(3)
    n = 50
    grf = np.zeros((n, 8))
    grf[:, 1::2] = rng.uniform(0, 600, (n, 4))          # vertical
    grf[:, 0::2] = rng.uniform(-0.5, 0.5, (n, 4)) * grf[:, 1::2]  # friction within mu = 0.5
    grf[:5, 4:] = 0.0                                   # left foot in the air for 5 samples
    cpos = rng.normal(0, 0.3, (n, 8))
    cpos[:, 1::2] = rng.uniform(-0.01, 0.002, (n, 4))   # contact points near the floor
    loads = ox.foot_loads(grf, cpos)
    for li, leg in enumerate(("r", "l")):
        F, pt = loads[leg]
        f = grf[:, 4 * li: 4 * li + 4].reshape(n, 2, 2)
        r = cpos[:, 4 * li: 4 * li + 4].reshape(n, 2, 2)
        np.testing.assert_allclose(F, f.sum(axis=1), atol=1e-12)
        M = np.sum(r[:, :, 0] * f[:, :, 1] - r[:, :, 1] * f[:, :, 0], axis=1)
        np.testing.assert_allclose(pt[:, 0] * F[:, 1] - pt[:, 1] * F[:, 0], M, atol=1e-9)
        loaded = F[:, 1] >= ox.COP_MIN_FY
        assert np.all(pt[loaded, 1] == 0.0)
    assert np.all(np.isfinite(loads["l"][1]))
    np.testing.assert_allclose(loads["l"][1][:5, 0], loads["l"][1][5, 0])  # held before loading


def test_files_written_without_opensim(sim, tmp_path):
    paths = ox.export_result(sim, tmp_path, "w")
    assert {p.name for p in paths.values()} == {"w.osim", "w.mot", "w_grf.sto", "w_grf.xml", "w_id_setup.xml"}
    head, labels, data = _read_table(paths["motion"])
    assert head["inDegrees"] == "yes" and labels == ["time", *ox.OPENSIM_COORDINATES]
    assert int(head["nRows"]) == data.shape[0] == sim.t.size
    np.testing.assert_allclose(data[:, labels.index("knee_r")], np.degrees(sim.x("knee_r")), rtol=1e-11, atol=1e-10)
    np.testing.assert_allclose(data[:, labels.index("pelvis_tilt")], -np.degrees(sim.x("pitch")), rtol=1e-11,
                               atol=1e-10)
    head, labels, data = _read_table(paths["grf"])
    assert head["inDegrees"] == "no" and len(labels) == 19
    fy = data[:, labels.index("ground_force_r_vy")]
    np.testing.assert_allclose(fy, sim.y("grf_heel_y_r") + sim.y("grf_ball_y_r"), rtol=1e-11, atol=1e-9)
    assert np.all(data[:, [i for i, lab in enumerate(labels) if "torque" in lab]] == 0.0)
    loads = ET.parse(paths["external_loads"]).getroot().find("ExternalLoads")
    assert loads.findtext("datafile") == "w_grf.sto"
    assert sorted(e.findtext("applied_to_body") for e in loads.iter("ExternalForce")) == ["foot_l", "foot_r"]
    model = ET.parse(paths["model"]).getroot().find("Model")
    assert [b.get("name") for b in model.iter("Body")] == list(SEGMENTS)
    assert [c.get("name") for c in model.iter("Coordinate")] == list(ox.OPENSIM_COORDINATES)
    assert float(model.find("BodySet/objects/Body[@name='shank_r']/mass").text) == pytest.approx(sim.p[9])


def test_cli(tmp_path, capsys):
    assert ox.main(["--participant", "1", "--duration", "0.2", "--out", str(tmp_path), "--name", "c"]) == 0
    assert "wrote" in capsys.readouterr().out
    _, _, data = _read_table(tmp_path / "c.mot")
    assert data.shape == (41, 10)
    assert ox.main(["--participant", "1", "--duration", "0.05", "--out", str(tmp_path), "--name", "f",
                    "--every-step"]) == 0
    _, _, data = _read_table(tmp_path / "f.mot")
    np.testing.assert_allclose(np.diff(data[:, 0]), 5e-4, atol=1e-12)     # every 0.5 ms step
    _, _, grf = _read_table(tmp_path / "f_grf.sto")
    assert grf.shape == (data.shape[0], 19)


def test_replay_matches_segment_kinematics(opensim_available, sim, tmp_path):
    from eom.body import load_body

    ox.export_result(sim, tmp_path, "w")
    rep = run_check(tmp_path, "w", ["replay"])["replay"]
    body = load_body()
    n = sim.t.size
    q, qd = sim.X[:, :9], sim.X[:, 9:18]
    pos, _, ang, _ = (np.array(v).T for v in body["segment_kinematics"].map(n)(q.T, qd.T, sim.p[:21]))
    cpos = np.array(body["contact_points"].map(n)(q.T, qd.T, sim.p[:21])[0]).T
    e_pos = np.abs(np.asarray(rep["com_pos"]) - pos).max()
    e_ang = np.abs((np.asarray(rep["angle"]) - ang + np.pi) % (2 * np.pi) - np.pi).max()
    e_mk = np.abs(np.asarray(rep["markers"]) - cpos).max()
    print(f"replay: COM {e_pos:.1e} m, angles {e_ang:.1e} rad, heel/ball markers {e_mk:.1e} m")
    assert e_pos < 1e-8 and e_ang < 1e-8 and e_mk < 1e-8


def test_inverse_dynamics_at_every_step(opensim_available, sim, tmp_path):
    a = ox.result_arrays(sim, fine=True)
    dt = sim.cfg.dt
    n = a["t"].size                                      # the middle half of the run
    i0, i1 = n // 4, min(3 * n // 4, n - 1)
    t, q, qd, tau_rec, grf = a["t"][i0:i1], a["q"][i0:i1], a["qd"][i0:i1], a["tau"][i0:i1], a["grf"][i0:i1]
    qdd = (a["qd"][i0 + 1:i1 + 1] - qd) / dt            # the step's exact acceleration
    ox.export(tmp_path, sim.p, t, q, grf, a["contact_pos"][i0:i1], "w")
    os_q = ox.opensim_coordinates(q, degrees=False)
    os_u, os_udot = ox.opensim_coordinates(qd, degrees=False), ox.opensim_coordinates(qdd, degrees=False)
    rep = run_check(tmp_path, "w", [{"id_solver": {"t": t.tolist(), "q": os_q.tolist(), "u": os_u.tolist(),
                                                   "udot": os_udot.tolist()}}])["id_solver"]
    tau_os = np.column_stack([rep[j] for j, _ in ox.JOINT_TAU])
    base_os = np.column_stack([rep["x"], rep["y"], -np.asarray(rep["pelvis_tilt"])])
    tau_ours, base_ours = _our_id(sim.p, q, qd, qdd, grf)
    e_model = np.abs(tau_os - tau_ours).max()
    e_base = np.abs(base_os - base_ours).max()
    implicit = np.abs(tau_ours - tau_rec)
    med, p90 = np.median(implicit, axis=0), np.percentile(implicit, 90, axis=0)
    print(f"ID solver vs our ID: joints {e_model:.1e} N m, base {e_base:.1e}; vs recorded (implicit step): "
          f"median {np.round(med, 3)}, p90 {np.round(p90, 2)}, max {np.round(implicit.max(axis=0), 1)} N m")
    assert e_model < 1e-5 and e_base < 1e-5
    # OpenSim's generalized forces minus the recorded ones (zero on the floating base) are
    # -dt D qdd, D = sum over contact components in contact of (c + dt k) J_i^T J_i plus the
    # limits' (c + dt k) on joints beyond a limit, with 0 <= c <= its cap: bounded per row by
    # dt sum_i (c_max + dt k) |J_ij| |J_i qdd|  (+ dt (c_lim_max + dt k_lim) |qdd_j|)
    gen_os = np.column_stack([base_os, tau_os])
    gen_rec = np.column_stack([np.zeros_like(base_os), tau_rec])
    bound = _implicit_bound(sim.p, q, qdd, a["contact_pos"][i0:i1], dt)
    excess = np.abs(gen_os - gen_rec) - bound
    used = np.abs(gen_os - gen_rec).sum() / bound.sum()
    print(f"  |OpenSim - recorded| within the implicit-step bound (largest excess {excess.max():.1e}; "
          f"difference / bound summed {used:.2f})")
    assert np.all(excess < 1e-5)
    assert np.all(med < 1.0)


def _implicit_bound(p, q, qdd, cpos, dt) -> np.ndarray:
    """Per sample and generalized coordinate (n x 9), the largest ``|dt D qdd|`` the walker's
    linearly implicit contact and joint-limit forces can make (see the test above)."""
    from eom.body import load_body
    from neuromech.contact import GEYER_LIMITS_RAD
    from neuromech.params import PARAM_NAMES

    P = dict(zip(PARAM_NAMES, np.asarray(p, float)))
    weight = (P["m_hat"] + 2 * (P["m_thigh"] + P["m_shank"] + P["m_foot"])) * P["g"]
    w_x = P["contact_cx_max"] + dt * P["contact_kx_bw"] * weight
    w_y = P["contact_cy_max"] + dt * P["contact_ky_bw"] * weight
    n = q.shape[0]
    fn = load_body()["contact_points"].map(n)
    acc = np.array(fn(q.T, qdd.T, p[:21])[1]).T                       # J qdd (velocity is J qd)
    J = np.stack([np.array(fn(q.T, np.tile(np.eye(9)[:, [j]], (1, n)), p[:21])[1]).T for j in range(9)], -1)
    in_contact = np.repeat(cpos[:, 1::2] < 0, 2, axis=1)               # contact is y < 0, both axes
    w = np.where(in_contact, np.tile([w_x, w_y], 4), 0.0)
    bound = dt * np.einsum("ni,nij->nj", w * np.abs(acc), np.abs(J))
    for k, name in enumerate(("hip", "knee", "ankle") * 2):
        lo, hi = GEYER_LIMITS_RAD[name]
        ang = q[:, 3 + k]
        beyond = ((lo is not None) & (ang < (lo if lo is not None else 0))) | \
                 ((hi is not None) & (ang > (hi if hi is not None else 0)))
        bound[:, 3 + k] += np.where(beyond, dt * (P["limit_c_max"] + dt * P["limit_k"]) * np.abs(qdd[:, 3 + k]), 0)
    return bound


def _smooth_case(n: int = 501, T: float = 0.5):
    """A smooth motion (sines) with smooth heel/ball forces, and our inverse dynamics of it."""
    from eom.params import nominal_body_params

    t = np.linspace(0.0, T, n)
    w = 2 * np.pi * np.array([1.1, 0.9, 1.3, 1.7, 2.1, 1.5, 1.9, 1.2, 1.6])
    A = np.array([0.3, 0.02, 0.1, 0.4, 0.5, 0.2, 0.3, 0.6, 0.25])
    ph = np.linspace(0, 2, 9)
    off = np.array([0.0, 0.95, 0.1, 0.1, 0.3, 0.0, -0.2, 0.2, 0.05])
    q = off + A * np.sin(w * t[:, None] + ph) + np.array([1.2, 0, 0, 0, 0, 0, 0, 0, 0]) * t[:, None]
    qd = A * w * np.cos(w * t[:, None] + ph) + np.array([1.2, 0, 0, 0, 0, 0, 0, 0, 0])
    qdd = -A * w ** 2 * np.sin(w * t[:, None] + ph)
    grf = np.zeros((n, 8))
    grf[:, 1] = 300 + 100 * np.sin(7 * t)
    grf[:, 3] = 200 + 80 * np.cos(5 * t)
    grf[:, 0], grf[:, 2] = 40 * np.sin(3 * t), -30 + 10 * t
    grf[:, 5], grf[:, 7] = 150 + 50 * np.sin(4 * t + 1), 100 + 20 * t
    grf[:, 4], grf[:, 6] = 20 * np.cos(6 * t), 5.0
    p = nominal_body_params()
    from eom.body import load_body

    cpos = np.array(load_body()["contact_points"].map(n)(q.T, qd.T, p)[0]).T
    tau, base = _our_id(p, q, qd, qdd, grf)
    return p, t, q, grf, cpos, tau, base


def test_inverse_dynamics_tool_smooth_motion(opensim_available, tmp_path):
    p, t, q, grf, cpos, tau, base = _smooth_case()
    ox.export(tmp_path, p, t, q, grf, cpos, "s")
    out = run_check(tmp_path, "s", ["id_tool"])["id_tool"]
    np.testing.assert_allclose(out["time"], t, atol=1e-7)
    tau_os = np.column_stack([out[f"{j}_moment"] for j, _ in ox.JOINT_TAU])
    base_os = np.column_stack([out["x_force"], out["y_force"], -np.asarray(out["pelvis_tilt_moment"])])
    inner = slice(10, -10)                                # away from the splines' end conditions
    e = np.abs(tau_os - tau)[inner].max()
    eb = np.abs(base_os - base)[inner].max()
    print(f"ID tool, smooth motion at 1 kHz: joints {e:.1e} N m (|tau| up to {np.abs(tau).max():.0f}), "
          f"base {eb:.1e}")
    assert e < 1e-3 and eb < 1e-3


def test_inverse_dynamics_tool_simulation(opensim_available, sim, tmp_path):
    """The end-to-end user path: the exported 200 Hz files through the InverseDynamicsTool.
    OpenSim differentiates the coordinates with natural quintic interpolating splines; our
    inverse dynamics of the same spline derivatives must give its torques (the files' 8 to
    12 digits: 1e-4 N m).  The rest of the difference to the recorded torques is the splines'
    smoothing of the walker's step-to-step acceleration jumps plus the implicit step."""
    scipy_interpolate = pytest.importorskip("scipy.interpolate")
    paths = ox.export_result(sim, tmp_path, "w")
    out = run_check(tmp_path, "w", ["id_tool"])["id_tool"]
    assert Path(paths["id_setup"]).with_name("w_id.sto").exists()
    a = ox.result_arrays(sim)
    t, q = a["t"], a["q"]
    np.testing.assert_allclose(out["time"], t, atol=1e-7)
    z = np.zeros(9)
    spline = scipy_interpolate.make_interp_spline(t, q, k=5, bc_type=([(3, z), (4, z)], [(3, z), (4, z)]))
    tau_s, base_s = _our_id(sim.p, q, spline(t, 1), spline(t, 2), a["grf"])
    tau_os = np.column_stack([out[f"{j}_moment"] for j, _ in ox.JOINT_TAU])
    base_os = np.column_stack([out["x_force"], out["y_force"], -np.asarray(out["pelvis_tilt_moment"])])
    e_model, e_base = np.abs(tau_os - tau_s).max(), np.abs(base_os - base_s).max()
    err = np.abs(tau_os - a["tau"])
    print(f"ID tool vs our ID of the spline derivatives: joints {e_model:.1e} N m, base {e_base:.1e}; "
          f"vs recorded: median {np.round(np.median(err, axis=0), 2)}, "
          f"p90 {np.round(np.percentile(err, 90, axis=0), 1)}, max {np.round(err.max(axis=0))} N m")
    assert e_model < 1e-4 and e_base < 1e-3
    assert np.all(np.median(err, axis=0) < 3.0)
