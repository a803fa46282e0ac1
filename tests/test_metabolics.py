"""Metabolic power models (neuromech.metabolics): Krishnaswamy's phi and power, Umberger 2003,
the Anderson-Pandy (Bhargava-style) model, their clamps, and SX/float agreement."""

import math

import casadi as ca
import numpy as np
import pytest

from neuromech.metabolics import (
    DEFAULT_SLOW_TWITCH_FRACTION,
    MAX_SLOW_TWITCH_SHORTENING,
    basal_power,
    bhargava2004_power,
    bhargava2004_rates,
    krishnaswamy_phi,
    krishnaswamy_power,
    muscle_mass,
    umberger2003_power,
    umberger2003_rates,
)

F_MAX, L_OPT, V_MAX_NORM = 2000.0, 0.11, 12.0  # Geyer's hip flexor (nms_model_MechInit.m, 2006)
MASS = muscle_mass(F_MAX, L_OPT)


# ----------------------------------------------------------------------------- Krishnaswamy


def test_phi_is_0_07_at_zero_from_both_branches():
    assert krishnaswamy_phi(0.0) == pytest.approx(0.07, abs=1e-15)
    assert krishnaswamy_phi(1e-10) == pytest.approx(0.07, abs=1e-9)
    assert krishnaswamy_phi(-1e-10) == pytest.approx(0.07, abs=1e-9)


def test_phi_is_nearly_c1_at_zero():
    h = 1e-7
    right = (krishnaswamy_phi(h) - krishnaswamy_phi(0.0)) / h
    left = (krishnaswamy_phi(0.0) - krishnaswamy_phi(-h)) / h
    assert right == pytest.approx(1.28, abs=1e-5)  # 0.16 * 8
    assert left == pytest.approx(1.27, abs=1e-5)  # -0.11 + 0.06 * 23
    assert abs(right - left) < 0.02


def test_phi_saturates_at_0_23_for_fast_shortening():
    v = np.linspace(0.0, 3.0, 301)
    phi = np.array([krishnaswamy_phi(x) for x in v])
    assert np.all(np.diff(phi) > 0) and np.all(phi < 0.23)
    assert krishnaswamy_phi(3.0) == pytest.approx(0.23, abs=1e-11)
    assert krishnaswamy_phi(1e3) == pytest.approx(0.23, abs=1e-15)


def test_lengthening_is_cheaper_than_isometric():
    assert krishnaswamy_phi(-0.1) == pytest.approx(0.01 + 0.011 + 0.06 * math.exp(-2.3), rel=1e-14)
    assert krishnaswamy_phi(-0.1) == pytest.approx(0.027, abs=5e-4)
    for v in np.linspace(-0.5, -0.005, 50):
        assert krishnaswamy_phi(v) < krishnaswamy_phi(0.0)


def test_krishnaswamy_power_is_linear_in_activation_and_fmax_and_uses_our_sign():
    v_max = V_MAX_NORM * L_OPT
    v_ce = -0.3 * v_max  # shortening at 0.3 v_max in the muscle.py convention
    p = krishnaswamy_power(0.4, F_MAX, v_max, v_ce)
    assert p == pytest.approx(0.4 * F_MAX * v_max * krishnaswamy_phi(0.3), rel=1e-14)
    assert krishnaswamy_power(0.8, F_MAX, v_max, v_ce) == pytest.approx(2 * p, rel=1e-14)
    assert krishnaswamy_power(0.4, 3 * F_MAX, v_max, v_ce) == pytest.approx(3 * p, rel=1e-14)
    assert krishnaswamy_power(0.4, F_MAX, v_max, +0.1 * v_max) < krishnaswamy_power(0.4, F_MAX, v_max, 0.0) < p


# ----------------------------------------------------------------------------- Umberger 2003


def _um(u=1.0, a=1.0, l_norm=1.0, v=0.0, f=F_MAX, f_iso=1.0, f_ft=0.5, **kw):
    return umberger2003_rates(u, a, l_norm, v, f, f_iso, MASS, f_ft, V_MAX_NORM, l_opt=L_OPT, **kw)


@pytest.mark.parametrize("f_ft", [0.2, 0.5, 0.8])
def test_umberger_isometric_maximal_heat_rate(f_ft):
    r = _um(f_ft=f_ft)
    assert r.total / MASS == pytest.approx((128 * f_ft + 25) * 1.5, rel=1e-14)
    assert r.shortening_lengthening == 0.0 and r.work == 0.0
    if f_ft == 0.5:
        assert r.total / MASS == pytest.approx(133.5, rel=1e-14)


