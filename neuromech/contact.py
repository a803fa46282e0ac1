r"""Ground contact (Geyer–Herr stick–slip spring–damper) and soft joint limits.

Everything here is branch-free on its numeric inputs, so the same functions build CasADi
``SX``/``MX`` graphs (to be inlined in one compiled closed-loop simulation step) and
evaluate plain floats or NumPy arrays (tests, post-processing).  The backend is chosen from
the argument types: any CasADi argument (including a symbolic :class:`ContactParams` field)
gives ``casadi.if_else``/``fmax``/``sign``, otherwise NumPy's ``where``/``maximum``/``sign``.
Python ``if`` is only used on non-numeric configuration (``None`` joint limits).

Sources: H. Geyer, ``nms_model_MechInit.m`` (5 Oct 2006, public in ``icoderaven/bio-opt``,
``hmodel/``; its "Y-Axis Ground Force" / "X-Axis Stiction Force" blocks in ``nms_model.mdl``),
the model of Geyer & Herr (2010) IEEE TNSRE 18(3):263-273: ground contact and joint soft limits.

Ground contact, one point (heel or ball), world axes (x forward, y up, ground at y = 0)
---------------------------------------------------------------------------------------

Vertical (Geyer: :math:`F_y = -k_y\,\Delta y\,(1 - \dot y / v_{y,max})` with
:math:`\Delta y = y`, active only while :math:`y < 0` and the bracket is positive)::

    pen = max(0, -y)
    fy  = k_y * pen * max(0, 1 - yd / v_y_max)          # >= 0 always: the ground never pulls

Horizontal, sticking (Geyer: :math:`F_x = -k_x\,\Delta x\,(1 + \mathrm{sgn}(\Delta x)\,\dot x/v_{x,max})`,
:math:`\Delta x = x - x_0`, :math:`x_0` the anchor)::

    fx_stick = -k_x * dx * max(0, 1 + sign(dx) * xd / v_x_max)

The bracket is the damping: it grows when the point moves away from the anchor and shrinks
when it moves back.  **Clipping choice**: the bracket is clipped at 0, so a point that springs
back towards its anchor faster than ``v_x_max`` gets zero force rather than a force that
*reverses* the spring (which would pull it further away from the anchor) — the same rule
Geyer states for the vertical law.  Sliding: ``fx_slide = -sign(xd) * mu_slide * fy``.

Stick–slip state and update order
---------------------------------

Each point carries two discrete states in the simulation state vector: the anchor ``x0``
and the sliding flag ``s`` (0 = stick, 1 = slide).  In the simulation step *n*
(semi-implicit Euler, ``v[n+1] = v[n] + dt*a(q[n], v[n], F[n])``, ``q[n+1] = q[n] + dt*v[n+1]``)
the point position/velocity are computed from ``(q[n], v[n])`` and
:func:`contact_point_force` is called with ``(x0[n], s[n])``.  Inside, in this order, all from
step-*n* quantities:

1. ``contact = y < 0``; ``fy`` as above.
2. Effective anchor: ``x0[n]`` while sticking; the current ``x`` when airborne or when the
   state says sliding (so a re-stick in this step anchors at the current ``x``, and the anchor
   never lags behind a sliding point).
3. ``fx_stick`` from the effective anchor, ``fx_slide`` from ``fy``.
4. Transitions (take effect in the force of this same step):
   stick → slide when ``|fx_stick| > mu_stick * fy``;
   slide → stick when ``|xd| < v_stick`` (anchor = current ``x``, so ``fx = 0`` in that step).
5. ``fx = fx_slide`` if the mode after step 4 is sliding else ``fx_stick``; both forces are 0
   when not in contact.
6. Returned state for step *n+1*: ``s[n+1]`` = the mode used for ``F[n]`` (0 when airborne);
   ``x0[n+1]`` = effective anchor while sticking, current ``x`` when sliding or airborne.

Consequences: at touchdown the anchor is the ``x`` of the last airborne step, i.e. the point
sticks within ``dt*|xd|`` of where it lands (0.5 mm at 1 m/s and dt = 0.5 ms, ~4 N of initial
spring force).  The slide → stick test needs the sliding velocity to pass through the window
``|xd| < v_stick``; a sliding deceleration ``mu_slide*fy/m_eff`` larger than ``2*v_stick/dt``
(40 m/s² at dt = 0.5 ms, a very light effective mass) can jump over it and make the sign of
the sliding force chatter.

Explicit-integration stability of the vertical law
--------------------------------------------------

Linearised about a penetration ``p`` and velocity ``yd`` the law is a spring
``k_y*(1 - yd/v_y_max)`` and a damper ``c = k_y*p/v_y_max``, so for an effective mass ``m``
(``w^2 = k_y*(1 - yd/v_y_max)/m``, ``gamma = c/m``) semi-implicit Euler is stable for
``2*gamma*dt + w^2*dt^2 < 4``.  At rest under load (``p = m*g/k_y``) ``gamma = g/v_y_max = 327 1/s``
whatever the mass, i.e. the damping, not the stiffness, dominates: the bound is
``dt < ~2*v_y_max/g = 6.1 ms`` for large masses.  For a 40 kg point mass on one point
(k_y = 78.5 kN/m) the formula gives 6.0 ms.  Measured with a drop test (point mass, this law,
semi-implicit Euler, first dt on a 0.1 ms grid at which it no longer settles to ``m*g/k_y``):

============================  ========  ========  ========  ========
touchdown speed                 0 m/s    1 m/s     2 m/s     3 m/s
============================  ========  ========  ========  ========
40 kg                          6.2 ms    4.4 ms    3.0 ms    2.4 ms
80 kg                          6.4 ms    6.2 ms    4.3 ms    3.4 ms
5 kg                           5.5 ms    1.5 ms    1.1 ms    0.9 ms
============================  ========  ========  ========  ========

So for ~40 kg the stable bound is ~6 ms at rest and ~4 ms for a 1 m/s landing: the damping,
not the stiffness, dominates (``gamma`` grows linearly with penetration,
``dt < 2*m*v_y_max/(k_y*p)``), and light effective masses hit hard are the critical case
(e.g. ``m_eff = 2 kg`` pushed to ``p = 5 mm`` needs ``dt < 0.3 ms``).  The planned
0.25–0.5 ms step is therefore safe for whole-body loads, but with a margin of only ~2 for
light segments landing fast (5 kg at 3 m/s: 0.9 ms).  The horizontal law behaves the same way with
``gamma = |fx|/(m*v_x_max) <= mu_stick*g/v_x_max`` for a point carrying its weight.

In the walker the foot's effective mass is far lighter (~0.4 kg at the ball when it rocks about
the heel), so :mod:`neuromech.walker` treats contact and limit forces linearly implicitly and
caps the damping (``c_y_max``, ``c_x_max``, ``c_max`` here); these bounds then no longer limit
its step.

A side effect of the large damping: the approach to rest is a slow creep,
``yd ~= v_y_max*(1 - p0/p)``, with time constant ``p0/v_y_max`` (0.33 s for a point carrying
the full body weight of Geyer's model, ``p0 = 1 cm``); horizontally ``|dx|/v_x_max``.

Soft joint limits
-----------------

See :func:`joint_limit_torque` and :data:`GEYER_LIMITS_RAD`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from numbers import Real

import casadi as ca
import numpy as np

from neuromech.params import nominal

__all__ = [
    "G",
    "GEYER_BODY_MASS",
    "GEYER_JOINT_K",
    "GEYER_JOINT_W_MAX",
    "GEYER_LIMITS_INTERNAL_DEG",
    "GEYER_LIMITS_RAD",
    "JOINT_ORDER",
    "ContactParams",
    "contact_forces",
    "contact_point_force",
    "geyer_internal_to_ours_deg",
    "joint_limit_torque",
    "joint_limit_torques",
]

G = nominal("g")
"""Gravity, m/s² (the parameter table's ``g``, 9.81, Geyer's value)."""

GEYER_BODY_MASS = 80.0
"""Total mass of Geyer's model, kg (2·(1.25 + 3.5 + 8.5) + 53.5)."""

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def _is_casadi(*args) -> bool:
    return any(isinstance(a, _CASADI_TYPES) for a in args)


