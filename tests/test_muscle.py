"""Geyer-Herr Hill-type muscle with a linear tendon (neuromech.muscle): curve anchor points,
closed-form inverse, isometric equilibrium, the stiff fibre-length step against explicit Euler,
first-order convergence, exact activation dynamics, and SX/float agreement."""

import math

import casadi as ca
import numpy as np
import pytest

from neuromech.muscle import (
    FV_OVERSHOOT_SLOPE,
    L_NORM_MAX,
    L_NORM_MIN,
    HillParams,
    activation_step,
    buffer_elastic,
    contractile_force,
    fibre_length_step,
    fibre_velocity,
    force_length,
    force_velocity,
    force_velocity_inverse,
    mtu_force,
    parallel_elastic,
    tendon_force,
    tendon_stiffness_from_strain,
)

# Geyer's hip flexor (nms_model_MechInit.m, 2006) with a stiff linear tendon, the brief's stiff case.
HFL = HillParams(f_max=2000.0, l_opt=0.11, v_max=12.0, l_slack=0.10, k_se=3e5)
SOL = HillParams(f_max=4000.0, l_opt=0.04, v_max=6.0, l_slack=0.26, k_se=tendon_stiffness_from_strain(4000.0, 0.26))


def _equilibrium_mtu(l_ce: float, act: float, p: HillParams) -> float:
    """MTU length at which the tendon carries exactly act f_max f_L + f_max f_PE (no BE)."""
    l_norm = l_ce / p.l_opt
    f_iso = p.f_max * (act * force_length(l_norm, p.w, p.c) + parallel_elastic(l_norm, p.w))
    return l_ce + p.l_slack + f_iso / p.k_se


def _explicit_step(l_ce: float, act: float, l_mtu: float, dt: float, p: HillParams) -> float:
    return l_ce + dt * fibre_velocity(l_ce, act, l_mtu, p)[0]


# ----------------------------------------------------------------------------- curves


@pytest.mark.parametrize("w, c", [(0.56, 0.05), (0.4, 0.1)])
def test_force_length_peak_and_width(w, c):
    assert force_length(1.0, w, c) == pytest.approx(1.0, abs=1e-15)
    assert force_length(1.0 + w, w, c) == pytest.approx(c, rel=1e-13)
    assert force_length(1.0 - w, w, c) == pytest.approx(c, rel=1e-13)
    assert force_length(1.0 + 0.5 * w, w, c) < 1.0


def test_force_velocity_anchor_points():
    K, N = 5.0, 1.5
    eps = 1e-10
    assert force_velocity(0.0, K, N) == 1.0
    assert force_velocity(-eps, K, N) == pytest.approx(1.0, abs=1e-8)  # shortening branch, limit
    assert force_velocity(+eps, K, N) == pytest.approx(1.0, abs=1e-8)  # lengthening branch, limit
    assert force_velocity(-1.0, K, N) == pytest.approx(0.0, abs=1e-15)
    assert force_velocity(1.0, K, N) == pytest.approx(N, rel=1e-14)
    plateau = N + (N - 1.0) / (7.56 * K)
    assert plateau == pytest.approx(1.5132, abs=1e-4)
    assert force_velocity(1e9, K, N) == pytest.approx(plateau, rel=1e-9)
    # monotone increasing across both branches
    v = np.linspace(-1.0, 3.0, 401)
    assert np.all(np.diff([force_velocity(x, K, N) for x in v]) > 0)


@pytest.mark.parametrize("K, N", [(5.0, 1.5), (3.0, 1.8)])
def test_inverse_undoes_force_velocity_on_both_branches(K, N):
    for v in np.linspace(-1.0, 1.0, 201):
        assert force_velocity_inverse(force_velocity(v, K, N), K, N) == pytest.approx(v, abs=1e-12)


def test_inverse_continuation_above_n_is_shallow_continuous_and_finite():
    K, N = 5.0, 1.5
    assert force_velocity_inverse(N, K, N) == pytest.approx(1.0, abs=1e-14)
    assert force_velocity_inverse(N + 1e-9, K, N) == pytest.approx(1.0, abs=1e-9)  # continuous at N
    for f in (1.6, 3.0, 50.0):
        slope = force_velocity_inverse(f + 1.0, K, N) - force_velocity_inverse(f, K, N)
        assert slope == pytest.approx(FV_OVERSHOOT_SLOPE, rel=1e-9)
    plateau = N + (N - 1.0) / (7.56 * K)  # where the exact Aubert inverse has its pole
    for f in (plateau, 1e6):
        assert math.isfinite(force_velocity_inverse(f, K, N))
    assert force_velocity_inverse(0.0, K, N) == pytest.approx(-1.0)
    assert force_velocity_inverse(-0.5, K, N) == pytest.approx(-1.0)  # floored at f_V = 0


