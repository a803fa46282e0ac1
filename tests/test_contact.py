"""Tests of the Geyer–Herr ground contact and soft joint limits (neuromech.contact)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from neuromech.contact import (
    GEYER_JOINT_K,
    GEYER_JOINT_W_MAX,
    GEYER_LIMITS_RAD,
    JOINT_ORDER,
    ContactParams,
    G,
    contact_forces,
    contact_point_force,
    geyer_internal_to_ours_deg,
    joint_limit_torque,
    joint_limit_torques,
)

#: Geyer's law with Geyer & Herr's values (v_max 0.03 m/s), without the walker's damping caps (the
#: shipped walker's own contact values, the table's nominal ones, are the defaults of ContactParams)
P = ContactParams(v_y_max=0.03, v_x_max=0.03, c_y_max=math.inf, c_x_max=math.inf)
M = 80.0
DT = 0.5e-3


def drop(m: float, y0: float, v0: float, dt: float, t_end: float, p: ContactParams = P):
    """Point mass under gravity on one contact point, semi-implicit Euler; returns (y, v, fy) histories."""
    y, v = y0, v0
    n = int(round(t_end / dt))
    ys, vs, fys = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        _, fy, _, _ = contact_point_force(y, v, 0.0, 0.0, 0.0, 0.0, p)
        fys[i] = fy
        v = v + dt * (fy / m - G)
        y = y + dt * v
        ys[i], vs[i] = y, v
    return ys, vs, fys


def slide_block(force, t_end, dt=1e-3, m=M, state=(0.0, 0.0, 0.0, 0.0), p: ContactParams = P):
    """Block at its static penetration (fy = m g exactly, yd = 0) pushed horizontally by ``force(t)``.

    Returns rows (t, x, xd, anchor, sliding, fx, fy, anchor_next, sliding_next) and the final
    (x, xd, anchor, sliding).
    """
    y = -m * G / p.k_y
    x, v, a, s = state
    rows = []
    for i in range(int(round(t_end / dt))):
        t = i * dt
        fx, fy, a_next, s_next = contact_point_force(y, 0.0, x, v, a, s, p)
        rows.append((t, x, v, a, s, fx, fy, a_next, s_next))
        v = v + dt * (force(t) + fx) / m
        x = x + dt * v
        a, s = a_next, s_next
    return np.array(rows, dtype=float), (x, v, a, s)


# ---------------------------------------------------------------------------- parameters


def test_params_defaults_and_body_weight_scaling():
    from neuromech.params import nominal

    d = ContactParams()
    assert (d.v_y_max, d.v_x_max, d.c_y_max) == (nominal("contact_vy_max"), nominal("contact_vx_max"),
                                                 nominal("contact_cy_max"))
    mg = M * G
    assert P.k_y == pytest.approx(mg / 0.01)
    assert P.k_x == pytest.approx(mg / 0.1)
    assert (P.v_y_max, P.v_x_max, P.mu_stick, P.mu_slide, P.v_stick) == (0.03, 0.03, 0.9, 0.8, 0.01)
    q = ContactParams.for_body_weight(700.0, mu_slide=0.5)
    assert q.k_y == pytest.approx(70000.0) and q.k_x == pytest.approx(7000.0) and q.mu_slide == 0.5
    with pytest.raises(ValueError):
        ContactParams(k_y=-1.0)
    with pytest.raises(AttributeError):
        P.k_y = 1.0  # frozen


# ---------------------------------------------------------------------------- 1. drop test


def test_block_drop_settles_at_static_penetration_and_never_pulls():
    ys, vs, fys = drop(M, 0.05, 0.0, DT, 3.0)
    pen_static = M * G / P.k_y
    assert pen_static == pytest.approx(0.01)
    assert -ys[-1] == pytest.approx(pen_static, rel=1e-3, abs=1e-6)
    assert abs(vs[-1]) < 1e-5
    assert np.all(fys >= 0.0)
    # it hit the ground hard (peak force well above body weight) and never left it again
    assert fys.max() > 5 * M * G
    first = np.argmax(ys < 0)
    assert np.all(ys[first:] < 0)


def test_documented_dt_bound_40kg():
    """At rest under 40 kg: stable at 5.5 ms, unstable at 7 ms (module docstring: ~6 ms)."""
    pen = 40.0 * G / P.k_y
    ys, _, _ = drop(40.0, -pen * 0.5, 0.0, 5.5e-3, 3.0)
    assert -ys[-1] == pytest.approx(pen, rel=1e-4)
    ys, _, _ = drop(40.0, -pen * 0.5, 0.0, 7.0e-3, 3.0)
    assert np.ptp(ys[-100:]) > 1e-3 * pen or abs(ys[-1] + pen) > 1e-3 * pen
    # a 1 m/s landing at the planned step is fine
    ys, _, fys = drop(40.0, 0.0, -1.0, DT, 2.0)
    assert -ys[-1] == pytest.approx(pen, rel=1e-3) and np.all(fys >= 0)


# ---------------------------------------------------------------------------- 2. friction


def test_friction_sticks_below_limit():
    fy0 = M * G
    push = 0.5 * P.mu_stick * fy0
    rows, (x, v, a, s) = slide_block(lambda t: push, 15.0)
    assert np.all(rows[:, 6] == pytest.approx(fy0))
    assert np.all(rows[:, 3] == 0.0) and np.all(rows[:, 7] == 0.0)  # anchor unchanged
    assert np.all(rows[:, 4] == 0.0) and np.all(rows[:, 8] == 0.0)  # never slides
    assert x == pytest.approx(push / P.k_x, rel=1e-3)  # displacement settles at F/k_x
    assert np.all(np.abs(rows[:, 5]) <= P.mu_stick * fy0)


def test_friction_slides_above_limit_and_resticks():
    fy0 = M * G
    push = 1.2 * P.mu_stick * fy0
    rows, state = slide_block(lambda t: push, 1.0)
    x, v, a, s = state
    assert s == 1.0
    late = rows[rows[:, 0] > 0.5]
    assert np.all(late[:, 8] == 1.0)
    assert np.allclose(late[:, 5], -np.sign(late[:, 2]) * P.mu_slide * fy0)
    assert np.all(late[:, 2] > P.v_stick)
    acc = np.diff(late[:, 2]) / 1e-3
    assert np.allclose(acc, (push - P.mu_slide * fy0) / M, rtol=1e-9)  # accelerates
    assert np.allclose(late[:, 7], late[:, 1])  # anchor follows a sliding point
    # the switch happened exactly when the stick force exceeded mu_stick * fy
    k = int(np.argmax(rows[:, 8] == 1.0))
    dx = rows[k, 1] - rows[k, 3]
    f_stick = -P.k_x * dx * max(0.0, 1.0 + np.sign(dx) * rows[k, 2] / P.v_x_max)
    assert abs(f_stick) > P.mu_stick * fy0
    assert np.all(np.abs(rows[:k, 5]) <= P.mu_stick * fy0)
    assert rows[k, 7] == rows[k, 1]  # the anchor is released at the break

    # push removed: decelerates by sliding friction, re-sticks once |xd| < v_stick
    rows2, (x2, v2, a2, s2) = slide_block(lambda t: 0.0, 2.0, state=state)
    j = int(np.argmax(rows2[:, 8] == 0.0))
    assert j > 0 and np.all(rows2[:j, 8] == 1.0) and np.all(rows2[j:, 8] == 0.0)
    assert abs(rows2[j, 2]) < P.v_stick and np.all(np.abs(rows2[:j, 2]) >= P.v_stick)
    assert rows2[j, 7] == rows2[j, 1] and rows2[j, 5] == 0.0  # anchored at the current x
    assert np.all(rows2[j:, 7] == rows2[j, 1])  # and it stays there
    assert s2 == 0.0 and abs(v2) < P.v_stick and abs(x2 - a2) < 1e-3


# ---------------------------------------------------------------------------- 3. no pull


def test_not_in_contact_gives_zero_force_and_anchor_follows():
    rng = np.random.default_rng(1)
    n = 1000
    y = rng.uniform(0.0, 0.2, n)
    y[:10] = 0.0
    args = (y, rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n))
    fx, fy, an, sn = contact_point_force(*args, rng.uniform(-2, 2, n), rng.integers(0, 2, n).astype(float), P)
    assert np.all(fx == 0.0) and np.all(fy == 0.0)
    assert np.array_equal(an, args[2]) and np.all(sn == 0.0)


def test_ground_never_pulls():
    rng = np.random.default_rng(2)
    n = 20000
    y = rng.uniform(-0.05, 0.02, n)
    yd = rng.uniform(-2.0, 2.0, n)
    yd[: n // 4] = rng.uniform(0.0, 0.1, n // 4)  # upward, around v_y_max
    x = rng.uniform(-1, 1, n)
    fx, fy, an, sn = contact_point_force(
        y, yd, x, rng.uniform(-3, 3, n), x + rng.uniform(-0.1, 0.1, n), rng.integers(0, 2, n).astype(float), P
    )
    assert np.all(fy >= 0.0)
    assert np.all(fy[yd >= P.v_y_max] == 0.0)
    assert np.all(fy[y >= 0] == 0.0)
    assert np.all(fy[(y < 0) & (yd < P.v_y_max)] > 0.0)
    pen = np.maximum(0.0, -y)
    assert np.allclose(fy, P.k_y * pen * np.maximum(0.0, 1 - yd / P.v_y_max))
    # friction bounded by the friction cone, except while sticking (bounded by mu_stick)
    assert np.all(np.abs(fx) <= P.mu_stick * fy + 1e-9)
    assert set(np.unique(sn)) <= {0.0, 1.0}


def test_stick_spring_never_reverses():
    """Moving back towards the anchor faster than v_x_max: zero force, never a pull away."""
    fy_y = -0.01
    for dx, xd in [(0.01, -0.05), (-0.01, 0.05), (0.01, -0.03), (0.01, -0.01), (0.01, 0.02)]:
        fx, _, an, sn = contact_point_force(fy_y, 0.0, dx, xd, 0.0, 0.0, P)
        expected = -P.k_x * dx * max(0.0, 1 + math.copysign(1, dx) * xd / P.v_x_max)
        assert fx == pytest.approx(expected) and sn == 0.0 and an == 0.0
        assert fx * dx <= 0.0


# ---------------------------------------------------------------------------- 4. joint limits


def test_joint_limit_torque():
    lo, up, k, w = -0.2, 0.3, GEYER_JOINT_K, GEYER_JOINT_W_MAX
    assert k == pytest.approx(17.19, abs=0.01) and w == pytest.approx(math.radians(1.0))
    for ang in np.linspace(lo, up, 11):
        for rate in (-5.0, 0.0, 5.0):
            assert joint_limit_torque(ang, rate, lo, up) == 0.0
    # restoring outside, static value k * depth
    assert joint_limit_torque(lo - 0.1, 0.0, lo, up) == pytest.approx(k * 0.1)
    assert joint_limit_torque(up + 0.1, 0.0, lo, up) == pytest.approx(-k * 0.1)
    # damping grows moving deeper
    assert joint_limit_torque(lo - 0.1, -w, lo, up) == pytest.approx(2 * k * 0.1)
    assert joint_limit_torque(up + 0.1, w, lo, up) == pytest.approx(-2 * k * 0.1)
    # moving back out faster than w_max: zero (bracket negative, clipped), never pulls in
    assert joint_limit_torque(lo - 0.1, 2 * w, lo, up) == 0.0
    assert joint_limit_torque(up + 0.1, -2 * w, lo, up) == 0.0
    assert joint_limit_torque(lo - 0.1, 0.5 * w, lo, up) == pytest.approx(0.5 * k * 0.1)
    # None = no limit on that side; parameters are arguments
    assert joint_limit_torque(-10.0, 0.0, None, up) == 0.0
    assert joint_limit_torque(10.0, 0.0, lo, None) == 0.0
    assert joint_limit_torque(up + 0.1, 0.0, lo, up, k=100.0, w_max=1.0) == pytest.approx(-10.0)
    rng = np.random.default_rng(3)
    ang, rate = rng.uniform(-2, 2, 5000), rng.uniform(-1, 1, 5000)
    tau = joint_limit_torque(ang, rate, lo, up)
    assert np.all(tau[ang < lo] >= 0) and np.all(tau[ang > up] <= 0)
    assert np.all(tau[(ang >= lo) & (ang <= up)] == 0)


def test_geyer_limit_mapping():
    deg = math.degrees
    hip, knee, ankle = GEYER_LIMITS_RAD["hip"], GEYER_LIMITS_RAD["knee"], GEYER_LIMITS_RAD["ankle"]
    assert hip[1] is None and deg(hip[0]) == pytest.approx(-50.0)  # hip extension limit 50 deg
    assert knee[1] is None and deg(knee[0]) == pytest.approx(5.0)  # knee flexion >= 5 deg
    assert deg(ankle[0]) == pytest.approx(-40.0) and deg(ankle[1]) == pytest.approx(20.0)
    # straight knee / hip and right-angle ankle are 0 in our convention
    assert geyer_internal_to_ours_deg("knee", 180.0) == 0.0
    assert geyer_internal_to_ours_deg("hip", 180.0) == 0.0
    assert geyer_internal_to_ours_deg("ankle", 90.0) == 0.0
    # Geyer's initial swing hip 140 deg (flexed) -> +40 deg flexion; stance ankle 85 -> 5 deg dorsiflexion
    assert geyer_internal_to_ours_deg("hip", 140.0) == 40.0
    assert geyer_internal_to_ours_deg("ankle", 85.0) == 5.0
    # knee limit engages at flexion < 5 deg and pushes towards flexion
    kl, ku = knee
    assert joint_limit_torque(math.radians(6.0), 0.0, kl, ku) == 0.0
    assert joint_limit_torque(math.radians(4.0), 0.0, kl, ku) == pytest.approx(GEYER_JOINT_K * math.radians(1.0))
    assert joint_limit_torque(math.radians(-3.0), 0.0, kl, ku) > 0.0
    # hip: extension beyond 50 deg pushes to flexion; any flexion is free
    assert joint_limit_torque(math.radians(-55.0), 0.0, *hip) > 0.0
    assert joint_limit_torque(math.radians(120.0), 0.0, *hip) == 0.0
    # ankle: dorsiflexion beyond 20 deg pushes to plantarflexion, plantarflexion beyond 40 deg back
    assert joint_limit_torque(math.radians(25.0), 0.0, *ankle) < 0.0
    assert joint_limit_torque(math.radians(-45.0), 0.0, *ankle) > 0.0
    assert joint_limit_torque(math.radians(15.0), 0.0, *ankle) == 0.0


def test_joint_limit_torques_vector_order():
    from eom.derive import JOINTS

    assert JOINT_ORDER == JOINTS
    ang = np.radians([-60.0, 2.0, 25.0, 10.0, 20.0, -45.0])
    tau = joint_limit_torques(ang, np.zeros(6))
    assert tau.shape == (6,)
    assert tau[0] > 0 and tau[1] > 0 and tau[2] < 0 and tau[3] == 0 and tau[4] == 0 and tau[5] > 0


# ---------------------------------------------------------------------------- 5. SX vs float


def _contact_function(symbolic_params: bool = False):
    s = ca.SX.sym("s", 6)
    if symbolic_params:
        ps = ca.SX.sym("p", len(P.values()))
        p = ContactParams(*[ps[i] for i in range(len(P.values()))])
        out = contact_point_force(*[s[i] for i in range(6)], p)
        return ca.Function("contact", [s, ps], [ca.vertcat(*out)])
    out = contact_point_force(*[s[i] for i in range(6)], P)
    return ca.Function("contact", [s], [ca.vertcat(*out)])


def _branch_covering_inputs(rng, n):
    y = rng.uniform(-0.03, 0.01, n)
    yd = rng.uniform(-1.0, 0.1, n)
    x = rng.uniform(-1.0, 1.0, n)
    xd = rng.uniform(-0.1, 0.1, n)
    anchor = x + rng.uniform(-0.12, 0.12, n)
    sliding = rng.integers(0, 2, n).astype(float)
    return np.stack([y, yd, x, xd, anchor, sliding])


def test_sx_and_float_agree_contact():
    rng = np.random.default_rng(4)
    X = _branch_covering_inputs(rng, 4000)
    f = _contact_function()
    sx = np.array(f.map(X.shape[1])(X))
    num = np.array(contact_point_force(*X, P))
    assert np.allclose(sx, num, rtol=1e-12, atol=1e-9)
    scalar = [contact_point_force(*map(float, X[:, i]), P) for i in range(50)]
    assert np.allclose(np.array(scalar).T, num[:, :50], rtol=1e-12, atol=1e-9)
    # every branch was exercised
    in_c = X[0] < 0
    slid, slide_now = X[5] > 0.5, num[3] > 0.5
    assert np.any(in_c & ~slid & slide_now) and np.any(in_c & ~slid & ~slide_now)  # break / hold
    assert np.any(in_c & slid & ~slide_now) and np.any(in_c & slid & slide_now)  # re-stick / keep
    # symbolic parameters give the same graph values
    fp = _contact_function(symbolic_params=True)
    sxp = np.array(fp.map(X.shape[1])(X, np.array(P.values())))
    assert np.allclose(sxp, num, rtol=1e-12, atol=1e-9)
    # the graph is branch-free SX (no Python control flow on symbolic values)
    assert f.is_a("SXFunction")


def test_sx_and_float_agree_vector_and_joint_limits():
    rng = np.random.default_rng(5)
    pos, vel = ca.SX.sym("pos", 8), ca.SX.sym("vel", 8)
    anc, sld = ca.SX.sym("a", 4), ca.SX.sym("s", 4)
    fc = ca.Function("fc", [pos, vel, anc, sld], list(contact_forces(pos, vel, anc, sld, P)))
    for _ in range(20):
        pv = rng.uniform(-0.02, 0.02, 8)
        vv = rng.uniform(-0.1, 0.1, 8)
        av = pv[0::2] + rng.uniform(-0.05, 0.05, 4)
        sv = rng.integers(0, 2, 4).astype(float)
        got = [np.array(o).ravel() for o in fc(pv, vv, av, sv)]
        ref = contact_forces(pv, vv, av, sv, P)
        for g, r in zip(got, ref):
            assert np.allclose(g, r, rtol=1e-12, atol=1e-9)
        for i in range(4):
            one = contact_point_force(pv[2 * i + 1], vv[2 * i + 1], pv[2 * i], vv[2 * i], av[i], sv[i], P)
            assert ref[0][2 * i] == pytest.approx(one[0]) and ref[0][2 * i + 1] == pytest.approx(one[1])

    q, qd = ca.SX.sym("q", 6), ca.SX.sym("qd", 6)
    fj = ca.Function("fj", [q, qd], [joint_limit_torques(q, qd)])
    for _ in range(50):
        a, r = rng.uniform(-1.5, 1.5, 6), rng.uniform(-0.05, 0.05, 6)
        assert np.allclose(np.array(fj(a, r)).ravel(), joint_limit_torques(a, r), rtol=1e-12, atol=1e-12)


def test_damping_cap_changes_nothing_below_the_cap():
    capped = ContactParams(v_y_max=P.v_y_max, v_x_max=P.v_x_max, c_y_max=1e9, c_x_max=1e9)
    for args in [(-0.004, -0.2, 0.01, 0.05, 0.0, 0.0), (-0.01, 0.01, -0.02, -0.3, 0.0, 0.0)]:
        assert np.allclose(contact_point_force(*args, P), contact_point_force(*args, capped), rtol=1e-13)


def test_joint_limit_damping_cap_limits_the_damping_torque():
    # 0.1 rad beyond the knee limit, moving deeper at 1 rad/s: Geyer's damping is k d / w_max
    lo = GEYER_LIMITS_RAD["knee"][0]
    uncapped = joint_limit_torque(lo - 0.1, -1.0, lo, None)
    capped = joint_limit_torque(lo - 0.1, -1.0, lo, None, c_max=5.0)
    assert uncapped == pytest.approx(GEYER_JOINT_K * 0.1 * (1 + 1.0 / GEYER_JOINT_W_MAX))
    assert capped == pytest.approx(GEYER_JOINT_K * 0.1 + 5.0)