class _NumpyOps:
    fmax = staticmethod(np.maximum)
    fmin = staticmethod(np.minimum)
    fabs = staticmethod(np.abs)
    sign = staticmethod(np.sign)

    @staticmethod
    def where(cond, a, b):
        return np.where(cond, a, b)[()]


class _CasadiOps:
    fmax = staticmethod(ca.fmax)
    fmin = staticmethod(ca.fmin)
    fabs = staticmethod(ca.fabs)
    sign = staticmethod(ca.sign)

    @staticmethod
    def where(cond, a, b):
        return ca.if_else(cond, a, b)


def _ops(*args):
    return _CasadiOps if _is_casadi(*args) else _NumpyOps


# --------------------------------------------------------------------------------------
# Ground contact
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ContactParams:
    """Parameters of the Geyer–Herr ground contact, per contact point (§2.6 [C]).

    Defaults are the parameter table's nominal values (:mod:`neuromech.params`: ``contact_*``,
    ``mu_*``, ``v_stick``; Geyer's law and values, the stiffnesses per body weight taken for his
    80 kg model, ``m*g = 784.8 N``), including the table's damping caps (``contact_cy_max``,
    ``contact_cx_max``, ours); pass ``c_y_max=math.inf, c_x_max=math.inf`` for Geyer's uncapped
    law.  Use :meth:`for_body_weight` to scale the stiffnesses to another body.  Fields may also
    be CasADi symbols (e.g. to expose ``k_y`` as a parameter of the compiled step).

    Attributes:
        k_y: vertical stiffness, N/m; Geyer ``k_gy = m*g / 0.01 m``.
        v_y_max: vertical max relaxation speed, m/s (``v_gy_max = 0.03``).
        k_x: horizontal stick stiffness, N/m; Geyer ``k_gx = m*g / 0.1 m``.
        v_x_max: horizontal max relaxation speed, m/s (``v_gx_max = 0.03``).
        mu_stick: stick → slide threshold coefficient (``mu_stick = 0.9``).
        mu_slide: sliding friction coefficient (``mu_slide = 0.8``).
        v_stick: slide → stick speed threshold, m/s (``vLimit = 0.01``).
        c_y_max, c_x_max: caps on the damping coefficients (N s/m), ``inf`` = Geyer's law
            unchanged.  Geyer's damping ``k pen / v_max`` grows with penetration (26 kN s/m at
            1 cm); acting on a light effective mass (a foot rotating freely about the ankle:
            ~0.7 kg at the heel) it makes a fixed explicit step unstable unless
            ``dt < 2 m_eff / c``.  A finite cap is our documented smooth equivalent for the
            fixed-step integrator: the law is Geyer's while ``k pen / v_max < c_max`` and a
            spring with linear damping ``c_max`` beyond.
    """

    k_y: float = GEYER_BODY_MASS * G * nominal("contact_ky_bw")
    v_y_max: float = nominal("contact_vy_max")
    k_x: float = GEYER_BODY_MASS * G * nominal("contact_kx_bw")
    v_x_max: float = nominal("contact_vx_max")
    mu_stick: float = nominal("mu_stick")
    mu_slide: float = nominal("mu_slide")
    v_stick: float = nominal("v_stick")
    c_y_max: float = nominal("contact_cy_max")
    c_x_max: float = nominal("contact_cx_max")

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, Real) and not v > 0:
                raise ValueError(f"ContactParams.{f.name} must be > 0, got {v!r}")

    @classmethod
    def for_body_weight(
        cls, mg: float, *, dy_ref: float = 1.0 / nominal("contact_ky_bw"),
        dx_ref: float = 1.0 / nominal("contact_kx_bw"), **overrides
    ) -> ContactParams:
        """Geyer's scaling: ``k_y = mg/dy_ref`` (1 cm), ``k_x = mg/dx_ref`` (10 cm).

        ``mg`` is the body weight in N; any other field can be given in ``overrides``.
        """
        kw = {"k_y": mg / dy_ref, "k_x": mg / dx_ref}
        kw.update(overrides)
        return cls(**kw)

    def values(self) -> tuple:
        """Field values in declaration order."""
        return tuple(getattr(self, f.name) for f in fields(self))


