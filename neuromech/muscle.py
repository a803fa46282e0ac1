"""Hill-type muscle of Geyer & Herr (2010) with a linear series tendon (Endo & Herr 2014).

Every function is written with CasADi operations only and without Python control flow on
its arguments, so it accepts CasADi ``SX`` (or ``MX``) scalars -- and is then inlined into
the compiled closed-loop simulation step -- as well as plain floats / NumPy scalars, for
which it returns a float.

Units and signs (used throughout):

* lengths in m; ``l_norm = l_ce / l_opt`` (dimensionless);
* fibre velocity ``v_ce`` in m/s, **negative for shortening**;
  ``v_norm = v_ce / (v_max * l_opt)`` with ``v_max`` in l_opt/s (Geyer's convention);
* forces in N, tension positive; ``f_*`` names without a capital are in units of ``f_max``.

Curves (read from the blocks of Geyer's Simulink model ``nms_model.mdl``, 2006, public in
``icoderaven/bio-opt``, ``hmodel/``: the model of Geyer & Herr 2010):

* active force-length ``f_L = exp(ln(c) |(l_norm - 1)/w|^3)``;
* force-velocity, Hill (shortening) and Aubert (lengthening) branches;
* parallel elasticity ``f_PE = ((l_norm - 1)/w)^2`` for ``l_norm > 1``;
* buffer elasticity ``f_BE = ((l_norm - (1 - w))/(w/2))^2`` for ``l_norm < 1 - w``;
* series tendon: **linear**, ``F_SE = k_se * max(0, l_se - l_slack)`` as Endo & Herr write
  ("a linear, series-tendon elasticity", §II-B), instead of Geyer's quadratic tendon.
  Their text also calls PE and BE "linear" (citing Yamaguchi et al. 1990); we keep Geyer's
  quadratic PE/BE, which is what Endo & Herr's reference [7] uses [I: unverified choice].

Fibre dynamics follow Geyer's rule (not the force balance solved for v): the force-velocity
factor is ``f_V = (f_SE + f_BE) / (act f_L + f_PE)`` and the fibre velocity is its inverse.
At low activation this ODE is stiff (for Geyer's hip flexor with ``k_se = 3e5 N/m`` at
act = 0.01 the time constant is ~0.3 ms on the shortening side of ``f_V = 1`` and ~1 ms on the
lengthening side, against a 0.25-0.5 ms simulation step), so :func:`fibre_length_step` takes a
linearly implicit Euler step, with a limiter that keeps it from jumping across the equilibrium.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca

from neuromech.params import STIM_MIN, nominal

Scalar = float | ca.SX | ca.MX | ca.DM

#: Floor on activation in the velocity rule's denominator ``act f_L + f_PE`` (dimensionless).
#: Equal to Geyer's minimum stimulation/pre-activation :data:`STIM_MIN` (defined with the
#: parameter table, whose ``prestim`` may not go below it), so :func:`activation_step` never
#: produces an activation below it and the floor only guards against a zero denominator.
ACTIVATION_FLOOR = STIM_MIN
#: Shape constants of the curves, the defaults below: the parameter table's nominal values
#: (Geyer's, ``nms_model_MechInit.m``, 2006; the model of Geyer & Herr 2010).
W, C, K, N, TAU_ACT = (nominal(n) for n in ("muscle_w", "muscle_c", "muscle_K", "muscle_N", "tau_act"))
#: Slope d(v_norm)/d(f_V) of Geyer's shallow linear continuation of the inverse force-velocity
#: curve above ``f_V = N`` (``nms_model.mdl``; the same 0.01 is in the Song & Geyer
#: Python port): loads above N times the isometric force lengthen the fibre only slowly.
FV_OVERSHOOT_SLOPE = 0.01
#: Range to which :func:`fibre_length_step` clamps ``l_ce / l_opt`` (keeps lengths positive;
#: far outside the physiological range, where BE resp. PE forces exceed ~1.5 resp. ~12 f_max).
L_NORM_MIN, L_NORM_MAX = 0.1, 3.0


@dataclass(frozen=True)
class HillParams:
    """Parameters of one Hill-type muscle-tendon unit.

    Fields may be floats or CasADi symbols (e.g. optimised f_max and l_opt of the soleus).
    Defaults of the shape constants are the parameter table's nominal values (``muscle_w``,
    ``muscle_c``, ``muscle_K``, ``muscle_N``, ``tau_act``: Geyer's, ``nms_model_MechInit.m``,
    2006; the same values as Geyer & Herr 2010).
    """

    f_max: Scalar  #: maximum isometric force [N]
    l_opt: Scalar  #: optimal fibre (CE) length [m]
    v_max: Scalar  #: maximum shortening velocity [l_opt/s] (Geyer: 6 for SOL, 12 for GLU/HFL)
    l_slack: Scalar  #: tendon slack length [m]
    k_se: Scalar  #: linear tendon stiffness [N/m] (Endo & Herr's linear SE)
    w: Scalar = W  #: width of the force-length bell [l_opt]
    c: Scalar = C  #: f_L at l_norm = 1 +- w [dimensionless]
    K: Scalar = K  #: force-velocity curvature constant [dimensionless]
    N: Scalar = N  #: eccentric force enhancement at v_norm = 1 [f_max]
    tau_act: Scalar = TAU_ACT  #: excitation-contraction time constant [s]

    @property
    def v_max_mps(self) -> Scalar:
        """Maximum shortening velocity in m/s (``v_max * l_opt``)."""
        return self.v_max * self.l_opt


_CURVE_FIELDS = ("f_max", "l_opt", "v_max", "l_slack", "k_se", "w", "c", "K", "N")


def tendon_stiffness_from_strain(f_max: Scalar, l_slack: Scalar, strain: Scalar = 0.04) -> Scalar:
    """Linear tendon stiffness [N/m] that carries ``f_max`` at ``strain`` (default: Geyer's
    reference strain 0.04, at which his quadratic tendon carries f_max).  A helper for
    choosing ``k_se``; Endo & Herr's stiffness values are not known (their numbers were lost
    from the copy of the paper available to us)."""
    return f_max / (strain * l_slack)


def _out(x):
    """Return 1x1 numeric CasADi results as float (SX/MX pass through unchanged)."""
    if isinstance(x, ca.DM) and x.numel() == 1:
        return float(x)
    return x


# ----------------------------------------------------------------------------- curves


def force_length(l_norm: Scalar, w: Scalar = W, c: Scalar = C) -> Scalar:
    """Active force-length factor ``exp(ln(c) |(l_norm - 1)/w|^3)`` [dimensionless, 0..1].

    ``l_norm = l_ce / l_opt``; equals 1 at ``l_norm = 1`` and ``c`` at ``1 +- w``.
    """
    return _out(ca.exp(ca.log(c) * ca.fabs((l_norm - 1.0) / w) ** 3))


def force_velocity(v_norm: Scalar, K: Scalar = K, N: Scalar = N) -> Scalar:
    """Force-velocity factor [dimensionless] of ``v_norm = v_ce/(v_max l_opt)`` (< 0: shortening).

    Shortening (Hill): ``(1 + v)/(1 - K v)``, so f_V(0) = 1 and f_V(-1) = 0 (negative below -1).
    Lengthening (Aubert): ``N + (N - 1)(v - 1)/(1 + 7.56 K v)``, so f_V(0) = 1, f_V(1) = N,
    f_V -> N + (N - 1)/(7.56 K) as v -> inf.  Each branch is evaluated on its own side of 0
    only, so the unused branch never divides by zero.
    """
    vs = ca.fmin(v_norm, 0.0)
    vl = ca.fmax(v_norm, 0.0)
    shortening = (1.0 + vs) / (1.0 - K * vs)
    lengthening = N + (N - 1.0) * (vl - 1.0) / (1.0 + 7.56 * K * vl)
    return _out(ca.if_else(v_norm < 0.0, shortening, lengthening))


def force_velocity_inverse(fv: Scalar, K: Scalar = K, N: Scalar = N) -> Scalar:
    """Normalised fibre velocity ``v_norm`` (< 0: shortening) giving the factor ``fv``.

    Closed-form inverse of :func:`force_velocity`:

    * ``fv <= 1``: ``v = (fv - 1)/(1 + K fv)``; ``fv`` is first floored at 0 (``v = -1``),
      so the denominator is >= 1;
    * ``1 < fv <= N``: ``v = (fv - 1)/((N - 1) + 7.56 K (N - fv))``, denominator >= N - 1 > 0;
    * ``fv > N``: Geyer's shallow linear continuation ``v = 1 + 0.01 (fv - N)``
      (:data:`FV_OVERSHOOT_SLOPE`), continuous at ``fv = N`` where ``v = 1``.  The exact
      Aubert branch would reach ``v = inf`` at its plateau ``N + (N - 1)/(7.56 K)``; the
      continuation never divides by zero.  It is therefore the exact inverse of
      :func:`force_velocity` for ``-1 <= v_norm <= 1`` only.
    """
    f = ca.fmax(fv, 0.0)
    shortening = (f - 1.0) / (1.0 + K * f)
    fl = ca.fmin(ca.fmax(f, 1.0), N)
    lengthening = (fl - 1.0) / ((N - 1.0) + 7.56 * K * (N - fl)) + FV_OVERSHOOT_SLOPE * ca.fmax(f - N, 0.0)
    return _out(ca.if_else(f <= 1.0, shortening, lengthening))


def parallel_elastic(l_norm: Scalar, w: Scalar = W) -> Scalar:
    """Parallel elasticity ``((l_norm - 1)/w)^2`` for ``l_norm > 1``, else 0 [f_max]."""
    return _out((ca.fmax(l_norm - 1.0, 0.0) / w) ** 2)


def buffer_elastic(l_norm: Scalar, w: Scalar = W) -> Scalar:
    """Buffer elasticity ``((l_norm - (1 - w))/(w/2))^2`` for ``l_norm < 1 - w``, else 0 [f_max].

    Resists compression of very short fibres (pushes the fibre longer).
    """
    return _out((ca.fmax((1.0 - w) - l_norm, 0.0) / (0.5 * w)) ** 2)


def tendon_force(l_se: Scalar, k_se: Scalar, l_slack: Scalar) -> Scalar:
    """Linear series tendon ``k_se * max(0, l_se - l_slack)`` [N]; tension only (slack: 0)."""
    return _out(k_se * ca.fmax(l_se - l_slack, 0.0))


# ----------------------------------------------------------------------------- muscle-tendon unit


def mtu_force(l_ce: Scalar, l_mtu: Scalar, p: HillParams) -> Scalar:
    """Force the muscle-tendon unit applies to the skeleton [N, >= 0]: the tendon force at
    ``l_se = l_mtu - l_ce`` (massless fibre, no pennation)."""
    return tendon_force(l_mtu - l_ce, p.k_se, p.l_slack)


def fibre_velocity(l_ce: Scalar, act: Scalar, l_mtu: Scalar, p: HillParams) -> tuple[Scalar, Scalar]:
    """Fibre velocity ``v_ce`` [m/s, < 0: shortening] and tendon force ``f_se`` [N].

    Geyer's rule: ``f_V = (f_SE + f_BE)/(max(act, ACTIVATION_FLOOR) f_L + f_PE)`` (in f_max),
    then ``v_ce = v_max l_opt force_velocity_inverse(f_V)``.  ``l_ce`` and ``l_mtu`` in m,
    ``act`` in 0..1.  The activation floor (:data:`ACTIVATION_FLOOR`) keeps the denominator
    > 0 for zero activation at lengths where f_PE = 0.
    """
    l_norm = l_ce / p.l_opt
    f_se = tendon_force(l_mtu - l_ce, p.k_se, p.l_slack)
    num = f_se / p.f_max + buffer_elastic(l_norm, p.w)
    den = ca.fmax(act, ACTIVATION_FLOOR) * force_length(l_norm, p.w, p.c) + parallel_elastic(l_norm, p.w)
    v_norm = force_velocity_inverse(num / den, p.K, p.N)
    return _out(v_norm * p.v_max * p.l_opt), _out(f_se)


def contractile_force(act: Scalar, l_ce: Scalar, v_ce: Scalar, p: HillParams) -> Scalar:
    """Active contractile-element force ``act f_L f_V f_max`` [N] at fibre length ``l_ce`` [m]
    and velocity ``v_ce`` [m/s, < 0: shortening]; excludes the passive PE/BE parts.  This is the
    ``F_CE`` of the mechanical work rate in :mod:`neuromech.metabolics`."""
    l_norm = l_ce / p.l_opt
    v_norm = v_ce / (p.v_max * p.l_opt)
    return _out(act * force_length(l_norm, p.w, p.c) * force_velocity(v_norm, p.K, p.N) * p.f_max)


def _equilibrium_length(l_ce: Scalar, act: Scalar, l_mtu: Scalar, p: HillParams) -> Scalar:
    """Fibre length [m] at which the linear tendon would balance the fibre forces *frozen* at
    ``l_ce``: ``k_se (l_mtu - x - l_slack) = f_max (act f_L + f_PE - f_BE)``.  It lies on the side
    of ``l_ce`` towards which :func:`fibre_velocity` moves the fibre (``f_V < 1`` <=> ``x < l_ce``).
    When the frozen balance needs no tendon force (only possible with BE active) it is
    ``L_NORM_MAX * l_opt``, i.e. no limit."""
    l_norm = l_ce / p.l_opt
    f_need = (ca.fmax(act, ACTIVATION_FLOOR) * force_length(l_norm, p.w, p.c) + parallel_elastic(l_norm, p.w)
              - buffer_elastic(l_norm, p.w))
    x = l_mtu - p.l_slack - p.f_max * f_need / p.k_se
    return ca.if_else(f_need > 0.0, x, L_NORM_MAX * p.l_opt)


@lru_cache(maxsize=1)
def _velocity_slope_equilibrium() -> ca.Function:
    """SX Function (l_ce, act, l_mtu, *curve params) -> (v_ce [m/s], dv_ce/dl_ce [1/s], x_eq [m]).

    Built once; calling it on SX arguments inlines it, on numbers it evaluates it.
    """
    l_ce, act, l_mtu = ca.SX.sym("l_ce"), ca.SX.sym("act"), ca.SX.sym("l_mtu")
    syms = {name: ca.SX.sym(name) for name in _CURVE_FIELDS}
    p = HillParams(**syms)
    v, _ = fibre_velocity(l_ce, act, l_mtu, p)
    return ca.Function("hill_velocity_slope_equilibrium", [l_ce, act, l_mtu, *syms.values()],
                       [v, ca.jacobian(v, l_ce), _equilibrium_length(l_ce, act, l_mtu, p)],
                       ["l_ce", "act", "l_mtu", *syms.keys()], ["v_ce", "dv_dl", "x_eq"])


@lru_cache(maxsize=8)
def _velocity_map(n: int) -> ca.Function:
    return _velocity_slope_equilibrium().map(n)


def isometric_fibre_lengths(units: list[tuple[float, float, HillParams]], n: int = 12, rounds: int = 9) -> list:
    """Fibre lengths [m] at which units ``(act, l_mtu, params)`` (numeric) are in isometric
    equilibrium: the first length in ``[0.2 l_opt, min(2 l_opt, l_mtu)]`` where the fibre velocity
    changes sign from lengthening to shortening, found by ``rounds`` nested grids of ``n``
    points (resolution ~(n - 1)^-rounds of the range), all units in one call of a mapped CasADi
    function per round.  A unit whose fibre lengthens (shortens) everywhere gets the upper
    (lower) end of its range; the caller's state check reports it."""
    import numpy as np

    m = len(units)
    f = _velocity_map(m * n)
    act = np.repeat([float(a) for a, _, _ in units], n)
    l_mtu = np.repeat([float(lm) for _, lm, _ in units], n)
    params = [np.repeat([float(getattr(p, name)) for _, _, p in units], n) for name in _CURVE_FIELDS]
    lo = np.array([0.2 * float(p.l_opt) for _, _, p in units])
    hi = np.array([min(2.0 * float(p.l_opt), float(lm) - 1e-6) for _, lm, p in units])
    done = np.zeros(m, bool)
    t = np.linspace(0.0, 1.0, n)
    for _ in range(rounds):
        grid = lo[:, None] + (hi - lo)[:, None] * t[None, :]
        v = np.array(f(grid.reshape(1, -1), act[None, :], l_mtu[None, :], *[q[None, :] for q in params])[0])
        v = v.reshape(m, n)
        for k in np.flatnonzero(~done):
            cross = np.flatnonzero((v[k, :-1] > 0) & (v[k, 1:] <= 0))
            if cross.size == 0:
                lo[k] = hi[k] = hi[k] if v[k, -1] > 0 else lo[k]
                done[k] = True
            else:
                lo[k], hi[k] = grid[k, cross[0]], grid[k, cross[0] + 1]
    return list(0.5 * (lo + hi))


