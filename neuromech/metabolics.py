"""Metabolic power of one muscle [W]: Krishnaswamy et al. 2011 (Endo & Herr's eq. 13),
Umberger et al. 2003, and the Anderson-Pandy (Bhargava-style) model.

All functions use CasADi operations without Python control flow on their arguments, so they
accept CasADi ``SX``/``MX`` scalars (to be inlined in the compiled simulation step) as well as
floats, for which they return floats.  Python-level *options* (strings, booleans) select a
variant when the expression is built.

Sign conventions: fibre velocities are **negative for shortening** (as in
:mod:`neuromech.muscle`), except for :func:`krishnaswamy_phi`, whose argument is positive for
shortening as in the source; :func:`krishnaswamy_power` does the conversion.

Per-muscle rates exclude the whole-body basal rate; add :func:`basal_power` once per body.
Fibre-type fractions and other per-muscle constants belong to the parameter tables;
:data:`DEFAULT_SLOW_TWITCH_FRACTION` only collects literature values for them.

Sources: Krishnaswamy P, Brown EN, Herr HM (2011) Human leg model predicts ankle muscle-tendon
morphology, state, roles and energetics in walking, PLoS Comput Biol 7(3):e1001107 (its formula
as implemented in public MATLAB code); Umberger BR, Gerritsen KGM, Martin PE (2003) A model of
human muscle energy expenditure, Comput Methods Biomech Biomed Engin 6(2):99-111, and Umberger BR
(2010) Stance and swing phase costs in human walking, J R Soc Interface 7(50):1329-1340;
Bhargava LJ, Pandy MG, Anderson FC (2004) A phenomenological model for estimating metabolic
energy consumption in muscle contraction, J Biomech 37(1):81-88; as implemented in OpenSim's
``Umberger2010MuscleMetabolicsProbe.cpp`` and ``Bhargava2004Metabolics.cpp``
(opensim-org/opensim-core) and A. Falisse's ``getMetabolicEnergySmooth2003all.m`` /
``...2004all.m`` (antoinefalisse/3dpredictsim).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import casadi as ca

Scalar = float | ca.SX | ca.MX | ca.DM

#: Specific tension [Pa] and density [kg/m^3] of muscle (OpenSim defaults; Falisse uses 1058.7).
SPECIFIC_TENSION = 0.25e6
MUSCLE_DENSITY = 1059.7
#: Minimum total heat rate of a muscle [W/kg muscle] (Umberger 2003 p. 104, as in OpenSim).
MIN_HEAT_RATE = 1.0
#: OpenSim's cap on the unscaled slow-twitch shortening heat rate [W/kg] (Umberger probes).
MAX_SLOW_TWITCH_SHORTENING = 100.0

#: Slow-twitch (type I) fibre fraction, by muscle (group).  Values [C] from
#: antoinefalisse/3dpredictsim ``MetabolicEnergy/getSlowTwitchRatios.m``, which cites
#: Uchida et al. 2016 and uses 0.5 "when no data were available"; the primary histology is
#: said to be Johnson et al. 1973 [M, unverified].  Groups are the mean of their members in that
#: file.  Which Endo & Herr unit stands for which muscle: ``neuromech.mtu.UNITS`` (``Unit.muscle``).
DEFAULT_SLOW_TWITCH_FRACTION: dict[str, float] = {
    "soleus": 0.803,
    "gastrocnemius": 0.5365,  # mean of medial 0.566 and lateral 0.507
    "tibialis_anterior": 0.70,
    "vasti": 0.5003,  # mean of medialis 0.503, intermedius 0.543, lateralis 0.455
    "rectus_femoris": 0.3865,
    "hamstrings": 0.4867,  # mean of semimembranosus 0.4925, semitendinosus 0.425, biceps femoris LH 0.5425
    "biceps_femoris_short": 0.529,  # short head
    "gluteus_maximus": 0.55,
    "iliopsoas": 0.50,  # iliacus and psoas: 0.5 in the file, possibly its "no data" default
}


def _out(x):
    """Return 1x1 numeric CasADi results as float (SX/MX pass through unchanged)."""
    if isinstance(x, ca.DM) and x.numel() == 1:
        return float(x)
    return x


# ----------------------------------------------------------------------------- helpers


def muscle_mass(f_max: Scalar, l_opt: Scalar, sigma: Scalar = SPECIFIC_TENSION, rho: Scalar = MUSCLE_DENSITY) -> Scalar:
    """Muscle mass [kg] = PCSA * rho * l_opt with PCSA = f_max / sigma (f_max [N], l_opt [m],
    sigma [Pa], rho [kg/m^3]); OpenSim's default estimate."""
    return f_max / sigma * rho * l_opt