def contact_point_force(y, yd, x, xd, anchor, sliding, p: ContactParams = ContactParams(),
                        with_damping: bool = False):
    """Ground reaction on one contact point and its stick–slip state update.

    Args:
        y, yd: height of the point above the ground (m) and its rate (m/s), world y up.
        x, xd: horizontal position (m) and velocity (m/s) of the point, world x forward.
        anchor: stick anchor ``x0`` (m) from the state at this step.
        sliding: sliding flag from the state at this step (0 stick, 1 slide; read as ``> 0.5``).
        p: :class:`ContactParams`.

    Returns:
        ``(fx, fy, anchor_next, sliding_next)``: force on the body at the point in world axes
        (N) and the state for the next step.  See the module docstring for the law and the
        update order.  Works elementwise on floats/NumPy arrays or on CasADi expressions.
    """
    k_y, v_y_max, k_x, v_x_max, mu_stick, mu_slide, v_stick, c_y_max, c_x_max = p.values()
    o = _ops(y, yd, x, xd, anchor, sliding, *p.values())

    contact = o.where(y < 0, 1.0, 0.0)
    slid = o.where(sliding > 0.5, 1.0, 0.0)

    # 1. vertical
    pen = o.fmax(0.0, -y)
    c_y = o.fmin(k_y * pen / v_y_max, c_y_max)  # = Geyer's k pen (1 - yd/v) while uncapped
    fy = o.fmax(0.0, k_y * pen - c_y * yd)

    # 2. effective anchor: follows x when airborne or sliding
    follow = o.fmax(1.0 - contact, slid)
    anchor_eff = o.where(follow > 0.5, x, anchor)

    # 3. candidate forces
    dx = x - anchor_eff
    c_x = o.fmin(k_x * o.fabs(dx) / v_x_max, c_x_max)
    fx_stick = -o.sign(dx) * o.fmax(0.0, k_x * o.fabs(dx) + o.sign(dx) * c_x * xd)
    fx_slide = -o.sign(xd) * mu_slide * fy

    # 4. transitions
    breaks = o.where(o.fabs(fx_stick) > mu_stick * fy, 1.0, 0.0)
    keeps_sliding = o.where(o.fabs(xd) < v_stick, 0.0, 1.0)
    slide_now = contact * (slid * keeps_sliding + (1.0 - slid) * breaks)

    # 5. force
    fx = contact * o.where(slide_now > 0.5, fx_slide, fx_stick)
    fy = contact * fy

    # 6. next state
    anchor_next = o.where(o.fmax(1.0 - contact, slide_now) > 0.5, x, anchor_eff)
    if not with_damping:
        return fx, fy, anchor_next, slide_now
    # stiffness and damping acting in this step (0 where a clamp holds the force at zero, and
    # horizontally while sliding), for an implicit treatment by the integrator
    on_y = contact * o.where(k_y * pen - c_y * yd > 0, 1.0, 0.0)
    on_x = contact * (1.0 - slide_now) * o.where(k_x * o.fabs(dx) + o.sign(dx) * c_x * xd > 0, 1.0, 0.0)
    return fx, fy, anchor_next, slide_now, (on_x * k_x, on_x * c_x), (on_y * k_y, on_y * c_y)