def test_umberger_shortening_adds_heat_and_positive_work():
    v = -2.0  # l_opt/s, shortening
    r, iso = _um(v=v, f=800.0), _um(f=800.0)
    alpha_st, alpha_ft = 100.0 / (V_MAX_NORM / 2.5), 153.0 / V_MAX_NORM
    assert r.shortening_lengthening / MASS == pytest.approx((alpha_st * 2 * 0.5 + alpha_ft * 2 * 0.5) * 1.5, rel=1e-14)
    assert r.work == pytest.approx(800.0 * 2.0 * L_OPT, rel=1e-14)  # -F v_CE with v_CE = v l_opt
    assert r.total > iso.total + r.work


def test_umberger_caps_slow_twitch_shortening_heat_at_100_w_per_kg():
    v = -10.0  # -alpha_ST v = 208 W/kg > 100
    r = _um(v=v, f=0.0)
    alpha_ft = 153.0 / V_MAX_NORM
    expected = (MAX_SLOW_TWITCH_SHORTENING * 0.5 + alpha_ft * 10 * 0.5) * 1.5
    assert r.shortening_lengthening / MASS == pytest.approx(expected, rel=1e-14)


def test_umberger_lengthening_heat_and_negative_work():
    alpha_st = 100.0 / (V_MAX_NORM / 2.5)
    r = _um(v=1.0, f=1000.0)
    assert r.shortening_lengthening / MASS == pytest.approx(4 * alpha_st * 1.5, rel=1e-14)  # UM2003: 4 alpha_ST
    assert _um(v=1.0, lengthening_factor=0.3).shortening_lengthening / MASS == pytest.approx(0.3 * alpha_st * 1.5)
    assert r.work == pytest.approx(-1000.0 * L_OPT, rel=1e-14)  # negative work included by default
    assert _um(v=1.0, f=1000.0, include_negative_work=False).work == 0.0


def test_umberger_long_fibre_modifications_and_effective_activation():
    base = (128 * 0.5 + 25) * 1.5
    long_ = _um(l_norm=1.2, f_iso=0.6, v=-1.0)
    short = _um(l_norm=1.0, f_iso=0.6, v=-1.0)
    assert long_.activation_maintenance / MASS == pytest.approx((0.4 + 0.6 * 0.6) * base, rel=1e-14)
    assert long_.shortening_lengthening == pytest.approx(0.6 * short.shortening_lengthening, rel=1e-14)
    # A = u if u > a, else (u + a)/2
    assert _um(u=0.6, a=0.2).activation_maintenance / MASS == pytest.approx(base * 0.6**0.6, rel=1e-14)
    assert _um(u=0.2, a=0.6).activation_maintenance / MASS == pytest.approx(base * 0.4**0.6, rel=1e-14)


def test_umberger_heat_floor_for_tiny_activation():
    r = _um(u=1e-6, a=1e-6, f=0.0)
    assert r.activation_maintenance / MASS < 1.0
    assert r.total == pytest.approx(1.0 * MASS, rel=1e-14)
    assert umberger2003_power(0.0, 0.0, 1.0, 0.0, 0.0, 1.0, MASS, 0.5, V_MAX_NORM, l_opt=L_OPT) == pytest.approx(MASS)


# ----------------------------------------------------------------------------- Bhargava / Anderson-Pandy


def _bh(u=1.0, a=1.0, l_norm=1.0, v=0.0, f=F_MAX, f_iso=1.0, f_st=0.5, shortening="simple", **kw):
    return bhargava2004_rates(u, a, l_norm, v, f, f_iso, MASS, f_st, shortening, **kw)


@pytest.mark.parametrize("f_st", [0.5, 0.8])
def test_bhargava_activation_and_maintenance_at_full_excitation(f_st):
    r = _bh(f_st=f_st)
    expected = 40 * f_st + 133 * (1 - f_st) + 74 * f_st + 111 * (1 - f_st)
    assert (r.activation + r.maintenance) / MASS == pytest.approx(expected, rel=1e-14)
    assert r.activation / MASS == pytest.approx(40 * f_st + 133 * (1 - f_st), rel=1e-14)
    assert r.total / MASS == pytest.approx(expected, rel=1e-14)  # isometric: no shortening heat, no work
    if f_st == 0.5:
        assert expected == 179.0


def test_bhargava_maintenance_length_dependence():
    full = _bh().maintenance
    for l_norm, g in [(0.3, 0.5), (0.5, 0.5), (0.8, 0.8), (1.25, 0.5), (1.5, 0.0), (2.0, 0.0)]:
        assert _bh(l_norm=l_norm).maintenance == pytest.approx(g * full, rel=1e-14, abs=1e-14)