def test_passive_elements_and_linear_tendon():
    w = 0.56
    assert parallel_elastic(1.0, w) == 0.0 and parallel_elastic(0.7, w) == 0.0
    assert parallel_elastic(1.0 + w, w) == pytest.approx(1.0)
    assert parallel_elastic(1.2, w) == pytest.approx((0.2 / w) ** 2)
    assert buffer_elastic(1.0 - w, w) == 0.0 and buffer_elastic(1.0, w) == 0.0
    assert buffer_elastic(1.0 - 1.5 * w, w) == pytest.approx(1.0)
    assert tendon_force(0.09, 3e5, 0.10) == 0.0  # slack: no compression
    assert tendon_force(0.102, 3e5, 0.10) == pytest.approx(600.0)
    assert mtu_force(0.11, 0.212, HFL) == pytest.approx(3e5 * 0.002)
    assert tendon_stiffness_from_strain(2000.0, 0.10) == pytest.approx(2000.0 / 0.004)


# ----------------------------------------------------------------------------- fibre dynamics


@pytest.mark.parametrize("p", [HFL, SOL], ids=["HFL", "SOL"])
@pytest.mark.parametrize("l_norm, act", [(1.0, 0.01), (0.8, 0.3), (1.0, 1.0), (1.25, 0.5), (1.4, 0.01)])
def test_fibre_velocity_is_zero_at_isometric_equilibrium(p, l_norm, act):
    l_ce = l_norm * p.l_opt
    l_mtu = _equilibrium_mtu(l_ce, act, p)
    v, f_se = fibre_velocity(l_ce, act, l_mtu, p)
    assert v == pytest.approx(0.0, abs=1e-9)
    f_iso = p.f_max * (act * force_length(l_norm) + parallel_elastic(l_norm))
    assert f_se == pytest.approx(f_iso, rel=1e-12)
    # a longer MTU stretches the tendon more -> the fibre lengthens; shorter -> it shortens
    assert fibre_velocity(l_ce, act, l_mtu + 1e-5, p)[0] > 0.0
    assert fibre_velocity(l_ce, act, l_mtu - 1e-5, p)[0] < 0.0


def test_slack_tendon_gives_maximal_shortening_velocity():
    v, f_se = fibre_velocity(0.11, 0.5, 0.11 + 0.10 - 0.01, HFL)
    assert f_se == 0.0
    assert v == pytest.approx(-HFL.v_max * HFL.l_opt)


def test_zero_activation_is_floored_in_the_velocity_rule():
    l_ce, l_mtu = 0.9 * HFL.l_opt, 0.9 * HFL.l_opt + HFL.l_slack + 1e-4  # f_PE = 0: denominator act f_L
    v0, _ = fibre_velocity(l_ce, 0.0, l_mtu, HFL)
    assert math.isfinite(v0)
    assert v0 == fibre_velocity(l_ce, 0.01, l_mtu, HFL)[0]
    assert v0 != fibre_velocity(l_ce, 0.02, l_mtu, HFL)[0]


def _run(step, l0, n):
    out, l = [], l0
    for _ in range(n):
        l = step(l)
        out.append(l)
    return np.array(out)


def _sign_changes(e: np.ndarray) -> int:
    s = np.sign(e[np.abs(e) > 1e-12])
    return int(np.sum(s[1:] != s[:-1]))


def test_stiff_step_is_monotone_while_explicit_euler_oscillates():
    """act = 0.01, k_se = 3e5 N/m, dt = 0.5 ms: the fibre-tendon time constant is ~0.3-1 ms."""
    act, dt, l_eq = 0.01, 5e-4, HFL.l_opt
    l_mtu = _equilibrium_mtu(l_eq, act, HFL)
    d0 = 2e-5  # inside the stiff zone (f_V stays within [0, N])
    for limit in (True, False):
        e = _run(lambda x, lim=limit: fibre_length_step(x, act, l_mtu, dt, HFL, limit=lim), l_eq + d0, 40) - l_eq
        assert _sign_changes(e) == 0  # never crosses the equilibrium, like the exact solution
        assert np.all(np.diff(np.abs(e)) <= 1e-15) and abs(e[-1]) < 1e-9
    e_exp = _run(lambda x: _explicit_step(x, act, l_mtu, dt, HFL), l_eq + d0, 40) - l_eq
    assert _sign_changes(e_exp) >= 3  # oscillates about the equilibrium ...
    assert abs(e_exp[0]) > d0  # ... and the first step overshoots by more than the initial offset