def fibre_length_step(l_ce: Scalar, act: Scalar, l_mtu: Scalar, dt: Scalar, p: HillParams,
                      limit: bool = True) -> Scalar:
    """Fibre length [m] after one linearly implicit (Rosenbrock-Euler) step of ``dt`` [s].

    ``l_next = l_ce + dt v / (1 - dt J)`` with ``v`` from :func:`fibre_velocity` and
    ``J = min(dv/dl_ce, 0)`` computed symbolically by CasADi; ``act`` and ``l_mtu`` are held
    over the step.  Only the decaying (J < 0) part is treated implicitly -- the fibre-tendon
    relaxation, whose time constant -1/J is ~0.3-1 ms at low activation -- so the divisor is
    >= 1 and the step is stable for it at any ``dt``; a positive slope (descending limb of
    f_L with little PE) is physically unstable and is left explicit.  First-order accurate.

    ``limit`` (a Python flag, default on) adds a monotonicity limiter: the step may not pass
    the frozen-force equilibrium length (:func:`_equilibrium_length`).  The exact solution of
    this scalar ODE never crosses its equilibrium; without the limiter a step that starts
    where the velocity is saturated (slack tendon: ``v = -v_max l_opt``, J = 0; or the
    ``f_V > N`` continuation) jumps across the narrow stiff zone (width ~ N act f_max / k_se,
    ~0.1 mm at act = 0.01) and the fibre rattles around its equilibrium.  Inside the stiff zone
    the implicit step does not overshoot, so the limiter is then inactive.

    The result is clamped to ``[L_NORM_MIN, L_NORM_MAX] * l_opt``.
    """
    params = [getattr(p, name) for name in _CURVE_FIELDS]
    v, dv_dl, x_eq = _velocity_slope_equilibrium()(l_ce, act, l_mtu, *params)
    l_next = l_ce + dt * v / (1.0 - dt * ca.fmin(dv_dl, 0.0))
    if limit:  # Python flag (configuration), not a branch on a symbolic value
        l_next = ca.if_else(v < 0.0, ca.fmax(l_next, ca.fmin(x_eq, l_ce)), ca.fmin(l_next, ca.fmax(x_eq, l_ce)))
    return _out(ca.fmin(ca.fmax(l_next, L_NORM_MIN * p.l_opt), L_NORM_MAX * p.l_opt))