def basal_power(body_mass: Scalar, rate: Scalar = 1.2, exponent: Scalar = 1.0) -> Scalar:
    """Whole-body basal metabolic rate [W] = rate * body_mass**exponent (OpenSim defaults 1.2 W/kg,
    exponent 1; Umberger 2003 p. 105).  Not part of any per-muscle function here."""
    return rate * body_mass**exponent


# ----------------------------------------------------------------------------- Krishnaswamy 2011


def krishnaswamy_phi(v_short: Scalar) -> Scalar:
    """Normalised metabolic power phi [dimensionless] of Krishnaswamy, Brown & Herr 2011.

    ``v_short = v_CE / v_max`` (v_max in m/s), **positive for shortening**.
    Shortening (v >= 0): ``0.23 - 0.16 exp(-8 v)``, saturating at 0.23.
    Lengthening (v < 0): ``0.01 - 0.11 v + 0.06 exp(23 v)`` (cheaper than isometric for
    -0.54 < v < 0, minimum ~0.027 near v = -0.11).  phi(0) = 0.07 on both branches; the slopes
    at 0 are 1.28 and 1.27 (Krishnaswamy et al. 2011, as implemented in public MATLAB code).
    """
    vp = ca.fmax(v_short, 0.0)
    vn = ca.fmin(v_short, 0.0)
    short = v_short >= 0.0
    e = ca.exp(ca.if_else(short, -8.0 * vp, 23.0 * vn))  # one exp: each branch's, on its own side
    shortening = 0.23 - 0.16 * e
    lengthening = 0.01 - 0.11 * vn + 0.06 * e
    return _out(ca.if_else(short, shortening, lengthening))


def krishnaswamy_power(act: Scalar, f_max: Scalar, v_max_mps: Scalar, v_ce: Scalar) -> Scalar:
    """Metabolic power [W] = act f_max v_max phi(-v_ce / v_max) (Endo & Herr 2014 eq. 13,
    from Krishnaswamy et al. 2011, PLoS Comput Biol 7:e1001107).

    ``act`` activation [0..1], ``f_max`` [N], ``v_max_mps`` maximum shortening velocity [m/s]
    (= v_max [l_opt/s] * l_opt), ``v_ce`` fibre velocity [m/s] **negative for shortening**
    (the :mod:`neuromech.muscle` convention), hence the minus sign in phi's argument.
    """
    return _out(act * f_max * v_max_mps * krishnaswamy_phi(-v_ce / v_max_mps))


# ----------------------------------------------------------------------------- Umberger 2003


class UmbergerRates(NamedTuple):
    """Umberger 2003 rates of one muscle, all in W (heat terms before the 1 W/kg floor)."""

    activation_maintenance: Scalar
    shortening_lengthening: Scalar
    work: Scalar
    total: Scalar  #: max(heat, 1 W/kg * mass) + work