def test_limiter_stops_rattling_after_a_large_offset():
    """From 1 mm off (slack tendon, saturated velocity, J = 0) a plain step jumps across the
    ~0.1 mm wide stiff zone; explicit Euler and the unlimited step keep rattling, the limited
    step lands on the equilibrium and stays there."""
    act, dt, l_eq = 0.01, 5e-4, HFL.l_opt
    l_mtu = _equilibrium_mtu(l_eq, act, HFL)
    for d0 in (1e-3, -1e-3, 5e-3):
        e_lim = _run(lambda x: fibre_length_step(x, act, l_mtu, dt, HFL), l_eq + d0, 40) - l_eq
        e_plain = _run(lambda x: fibre_length_step(x, act, l_mtu, dt, HFL, limit=False), l_eq + d0, 20) - l_eq
        e_exp = _run(lambda x: _explicit_step(x, act, l_mtu, dt, HFL), l_eq + d0, 40) - l_eq
        assert abs(e_lim[-1]) < 1e-9 and np.max(np.abs(e_lim[np.sign(e_lim) != np.sign(d0)]), initial=0.0) < 1e-6
        assert np.min(np.abs(e_plain[-6:])) > 5e-5 and _sign_changes(e_plain) >= 5
        assert np.min(np.abs(e_exp[-6:])) > 5e-5 and _sign_changes(e_exp) >= 10


def _explicit_reference(l0, act, l_mtu, p, t_end, dt=1e-6):
    """Explicit Euler with dt = 1e-6 s, run inside CasADi (mapaccum) for speed."""
    x = ca.SX.sym("x")
    f = ca.Function("euler", [x], [x + dt * fibre_velocity(x, act, l_mtu, p)[0]])
    n = int(round(t_end / dt))
    return float(f.mapaccum(n)(l0)[-1])


@pytest.mark.parametrize("limit", [True, False])
def test_step_converges_to_fine_reference_with_first_order_error(limit):
    act, t_end = 0.3, 0.02
    l_mtu = _equilibrium_mtu(HFL.l_opt, act, HFL)
    l0 = HFL.l_opt + 1e-3  # 1 mm long: tendon under-loaded, the fibre shortens towards l_opt
    ref = _explicit_reference(l0, act, l_mtu, HFL, t_end)
    assert abs(ref - l0) > 2e-4  # the fibre really moves
    errors = []
    for dt in (2e-3, 1e-3, 5e-4, 2.5e-4):
        n = int(round(t_end / dt))
        errors.append(abs(_run(lambda x, h=dt: fibre_length_step(x, act, l_mtu, h, HFL, limit=limit), l0, n)[-1] - ref))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(ratios > 1.7) and np.all(ratios < 2.4), (errors, ratios)


def test_step_clamps_to_positive_range():
    p = HFL
    assert fibre_length_step(0.02 * p.l_opt, 0.01, 0.5, 1e-2, p) >= L_NORM_MIN * p.l_opt
    assert fibre_length_step(3.5 * p.l_opt, 0.01, 2.0, 1e-4, p) <= L_NORM_MAX * p.l_opt


# ----------------------------------------------------------------------------- activation


def test_activation_step_matches_the_analytic_exponential_and_is_exact():
    tau, a0, s = 0.01, 0.05, 0.8
    for dt in (1e-4, 5e-4, 3e-3):
        assert activation_step(a0, s, dt, tau) == pytest.approx(s + (a0 - s) * math.exp(-dt / tau), rel=1e-15)
    a = a0
    for _ in range(100):  # 100 steps of 0.5 ms == one step of 50 ms == the exact solution
        a = activation_step(a, s, 5e-4, tau)
    exact = s + (a0 - s) * math.exp(-0.05 / tau)
    assert a == pytest.approx(exact, rel=1e-13)
    assert activation_step(a0, s, 0.05, tau) == pytest.approx(exact, rel=1e-15)


def test_activation_stimulation_is_clipped_to_geyer_range():
    assert activation_step(0.5, -3.0, 1.0, 0.01) == pytest.approx(0.01)  # floor: pre-stimulation 0.01
    assert activation_step(0.5, 7.0, 1.0, 0.01) == pytest.approx(1.0)
    assert activation_step(0.01, 0.0, 5e-4, 0.01) == pytest.approx(0.01, abs=1e-16)


# ----------------------------------------------------------------------------- SX == float