def contact_forces(pos, vel, anchors, sliding, p: ContactParams = ContactParams()):
    """All contact points at once.

    Args:
        pos, vel: point positions/velocities interleaved ``(x0, y0, x1, y1, ...)`` as returned
            by the body's ``contact_points`` (heel_r, ball_r, heel_l, ball_l → length 8).
        anchors, sliding: per-point states (length ``len(pos)//2``).

    Returns:
        ``(fext, anchors_next, sliding_next)``; ``fext`` interleaved ``(fx0, fy0, fx1, ...)``
        in the body's ``fext`` order.  CasADi column vectors if any input is CasADi, NumPy
        arrays otherwise.
    """
    use_ca = _is_casadi(pos, vel, anchors, sliding, *p.values())
    n = int(pos.shape[0]) // 2 if hasattr(pos, "shape") else len(pos) // 2
    f, a, s = [], [], []
    for i in range(n):
        fx, fy, an, sn = contact_point_force(
            pos[2 * i + 1], vel[2 * i + 1], pos[2 * i], vel[2 * i], anchors[i], sliding[i], p
        )
        f += [fx, fy]
        a.append(an)
        s.append(sn)
    if use_ca:
        return ca.vertcat(*f), ca.vertcat(*a), ca.vertcat(*s)
    return np.array(f, dtype=float), np.array(a, dtype=float), np.array(s, dtype=float)