def umberger2003_rates(excitation: Scalar, act: Scalar, l_norm: Scalar, v_ce_norm_lopt_per_s: Scalar,
                       f_ce_active: Scalar, f_iso: Scalar, muscle_mass: Scalar, fast_twitch_fraction: Scalar,
                       v_max_norm: Scalar, include_negative_work: bool = True, *, l_opt: Scalar,
                       lengthening_factor: Scalar = 4.0, aerobic_factor: Scalar = 1.5) -> UmbergerRates:
    """Umberger, Gerritsen & Martin 2003 metabolic rates of one muscle (module docstring: sources).

    Arguments: ``excitation`` u and ``act`` a [0..1]; ``l_norm`` = l_CE/l_opt;
    ``v_ce_norm_lopt_per_s`` = v_CE/l_opt [l_opt/s], **positive for lengthening** (Umberger's
    normalisation, not v/v_max); ``f_ce_active`` active contractile force [N] (no passive part;
    :func:`neuromech.muscle.contractile_force`); ``f_iso`` active force-length multiplier f_L
    [dimensionless]; ``muscle_mass`` [kg] (:func:`muscle_mass`); ``fast_twitch_fraction`` f_FT;
    ``v_max_norm`` maximum shortening velocity [l_opt/s], taken as the fast-twitch one, the
    slow-twitch one being v_max_norm/2.5 (Falisse's UM2003 and OpenSim's UM2010; the older
    OpenSim "2003" probe splits it as v_max/(1 + 1.5 f_FT) instead); ``l_opt`` [m] converts the
    velocity for the work rate (keyword-only; an addition to the briefed signature).

    Per kg of muscle, with A = u if u > a else (u + a)/2 and S = ``aerobic_factor`` (1.5):

    * activation-maintenance heat ``(128 f_FT + 25) A^0.6 S``, times (0.4 + 0.6 f_iso) if l_norm > 1;
    * shortening (v <= 0): ``(min(-a_ST v, 100) f_ST - a_FT v f_FT) A^2 S`` with
      a_ST = 100/v_max,ST, a_FT = 153/v_max,FT and OpenSim's 100 W/kg cap on the slow-twitch part;
      lengthening (v > 0): ``a_L v A S`` with a_L = ``lengthening_factor`` * a_ST (4 in UM2003,
      0.3 in UM2010); both times f_iso if l_norm > 1;
    * mechanical work rate ``-f_ce_active v_CE / mass`` (f_ce_active floored at 0 as in OpenSim);
      negative work (lengthening) included unless ``include_negative_work`` is False (UM2010);
    * total heat floored at :data:`MIN_HEAT_RATE` = 1 W/kg, even for an inactive muscle (OpenSim).

    No basal rate (see :func:`basal_power`).  Returned rates are in W (multiplied by mass).
    """
    f_ft = fast_twitch_fraction
    f_st = 1.0 - f_ft
    v = v_ce_norm_lopt_per_s
    a_eff = ca.fmax(ca.if_else(excitation > act, excitation, 0.5 * (excitation + act)), 0.0)
    long_fibre = l_norm > 1.0

    am = (128.0 * f_ft + 25.0) * ca.power(a_eff, 0.6) * aerobic_factor
    am = ca.if_else(long_fibre, (0.4 + 0.6 * f_iso) * am, am)

    alpha_st = 100.0 / (v_max_norm / 2.5)
    alpha_ft = 153.0 / v_max_norm
    vs, vl = ca.fmin(v, 0.0), ca.fmax(v, 0.0)
    sl_short = (ca.fmin(-alpha_st * vs, MAX_SLOW_TWITCH_SHORTENING) * f_st - alpha_ft * vs * f_ft) * a_eff**2
    sl_long = lengthening_factor * alpha_st * vl * a_eff
    sl = ca.if_else(v <= 0.0, sl_short, sl_long) * aerobic_factor
    sl = ca.if_else(long_fibre, sl * f_iso, sl)

    v_work = v if include_negative_work else vs  # Python option: drop lengthening (negative) work
    work = -ca.fmax(f_ce_active, 0.0) * v_work * l_opt / muscle_mass

    heat = ca.fmax(am + sl, MIN_HEAT_RATE)
    return UmbergerRates(_out(am * muscle_mass), _out(sl * muscle_mass), _out(work * muscle_mass),
                         _out((heat + work) * muscle_mass))


def umberger2003_power(excitation: Scalar, act: Scalar, l_norm: Scalar, v_ce_norm_lopt_per_s: Scalar,
                       f_ce_active: Scalar, f_iso: Scalar, muscle_mass: Scalar, fast_twitch_fraction: Scalar,
                       v_max_norm: Scalar, include_negative_work: bool = True, *, l_opt: Scalar,
                       lengthening_factor: Scalar = 4.0, aerobic_factor: Scalar = 1.5) -> Scalar:
    """Total Umberger 2003 metabolic power of one muscle [W]; see :func:`umberger2003_rates`."""
    return umberger2003_rates(excitation, act, l_norm, v_ce_norm_lopt_per_s, f_ce_active, f_iso, muscle_mass,
                              fast_twitch_fraction, v_max_norm, include_negative_work, l_opt=l_opt,
                              lengthening_factor=lengthening_factor, aerobic_factor=aerobic_factor).total


# ----------------------------------------------------------------------------- Anderson-Pandy / Bhargava


class BhargavaRates(NamedTuple):
    """Anderson-Pandy (Bhargava-style) rates of one muscle, all in W.  ``shortening`` is after the
    total-power clamp; ``total`` = max(heat, 1 W/kg * mass) + work."""

    activation: Scalar
    maintenance: Scalar
    shortening: Scalar
    work: Scalar
    total: Scalar


SHORTENING_OPTIONS = ("simple", "force_dependent")


def _maintenance_length_factor(l_norm: Scalar) -> Scalar:
    """OpenSim's piecewise-linear g(l_norm) through (0, .5), (.5, .5), (1, 1), (1.5, 0), (10, 0)."""
    return ca.fmax(0.0, ca.fmin(ca.fmax(l_norm, 0.5), 3.0 - 2.0 * l_norm))