def _sx_equals_float(fun, args, n_sym=None):
    """Evaluate fun on floats and through an SX Function of its first n_sym args."""
    n_sym = len(args) if n_sym is None else n_sym
    syms = [ca.SX.sym(f"x{i}") for i in range(n_sym)]
    out_sym = fun(*syms, *args[n_sym:])
    outs = out_sym if isinstance(out_sym, tuple) else (out_sym,)
    assert all(isinstance(o, ca.SX) for o in outs)
    f = ca.Function("f", syms, list(outs))
    got = f(*args[:n_sym])
    got = got if isinstance(got, tuple) else (got,)
    want = fun(*args)
    want = want if isinstance(want, tuple) else (want,)
    for g, w in zip(got, want):
        assert isinstance(w, float)
        assert float(g) == pytest.approx(w, rel=1e-13, abs=1e-15)


@pytest.mark.parametrize("x", [0.3, 0.9, 1.0, 1.3])
def test_curves_accept_sx_and_match_floats(x):
    _sx_equals_float(force_length, (x, 0.56, 0.05))
    _sx_equals_float(parallel_elastic, (x, 0.56))
    _sx_equals_float(buffer_elastic, (x, 0.56))
    for v in (-0.7, -0.1, 0.0, 0.2, 3.0):
        _sx_equals_float(force_velocity, (v, 5.0, 1.5))
    for f in (0.0, 0.4, 1.0, 1.3, 1.5, 4.0):
        _sx_equals_float(force_velocity_inverse, (f, 5.0, 1.5))
    _sx_equals_float(tendon_force, (0.1 + 0.01 * x, 3e5, 0.1))


@pytest.mark.parametrize("l_norm, act, dl_mtu", [(1.0, 0.01, 1e-5), (0.8, 0.4, -2e-3), (1.3, 0.9, 0.0)])
def test_dynamics_accept_sx_and_match_floats(l_norm, act, dl_mtu):
    l_ce = l_norm * HFL.l_opt
    l_mtu = _equilibrium_mtu(l_ce, act, HFL) + dl_mtu
    _sx_equals_float(lambda *a: fibre_velocity(*a, HFL), (l_ce, act, l_mtu))
    _sx_equals_float(lambda *a: mtu_force(*a, HFL), (l_ce, l_mtu))
    _sx_equals_float(lambda *a: contractile_force(*a, HFL), (act, l_ce, -0.3))
    for limit in (True, False):
        _sx_equals_float(lambda *a, lim=limit: fibre_length_step(*a, HFL, limit=lim), (l_ce, act, l_mtu, 5e-4))
    _sx_equals_float(activation_step, (act, 0.6, 5e-4, 0.01))


def test_symbolic_parameters_are_inlined():
    """Optimised parameters (e.g. f_max, l_opt of the soleus) may themselves be SX symbols."""
    f_max, l_opt = ca.SX.sym("f_max"), ca.SX.sym("l_opt")
    p_sym = HillParams(f_max=f_max, l_opt=l_opt, v_max=6.0, l_slack=0.26, k_se=SOL.k_se)
    l_ce, act, l_mtu = 0.041, 0.2, 0.3015
    expr = fibre_length_step(l_ce, act, l_mtu, 5e-4, p_sym)
    assert isinstance(expr, ca.SX)
    f = ca.Function("f", [f_max, l_opt], [expr])
    assert float(f(SOL.f_max, SOL.l_opt)) == pytest.approx(fibre_length_step(l_ce, act, l_mtu, 5e-4, SOL), rel=1e-14)
    assert HFL.v_max_mps == pytest.approx(1.32)


def test_isometric_fibre_lengths_put_each_unit_at_zero_fibre_velocity():
    from neuromech.muscle import HillParams, fibre_velocity, isometric_fibre_lengths

    units = [(0.01, 0.30, HillParams(f_max=4000.0, l_opt=0.04, v_max=6.0, l_slack=0.26, k_se=4000.0 / (0.04 * 0.26))),
             (0.2, 0.36, HillParams(f_max=1500.0, l_opt=0.22, v_max=12.0, l_slack=0.13, k_se=1500.0 / (0.04 * 0.13))),
             (0.6, 0.33, HillParams(f_max=2000.0, l_opt=0.22, v_max=12.0, l_slack=0.10, k_se=2000.0 / (0.04 * 0.10)))]
    lengths = isometric_fibre_lengths(units)
    for (act, l_mtu, hp), lce in zip(units, lengths):
        v, f = fibre_velocity(lce, act, l_mtu, hp)
        assert abs(float(v)) < 1e-6 * hp.v_max * hp.l_opt
        assert 0.2 * hp.l_opt < lce < 2.0 * hp.l_opt
