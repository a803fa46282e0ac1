"""Perturbations as inputs of the compiled step (issue 18): pushes on the trunk, a ground
profile, a slope; the environment input leaves an unperturbed walk bit-identical."""

from __future__ import annotations

import numpy as np
import pytest

import neuromech as nm
from eom.params import total_mass
from neuromech.environment import Ground, Perturbations, Push, read_ground_csv
from neuromech.params import PARAM_NAMES, nominal_params
from neuromech.runner import initial_state

CFG = nm.SimConfig(push_slots=4, ground_knots=16)


@pytest.fixture(scope="module")
def p():
    return nominal_params()


def _momentum(res, p) -> np.ndarray:
    """Whole-body linear momentum (N s) at each record, from the recorded centre-of-mass velocity."""
    m = total_mass(dict(zip(PARAM_NAMES, p)))
    return m * np.column_stack([res.y("com_vx"), res.y("com_vy")])


def _flight_start(p) -> np.ndarray:
    """The start state lifted 0.5 m: the body flies, no ground force."""
    x = initial_state(p, CFG)
    x[1] += 0.5
    return x


def test_an_empty_environment_walks_bit_identically_to_the_plain_walker(p):
    plain = nm.run(p, 1.0)
    env = nm.run(p, 1.0, cfg=CFG, perturbations=Perturbations())
    assert env.cfg.perturbable and not plain.cfg.perturbable
    np.testing.assert_array_equal(env.X, plain.X)
    np.testing.assert_array_equal(env.Y, plain.Y)


def test_a_push_in_flight_changes_the_momentum_by_its_impulse(p):
    """In flight only gravity and the push act on the body: the pushed and the free flight's
    momenta differ by the push's impulse."""
    push = Push(at=0.02, duration=0.1, fx=100.0, fy=60.0)
    x0 = _flight_start(p)
    free = nm.run(p, 0.15, cfg=CFG, x0=x0, perturbations=Perturbations())
    pushed = nm.run(p, 0.15, cfg=CFG, x0=x0, perturbations=push)
    assert free.completed and pushed.completed
    grf = [c for c in pushed.y_names if c.startswith("grf_")]
    assert np.max(np.abs(pushed.Y[:, [pushed.y_names.index(c) for c in grf]])) == 0.0  # really in flight
    dp = (_momentum(pushed, p)[-1] - _momentum(pushed, p)[0]) - (_momentum(free, p)[-1] - _momentum(free, p)[0])
    np.testing.assert_allclose(dp, push.impulse, rtol=0.01)


def test_a_slope_tilts_gravity_along_the_walking_direction(p):
    """In flight on a 10-degree incline the body loses m g sin(a) T of forward momentum more
    than on level ground, and its vertical momentum changes by m g (1 - cos a) T less."""
    x0 = _flight_start(p)
    m = total_mass(dict(zip(PARAM_NAMES, p)))
    level = nm.run(p, 0.1, cfg=CFG, x0=x0, perturbations=Perturbations())
    up = nm.run(p, 0.1, cfg=CFG, x0=x0, perturbations=Perturbations(slope_deg=10.0))
    dp = (_momentum(up, p)[-1] - _momentum(up, p)[0]) - (_momentum(level, p)[-1] - _momentum(level, p)[0])
    a, g, T = np.radians(10.0), p[PARAM_NAMES.index("g")], up.t[-1]
    np.testing.assert_allclose(dp, [-m * g * np.sin(a) * T, m * g * (1 - np.cos(a)) * T], rtol=0.01)


def test_a_forward_push_speeds_the_walker_up(p):
    base = nm.run(p, 1.5, cfg=CFG, perturbations=Perturbations())
    pushed = nm.run(p, 1.5, cfg=CFG, perturbations=[Push(0.5, 0.1, 100.0)])
    after = base.t > 0.6
    assert np.all(pushed.y("com_vx")[base.t <= 0.5] == base.y("com_vx")[base.t <= 0.5])  # nothing before it
    assert np.mean(pushed.y("com_vx")[after] - base.y("com_vx")[after]) > 0.05


def test_the_feet_stand_on_a_raised_ground():
    """Ground raised by 3 cm from x = 1.2 m: once both feet stand there, the body's centre of
    mass walks about 3 cm higher than on the level.  Walked by session 7's nominal set: the
    shipped one (session 8's human-energetics walker) falls on a step of 1 cm there, in its
    second stride (issue 18)."""
    from tests._previous import PREVIOUS_NOMINAL

    p = nm.load_params(PREVIOUS_NOMINAL)
    high = 0.03
    ground = Ground((1.2, 1.21), (0.0, high))
    base = nm.run(p, 3.0, cfg=CFG, perturbations=Perturbations())
    raised = nm.run(p, 3.0, cfg=CFG, perturbations=ground)
    assert raised.completed
    before, late = raised.t < 0.5, raised.t > 2.0  # on the old ground; both feet on the raised one
    np.testing.assert_array_equal(raised.X[before], base.X[before])
    assert raised.y("com_x")[late].min() > 2.0
    lift = np.mean(raised.y("com_y")[late]) - np.mean(base.y("com_y")[late])
    assert 0.5 * high < lift < 1.5 * high