def bhargava2004_rates(excitation: Scalar, act: Scalar, l_norm: Scalar, v_ce: Scalar, f_ce_active: Scalar,
                       f_iso: Scalar, muscle_mass: Scalar, slow_twitch_fraction: Scalar = 0.5,
                       shortening: str = "simple", *, f_passive: Scalar = 0.0, f_max: Scalar | None = None,
                       include_negative_work: bool = True) -> BhargavaRates:
    """Anderson-Pandy (Bhargava-style) metabolic rates of one muscle [W] (module docstring: sources).

    Bhargava et al. 2004 activation and maintenance heat as implemented by OpenSim
    (``Bhargava2004Metabolics``), with Anderson & Pandy's (1999) choices: activation decay
    factor 1 and, by default, the "simple" shortening-heat constant.

    Arguments: ``excitation`` u [0..1]; ``act`` activation (used only by the force-dependent
    option); ``l_norm`` = l_CE/l_opt; ``v_ce`` fibre velocity [m/s], **negative for shortening**;
    ``f_ce_active`` active fibre force [N]; ``f_iso`` active force-length multiplier f_L;
    ``muscle_mass`` [kg]; ``slow_twitch_fraction`` f_ST (OpenSim default 0.5); ``shortening``
    "simple" or "force_dependent" (Python option).  Keyword-only additions: ``f_passive`` [N]
    passive fibre force, counted in the total fibre force F = f_ce_active + f_passive of the
    shortening heat; ``f_max`` [N], needed by "force_dependent"; ``include_negative_work``.

    * u_ST = f_ST sin(pi u/2), u_FT = (1 - f_ST)(1 - cos(pi u/2));
    * activation heat ``m (40 u_ST + 133 u_FT)``; maintenance heat ``m g(l_norm) (74 u_ST + 111 u_FT)``
      with OpenSim's piecewise-linear g (1 at l_norm = 1);
    * shortening heat ``-alpha v_ce``: "simple" alpha = 0.25 F when shortening, 0 when lengthening;
      "force_dependent" alpha = 0.16 act f_iso f_max + 0.18 F shortening, 0.157 F lengthening;
    * work rate ``-f_ce_active v_ce`` (negative work included by default);
    * clamps, in OpenSim's order: the shortening heat is raised so that the total power is >= 0,
      then the total heat is floored at 1 W/kg of muscle.

    No basal rate (see :func:`basal_power`).
    """
    if shortening not in SHORTENING_OPTIONS:
        raise ValueError(f"shortening must be one of {SHORTENING_OPTIONS}, got {shortening!r}")
    if shortening == "force_dependent" and f_max is None:
        raise ValueError("shortening='force_dependent' needs f_max (N)")
    f_st = slow_twitch_fraction
    u_st = f_st * ca.sin(0.5 * math.pi * excitation)
    u_ft = (1.0 - f_st) * (1.0 - ca.cos(0.5 * math.pi * excitation))

    activation = muscle_mass * (40.0 * u_st + 133.0 * u_ft)
    maintenance = muscle_mass * _maintenance_length_factor(l_norm) * (74.0 * u_st + 111.0 * u_ft)

    f_total = f_ce_active + f_passive
    if shortening == "simple":
        alpha = ca.if_else(v_ce < 0.0, 0.25 * f_total, 0.0)
    else:
        alpha = ca.if_else(v_ce < 0.0, 0.16 * act * f_iso * f_max + 0.18 * f_total, 0.157 * f_total)
    short = -alpha * v_ce

    work = -f_ce_active * (v_ce if include_negative_work else ca.fmin(v_ce, 0.0))

    short = short - ca.fmin(activation + maintenance + short + work, 0.0)  # total power >= 0
    heat = ca.fmax(activation + maintenance + short, MIN_HEAT_RATE * muscle_mass)
    return BhargavaRates(_out(activation), _out(maintenance), _out(short), _out(work), _out(heat + work))


def bhargava2004_power(excitation: Scalar, act: Scalar, l_norm: Scalar, v_ce: Scalar, f_ce_active: Scalar,
                       f_iso: Scalar, muscle_mass: Scalar, slow_twitch_fraction: Scalar = 0.5,
                       shortening: str = "simple", *, f_passive: Scalar = 0.0, f_max: Scalar | None = None,
                       include_negative_work: bool = True) -> Scalar:
    """Total Anderson-Pandy (Bhargava-style) metabolic power of one muscle [W]; see
    :func:`bhargava2004_rates`."""
    return bhargava2004_rates(excitation, act, l_norm, v_ce, f_ce_active, f_iso, muscle_mass, slow_twitch_fraction,
                              shortening, f_passive=f_passive, f_max=f_max,
                              include_negative_work=include_negative_work).total


__all__ = [
    "DEFAULT_SLOW_TWITCH_FRACTION", "MAX_SLOW_TWITCH_SHORTENING", "MIN_HEAT_RATE", "MUSCLE_DENSITY",
    "SHORTENING_OPTIONS", "SPECIFIC_TENSION", "BhargavaRates", "UmbergerRates", "basal_power",
    "bhargava2004_power", "bhargava2004_rates", "krishnaswamy_phi", "krishnaswamy_power", "muscle_mass",
    "umberger2003_power", "umberger2003_rates",
]