def test_bhargava_shortening_heat_options():
    f_act, f_pass, v = 1000.0, 100.0, -0.3
    simple = _bh(v=v, f=f_act, f_passive=f_pass)
    assert simple.shortening == pytest.approx(0.25 * (f_act + f_pass) * 0.3, rel=1e-14)  # Anderson & Pandy
    assert simple.work == pytest.approx(f_act * 0.3, rel=1e-14)
    lengthening = _bh(v=+0.1, f=f_act, u=1.0)  # work -100 W, A + M = 167 W: clamp inactive
    assert lengthening.shortening == 0.0 and lengthening.total > 0.0  # simple: no lengthening heat
    fd = _bh(a=0.7, v=v, f=f_act, f_iso=0.9, f_passive=f_pass, shortening="force_dependent", f_max=F_MAX)
    assert fd.shortening == pytest.approx((0.16 * 0.7 * 0.9 * F_MAX + 0.18 * (f_act + f_pass)) * 0.3, rel=1e-14)
    fd_len = _bh(v=0.1, f=f_act, shortening="force_dependent", f_max=F_MAX)
    assert fd_len.shortening == pytest.approx(-0.157 * f_act * 0.1, rel=1e-14)


def test_bhargava_total_power_clamp_engages_for_fast_lengthening():
    f_act, v = 1000.0, 0.5  # lengthening at 0.5 m/s: -500 W of work
    r = _bh(u=0.1, a=0.1, v=v, f=f_act)
    assert r.work == pytest.approx(-500.0)
    assert r.activation + r.maintenance + r.work < 0.0  # would be negative without the clamp
    assert r.shortening == pytest.approx(-(r.activation + r.maintenance + r.work), rel=1e-14)
    assert r.total == pytest.approx(0.0, abs=1e-12)
    no_neg = _bh(u=0.1, a=0.1, v=v, f=f_act, include_negative_work=False)
    assert no_neg.work == 0.0 and no_neg.shortening == 0.0 and no_neg.total > 0.0


def test_bhargava_heat_floor_and_option_validation():
    assert _bh(u=0.0, a=0.0, f=0.0).total == pytest.approx(1.0 * MASS, rel=1e-14)
    assert bhargava2004_power(0.0, 0.0, 1.0, 0.0, 0.0, 1.0, MASS) == pytest.approx(MASS, rel=1e-14)
    with pytest.raises(ValueError, match="shortening"):
        _bh(shortening="fancy")
    with pytest.raises(ValueError, match="f_max"):
        _bh(shortening="force_dependent")


# ----------------------------------------------------------------------------- helpers and tables


def test_muscle_mass_basal_rate_and_fibre_type_table():
    assert MASS == pytest.approx(F_MAX / 0.25e6 * 1059.7 * L_OPT, rel=1e-15)
    assert MASS == pytest.approx(0.932536, rel=1e-12)
    assert basal_power(80.0) == pytest.approx(96.0)
    assert set(DEFAULT_SLOW_TWITCH_FRACTION) >= {"soleus", "gluteus_maximus", "iliopsoas", "vasti", "hamstrings",
                                                 "rectus_femoris", "tibialis_anterior", "gastrocnemius"}
    assert all(0.0 < f < 1.0 for f in DEFAULT_SLOW_TWITCH_FRACTION.values())
    assert max(DEFAULT_SLOW_TWITCH_FRACTION, key=DEFAULT_SLOW_TWITCH_FRACTION.get) == "soleus"


# ----------------------------------------------------------------------------- SX == float


def _agree(fun, args):
    syms = [ca.SX.sym(f"x{i}") for i in range(len(args))]
    expr = fun(*syms)
    assert isinstance(expr, ca.SX)
    got = float(ca.Function("f", syms, [expr])(*args))
    want = fun(*args)
    assert isinstance(want, float)
    assert got == pytest.approx(want, rel=1e-13, abs=1e-13)


@pytest.mark.parametrize("v", [-3.0, -0.4, -1e-3, 0.0, 0.2, 2.0])
def test_all_models_accept_sx_and_match_floats(v):
    v_max = V_MAX_NORM * L_OPT
    _agree(krishnaswamy_phi, (v,))
    _agree(krishnaswamy_power, (0.3, F_MAX, v_max, v * v_max))
    for l_norm in (0.8, 1.2):
        for args in [(1.0, 0.5), (0.2, 0.6), (1e-4, 1e-4)]:
            um = (*args, l_norm, v / L_OPT, 900.0, 0.7, MASS, 0.45, V_MAX_NORM)
            _agree(lambda *x: umberger2003_power(*x, l_opt=L_OPT), um)
            _agree(lambda *x: umberger2003_power(*x, False, l_opt=L_OPT), um)
            _agree(lambda *x: umberger2003_rates(*x, l_opt=L_OPT).shortening_lengthening, um)
            bh = (*args, l_norm, v, 900.0, 0.7, MASS, 0.6)
            _agree(bhargava2004_power, bh)
            _agree(lambda *x: bhargava2004_power(*x, "force_dependent", f_passive=50.0, f_max=F_MAX), bh)
            _agree(lambda *x: bhargava2004_rates(*x, include_negative_work=False).shortening, bh)
    _agree(muscle_mass, (F_MAX, L_OPT))
    _agree(basal_power, (75.0,))