def test_a_ground_file_is_read_and_bad_profiles_are_refused_by_name(tmp_path):
    f = tmp_path / "g.csv"
    f.write_text("x_m,height_m\n2,0\n2.01,-0.02\n5,-0.02\n")
    g = read_ground_csv(f)
    assert g.at(3.0) == pytest.approx(-0.02) and g.at(0.0) == 0.0
    with pytest.raises(ValueError, match="not monotonic"):
        Ground((2.0, 3.0, 2.5), (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="height"):
        Ground((2.0, 3.0), (0.0, float("nan")))
    with pytest.raises(ValueError, match="height must be 0"):
        Ground((0.5, 0.6), (0.0, 0.01))  # under the start


def test_bad_pushes_are_refused_by_name(p):
    with pytest.raises(ValueError, match="in the past"):
        Push(-0.1, 0.1, 100.0)
    with pytest.raises(ValueError, match="fx"):
        Push(1.0, 0.1, float("nan"))
    with pytest.raises(ValueError, match="beyond the duration"):
        nm.run(p, 1.0, perturbations=[Push(0.95, 0.1, 100.0)])


def test_the_robust_candidate_survives_the_issues_pushes_that_topple_the_shipped_set():
    """Issue 18's ±100 N x 0.1 s pushes at four phases a quarter stride apart (after 3 s, as the
    study places them): the robust search's candidate (``results/human_candidates/robust_nsga.json``)
    survives at least 7 of the 8, the shipped nominal set at most half of them."""
    from pathlib import Path

    from neuromech.inputs import load_params
    from studies.perturbations import reference_stride

    robust = load_params(Path(__file__).resolve().parents[1] / "results" / "human_candidates" / "robust_nsga.json",
                         None, warn=False)

    def survived(q) -> int:
        t0, stride, _, _ = reference_stride(nm.run(q, 8.0, cfg=CFG))
        runs = [nm.run(q, t0 + k * stride / 4 + 3.0, cfg=CFG, perturbations=[Push(t0 + k * stride / 4, 0.1, f)])
                for k in range(4) for f in (100.0, -100.0)]
        return sum(r.completed for r in runs)

    assert survived(robust) >= 7 and survived(nominal_params()) <= 4


def test_on_a_slope_the_reflexes_sense_the_trunk_pitch_from_gravitys_vertical(p):
    """Tilted gravity: the walker's y axis is the slope's normal, and true vertical leans forward
    by the slope's angle from it.  The pitch the reflexes read (the balance law's, and through it
    the swing thighs' world angles) is the HAT's from true vertical: q's pitch minus the slope, so a
    trunk upright in gravity senses 0 on any slope (Geyer & Herr's vestibular reference)."""
    import casadi as ca

    from neuromech.walker import PITCH, state_layout, terms

    L = state_layout(CFG)
    x, e = ca.SX.sym("x", L.size), ca.SX.sym("e", CFG.n_env)
    sensed = ca.Function("sensed", [x, e], [terms(x, p, CFG, e).pitch])
    x0 = initial_state(p, CFG)
    for deg in (-2.0, 0.0, 5.0):
        a = np.radians(deg)
        xa = x0.copy()
        xa[L["q"].start + PITCH] = a + 0.03  # leaning 0.03 rad forward of true vertical
        ev = Perturbations(slope_deg=deg).vector(CFG.push_slots, CFG.ground_knots, CFG.dt)
        assert float(sensed(xa, ev)) == pytest.approx(0.03, abs=1e-12), deg


def test_the_push_off_speed_law_scales_the_soleus_feedback_by_the_speed_error(p):
    """``APF_speed_gain`` g scales the stance soleus feedback by max(0, 1 + g (APF_speed_ref - v)),
    v the centre of mass's forward velocity: linear in g, above 1 when slower than the reference,
    clipped at 0; g = 0 leaves it (and every walk: tests/test_golden.py) unchanged."""
    import casadi as ca

    from neuromech.params import PARAM_INDEX
    from neuromech.walker import state_layout, terms

    cfg = nm.SimConfig()
    L = state_layout(cfg)
    x = ca.SX.sym("x", L.size)
    walk = nm.run(p, 1.0, cfg=cfg)
    k = int(np.argmax(walk.y("apf_fb_force_r") > 0.05))  # a state in the right leg's stance feedback
    x0, v = walk.X[k], float(walk.y("com_vx")[k])

    def feedback(gain: float, ref: float) -> float:
        q = p.copy()
        q[PARAM_INDEX["APF_speed_gain"]], q[PARAM_INDEX["APF_speed_ref"]] = gain, ref
        fb = terms(x, q, cfg).legs["r"].controls.feedback
        return float(ca.Function("fb", [x], [fb.force + fb.velocity + fb.length])(x0))

    base = feedback(0.0, 1.25)
    assert base > 0.05
    up1, up2 = feedback(1.0, v + 0.2) / base, feedback(2.0, v + 0.2) / base
    assert up1 == pytest.approx(1.2, rel=1e-9) and up2 == pytest.approx(1.4, rel=1e-9)
    assert feedback(5.0, v - 0.5) == 0.0