def activation_step(act: Scalar, stim: Scalar, dt: Scalar, tau: Scalar = TAU_ACT) -> Scalar:
    """Activation after a step ``dt`` [s] of ``tau dA/dt = S - A`` (time constant ``tau`` [s]).

    Exact discretisation for stimulation held constant over the step:
    ``A_next = S + (A - S) exp(-dt/tau)``, with ``S = stim`` clipped to ``[STIM_MIN, 1]``
    (:data:`STIM_MIN` = 0.01 is Geyer's pre-stimulation, the minimum stimulation of every
    muscle; §2.5; the table's ``prestim`` cannot go below it, so the walker's stimulation, clipped
    to ``[prestim, 1]``, is never changed by this floor).  Stable for any ``dt``; activation
    starting in [0.01, 1] stays there.
    """
    s = ca.fmin(ca.fmax(stim, STIM_MIN), 1.0)
    return _out(s + (act - s) * ca.exp(-dt / tau))


__all__ = [
    "ACTIVATION_FLOOR", "FV_OVERSHOOT_SLOPE", "L_NORM_MAX", "L_NORM_MIN", "STIM_MIN", "HillParams",
    "activation_step", "buffer_elastic", "contractile_force", "fibre_length_step", "fibre_velocity",
    "force_length", "force_velocity", "force_velocity_inverse", "mtu_force", "parallel_elastic",
    "tendon_force", "tendon_stiffness_from_strain",
]