# --------------------------------------------------------------------------------------
# Soft joint limits
# --------------------------------------------------------------------------------------

GEYER_JOINT_K = 0.3 * 180.0 / math.pi
"""Geyer's soft-limit stiffness ``c_jointstop = 0.3 N·m/deg`` = 17.19 N·m/rad."""

GEYER_JOINT_W_MAX = math.pi / 180.0
"""Geyer's soft-limit max relaxation speed ``w_max_jointstop = 1 deg/s`` = 0.01745 rad/s."""

GEYER_LIMITS_INTERNAL_DEG: dict[str, tuple[float | None, float | None]] = {
    "hip": (None, 230.0),
    "knee": (None, 175.0),
    "ankle": (70.0, 130.0),
}
"""Geyer's limits ``(low, up)`` on his internal joint angles, deg (``phi12`` ankle,
``phi23`` knee, ``phi34`` hip in ``nms_model_MechInit.m``)."""

# our angle = offset - Geyer internal angle (deg), per joint
_GEYER_OFFSET_DEG = {"hip": 180.0, "knee": 180.0, "ankle": 90.0}


def geyer_internal_to_ours_deg(joint: str, phi_deg):
    """Map a Geyer internal joint angle (deg) to our convention (deg).

    Geyer's knee and hip angles are internal angles with 180° = straight, decreasing with
    flexion (swing hip starts at 140°, stance at 175°); his ankle angle is the shank–foot
    angle on the toe side, 90° = neutral, increasing with plantarflexion (soleus, a
    plantarflexor, shortens as it grows).  Ours: hip flexion +, knee flexion +, ankle
    dorsiflexion +, all 0 in the upright pose.  Hence ``hip = 180 - phi34``,
    ``knee = 180 - phi23``, ``ankle = 90 - phi12``: the map reverses direction, so Geyer's
    upper limits become our lower limits.
    """
    return _GEYER_OFFSET_DEG[joint] - phi_deg


def _map_limits(joint: str) -> tuple[float | None, float | None]:
    lo_g, up_g = GEYER_LIMITS_INTERNAL_DEG[joint]
    lower = None if up_g is None else math.radians(geyer_internal_to_ours_deg(joint, up_g))
    upper = None if lo_g is None else math.radians(geyer_internal_to_ours_deg(joint, lo_g))
    return lower, upper


GEYER_LIMITS_RAD: dict[str, tuple[float | None, float | None]] = {j: _map_limits(j) for j in ("hip", "knee", "ankle")}
"""Geyer's soft limits in our convention, ``(lower, upper)`` in rad, ``None`` = no limit:

* hip:   ``phi34 <= 230°``        → hip flexion ≥ −50° (hip extension limit 50°), no flexion limit;
* knee:  ``phi23 <= 175°``        → knee flexion ≥ 5° (engages when straighter than 5° flexion);
* ankle: ``70° <= phi12 <= 130°`` → dorsiflexion in [−40°, +20°] (plantarflexion ≤ 40°, dorsiflexion ≤ 20°).
"""

JOINT_ORDER: tuple[str, ...] = ("hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l")
"""Joint order of :func:`joint_limit_torques` (= ``eom.derive.JOINTS``)."""


def joint_limit_torque(angle, rate, lower, upper, k: float = GEYER_JOINT_K, w_max: float = GEYER_JOINT_W_MAX,
                       c_max: float = math.inf, with_damping: bool = False):
    r"""Geyer's soft joint-limit torque, positive in the positive direction of ``angle``.

    Geyer: :math:`\tau = -k\,\Delta\phi\,(1 - \Delta\dot\phi/\omega_{max})`, active only beyond
    the limit and while the bracket is positive.  Written per limit with the depth
    ``d >= 0`` beyond it (``d = lower - angle`` or ``angle - upper``) and its rate ``dd``::

        tau = ±k * d * max(0, 1 + dd / w_max)      (+ at the lower limit, - at the upper)

    i.e. Geyer's form with :math:`\Delta\phi = -d` oriented like the ground's
    :math:`\Delta y` (negative inside the forbidden region), so the bracket *grows* while the
    joint moves deeper (damping) and the torque is zero when the joint moves back out faster
    than ``w_max`` — the limit never pulls the joint into the forbidden region.

    With Geyer's ``w_max = 1 deg/s`` the damping ``k*d/w_max`` is very large (985 N·m·s/rad
    per rad of depth; 17 N·m·s/rad at 1° depth, 86 at 5°): the limit acts almost like a
    one-sided viscous stop.  For an explicit step the damping bound is
    ``dt < 2*I*w_max/(k*d)`` with ``I`` the inertia moving about the joint — e.g. a free
    foot (I ≈ 0.0055 kg·m² about the ankle) at 1° depth needs dt < 0.64 ms, at 5° < 0.13 ms.
    Keep ``k`` and ``w_max`` as arguments so they can be softened.

    Args:
        angle, rate: joint angle (rad) and rate (rad/s), our convention.
        lower, upper: limits (rad) or ``None`` for none (Python-level choice, not symbolic).
        k: stiffness, N·m/rad (Geyer 0.3 N·m/deg).
        w_max: max relaxation speed, rad/s (Geyer 1 deg/s).
        c_max: cap on the damping coefficient ``k d / w_max`` (N m s/rad); ``inf`` = Geyer's
            law.  As for the ground (:class:`ContactParams`), a finite cap keeps a fixed
            explicit step stable on light segments.
        with_damping: also return the stiffness and damping coefficients acting now,
            ``(tau, k_eff, c_eff)``, for an implicit treatment by the integrator.
    """
    o = _ops(angle, rate, lower, upper, k, w_max)
    tau = 0.0 * angle
    k_eff = 0.0 * angle  # stiffness and damping acting now (for an implicit integrator)
    c_eff = 0.0 * angle
    for lim, side in ((lower, 1.0), (upper, -1.0)):
        if lim is None:
            continue
        d = o.fmax(0.0, side * (lim - angle))
        c = o.fmin(k * d / w_max, c_max)
        active = o.where(d > 0, o.where(k * d - side * c * rate > 0, 1.0, 0.0), 0.0)
        tau = tau + side * o.fmax(0.0, k * d - side * c * rate)
        k_eff = k_eff + active * k
        c_eff = c_eff + active * c
    return (tau, k_eff, c_eff) if with_damping else tau


def joint_limit_torques(
    angles,
    rates,
    limits: dict[str, tuple[float | None, float | None]] = GEYER_LIMITS_RAD,
    k: float = GEYER_JOINT_K,
    w_max: float = GEYER_JOINT_W_MAX,
):
    """Soft-limit torques of the six joints in :data:`JOINT_ORDER` (length-6 inputs).

    Returns a CasADi column vector if any input is CasADi, else a NumPy array.
    """
    out = [
        joint_limit_torque(angles[i], rates[i], *limits[name.split("_")[0]], k=k, w_max=w_max)
        for i, name in enumerate(JOINT_ORDER)
    ]
    if _is_casadi(angles, rates, k, w_max):
        return ca.vertcat(*out)
    return np.array(out, dtype=float)
