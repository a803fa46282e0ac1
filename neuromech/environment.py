"""The walker's world beyond flat, level, quiet ground: pushes, a ground profile, a slope.

A :class:`Perturbations` is the *environment input* ``e`` of the compiled step
``walker_step(x, p, e)`` (:mod:`neuromech.walker`, built when ``SimConfig.push_slots`` or
``SimConfig.ground_knots`` is > 0): a few numbers read by the step itself, so a perturbed run is
one compiled loop like any other, with no Python per step.  A run without perturbations uses
the plain ``walker_step(x, p)``, whose code is unchanged (the golden trajectory holds).

Conventions (world axes: x forward, y up, SI units):

* **Push** (:class:`Push`): a force ``(fx, fy)`` (N; + forward, + up) on the trunk (HAT) at its
  centre of mass, constant over ``[at, at + duration)`` (s, simulated time from the start) and 0
  otherwise; it enters the body as the generalized force ``J_hat^T f`` (``J_hat`` the Jacobian
  of the HAT centre of mass).  The step is active in the integration steps whose time ``t``
  satisfies ``at - dt/2 <= t < at + duration - dt/2``, i.e. ``round(duration / dt)`` steps for
  times on the grid, so its impulse is ``(fx, fy) * duration`` exactly.
* **Ground profile** (:class:`Ground`): a piecewise-linear height ``h(x)`` (m) through knots
  ``(x_k, h_k)`` with strictly increasing ``x_k``, constant beyond the first and last knot.  It
  is the contact surface of the heels and balls: the penetration is measured *vertically* from
  the local height (``pen = h(x) - y``), its rate is ``yd - h'(x) xd``, the normal force stays
  vertical and friction horizontal (Geyer's law of :mod:`neuromech.contact` on the shifted
  height).  On slopes of a few degrees this differs from a slope-normal law by ``1 - cos``
  (< 0.1 % at 2 degrees); a step edge is a steep ramp (the helpers use 1 cm).  The fall check
  still measures the hip from ``y = 0``, and the start stands on ``y = 0``: the profile must be
  0 over ``x`` in ``[-1, 1]`` m (:data:`START_CLEARANCE`).
* **Slope** (``slope_deg``, + uphill): a uniform incline as *tilted gravity*: the walker's x
  axis runs along the slope, gravity is ``g (-sin a, -cos a)`` in those axes, added to the
  body's ``(0, -g)`` as ``m J_com^T g (-sin a, 1 - cos a)``.  The ground stays ``y = 0`` in the
  walker's axes, so friction and the normal force act along and normal to the slope exactly, and
  every measure (speed along the slope, hip height above it) keeps its meaning.  The reflexes
  sense the HAT's pitch, and through it the thighs' angles, from gravity's vertical (the
  vestibular reference of Geyer & Herr 2010): the balance reflex holds the trunk at ``hat_ref``
  from the true vertical, and the swing legs aim at their references from it, not from the
  slope's normal (the recorded ``pitch`` coordinate stays the walker's).  The recorded potential
  energy (``E_potential``) is the true gravity's,
  ``m g (x_com sin a + y_com cos a)``: the tilt's share is a potential, so the energy budget
  (:func:`neuromech.metrics.energy_balance`) closes on a slope (the fibres pay for the climb).

Energy: a push's work, its force times the velocity of the HAT's centre of mass with which the
step moves it, is accumulated every step in the state (``W_push``, beside the other non-muscle
works, :data:`neuromech.walker.OTHER_WORKS`; 0 without a push).  The ground, profile or not,
does not move, so its contact forces' work is the force times the contact point's velocity, as
on flat ground (``W_contact``).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["DEFAULT_GROUND_KNOTS", "DEFAULT_PUSH_SLOTS", "START_CLEARANCE", "Ground", "Push", "Perturbations",
           "environment_size", "ground_height", "push_force", "read_ground_csv"]

#: push slots and ground knots of the walker compiled for a perturbed run (more are compiled
#: when a run asks for more, rounded up to multiples of these)
DEFAULT_PUSH_SLOTS, DEFAULT_GROUND_KNOTS = 4, 16
#: the ground must be at height 0 for x in this range (m): the start state stands on y = 0
START_CLEARANCE = (-1.0, 1.0)
#: spacing (m) of the flat knots that pad a profile beyond its last knot
_PAD = 1.0


def _finite(name: str, v) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a finite number, got {v!r}") from None
    if not math.isfinite(f):
        raise ValueError(f"{name}: expected a finite number, got {v!r}")
    return f


@dataclass(frozen=True)
class Push:
    """A force on the HAT's centre of mass: ``(fx, fy)`` N (+ forward, + up) over
    ``[at, at + duration)`` s of simulated time."""

    at: float
    duration: float
    fx: float
    fy: float = 0.0

    def __post_init__(self) -> None:
        for name in ("at", "duration", "fx", "fy"):
            object.__setattr__(self, name, _finite(f"push {name}", getattr(self, name)))
        if self.at < 0:
            raise ValueError(f"push at = {self.at:g} s is in the past (the run starts at 0 s)")
        if self.duration <= 0:
            raise ValueError(f"push duration = {self.duration:g} s must be > 0")

    @property
    def impulse(self) -> tuple[float, float]:
        """``(fx, fy) * duration``, N s."""
        return self.fx * self.duration, self.fy * self.duration


@dataclass(frozen=True)
class Ground:
    """A piecewise-linear ground height through knots ``x`` (m, strictly increasing) and
    ``height`` (m, + up), constant beyond both ends (see the module docstring)."""

    x: tuple[float, ...]
    height: tuple[float, ...]

    def __post_init__(self) -> None:
        xs = tuple(_finite(f"ground x[{i}]", v) for i, v in enumerate(self.x))
        hs = tuple(_finite(f"ground height[{i}]", v) for i, v in enumerate(self.height))
        if len(xs) != len(hs) or len(xs) < 2:
            raise ValueError(f"ground profile: expected >= 2 knots with one height each, got {len(xs)} x and "
                             f"{len(hs)} heights")
        bad = [i for i in range(1, len(xs)) if not xs[i] > xs[i - 1]]
        if bad:
            i = bad[0]
            raise ValueError(f"ground profile is not monotonic: x[{i}] = {xs[i]:g} m does not exceed "
                             f"x[{i - 1}] = {xs[i - 1]:g} m (x must strictly increase)")
        object.__setattr__(self, "x", xs)
        object.__setattr__(self, "height", hs)
        lo, hi = START_CLEARANCE
        probe = np.linspace(lo, hi, 201)
        if np.any(self.at(np.concatenate([probe, [x for x in xs if lo <= x <= hi]])) != 0.0):
            raise ValueError(f"ground profile: the height must be 0 for x in [{lo:g}, {hi:g}] m, where the "
                             "walker starts")

    def at(self, x) -> np.ndarray:
        """Height (m) at ``x`` (NumPy)."""
        return np.interp(x, self.x, self.height)

    @classmethod
    def step(cls, at: float, height: float, ramp: float = 0.01) -> Ground:
        """A step of ``height`` (m; < 0 down) whose edge rises over ``[at, at + ramp]`` m."""
        return cls((at, at + ramp), (0.0, height))

    @classmethod
    def bump(cls, at: float, height: float, length: float, ramp: float = 0.01) -> Ground:
        """A raised (``height`` > 0) or sunk block ``length`` m long from ``at`` m."""
        return cls((at, at + ramp, at + length - ramp, at + length), (0.0, height, height, 0.0))


def read_ground_csv(path: str | Path) -> Ground:
    """A :class:`Ground` from a CSV file with the header ``x_m,height_m`` (ValueError naming the
    file, line and what is wrong)."""
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: cannot read: {e}") from None
    rows = [r for r in rows if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    if not rows or [c.strip() for c in rows[0]] != ["x_m", "height_m"]:
        raise ValueError(f"{path}: expected the header 'x_m,height_m'")
    xs, hs = [], []
    for n, r in enumerate(rows[1:], start=2):
        if len(r) != 2:
            raise ValueError(f"{path}: row {n}: expected 2 columns, got {len(r)}")
        try:
            xs.append(_finite("x_m", r[0]))
            hs.append(_finite("height_m", r[1]))
        except ValueError as e:
            raise ValueError(f"{path}: row {n}: {e}") from None
    try:
        return Ground(tuple(xs), tuple(hs))
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


@dataclass(frozen=True)
class Perturbations:
    """Everything a run meets beyond flat, level, quiet ground: ``pushes`` on the trunk, a
    ``ground`` profile, a uniform ``slope_deg`` (degrees, + uphill, |a| <= 30)."""

    pushes: tuple[Push, ...] = field(default_factory=tuple)
    ground: Ground | None = None
    slope_deg: float = 0.0

    def __post_init__(self) -> None:
        pushes = tuple(self.pushes)
        if not all(isinstance(u, Push) for u in pushes):
            raise ValueError("pushes: expected neuromech.environment.Push objects")
        object.__setattr__(self, "pushes", pushes)
        if self.ground is not None and not isinstance(self.ground, Ground):
            raise ValueError(f"ground: expected a neuromech.environment.Ground or None, got "
                             f"{type(self.ground).__name__}")
        s = _finite("slope_deg", self.slope_deg)
        if abs(s) > 30:
            raise ValueError(f"slope_deg = {s:g} is outside [-30, 30] degrees")
        object.__setattr__(self, "slope_deg", s)

    @property
    def empty(self) -> bool:
        """No push, no profile, no slope: the plain walker runs."""
        return not self.pushes and self.ground is None and self.slope_deg == 0.0

    def check(self, duration: float) -> None:
        """ValueError naming a push that starts or ends beyond ``duration`` (s)."""
        for i, u in enumerate(self.pushes):
            if u.at + u.duration > duration * (1 + 1e-12):
                raise ValueError(f"push {i + 1} ({u.at:g} s + {u.duration:g} s) ends beyond the duration "
                                 f"({duration:g} s)")

    def slots(self) -> tuple[int, int]:
        """``(push_slots, ground_knots)`` a walker needs for these perturbations."""
        n_push = DEFAULT_PUSH_SLOTS * max(1, math.ceil(len(self.pushes) / DEFAULT_PUSH_SLOTS))
        k = len(self.ground.x) if self.ground is not None else 0
        return n_push, DEFAULT_GROUND_KNOTS * max(1, math.ceil(k / DEFAULT_GROUND_KNOTS))

    def vector(self, push_slots: int, ground_knots: int, dt: float) -> np.ndarray:
        """The environment input ``e`` of a walker with these slots (layout: :func:`environment_size`)."""
        if len(self.pushes) > push_slots:
            raise ValueError(f"{len(self.pushes)} pushes need a walker with >= {len(self.pushes)} push slots")
        push = np.zeros((push_slots, 4))
        push[:, :2] = -1.0  # an unused slot is never active
        for i, u in enumerate(self.pushes):
            push[i] = (u.at - 0.5 * dt, u.at + u.duration - 0.5 * dt, u.fx, u.fy)
        e = [push.ravel(), [math.radians(self.slope_deg)]]
        if ground_knots:
            xs, hs = (list(self.ground.x), list(self.ground.height)) if self.ground else ([0.0], [0.0])
            if len(xs) > ground_knots:
                raise ValueError(f"a ground profile of {len(xs)} knots needs a walker with >= {len(xs)} knots")
            while len(xs) < ground_knots:  # flat knots beyond the end: zero slopes
                xs.append(xs[-1] + _PAD)
                hs.append(hs[-1])
            x, h = np.array(xs), np.array(hs)
            e += [x, h[:1], np.diff(h) / np.diff(x)]
        elif self.ground is not None:
            raise ValueError("a ground profile needs a walker with ground knots (SimConfig.ground_knots > 0)")
        return np.concatenate(e).astype(float)


def environment_size(push_slots: int, ground_knots: int) -> int:
    """Length of ``e``: per push slot ``(t_on, t_off, fx, fy)`` (s, s, N, N; active while
    ``t_on <= t < t_off``), the slope (rad), then, with ground knots, the knots' ``x`` (m), the
    first height (m) and the ``ground_knots - 1`` segment slopes (-)."""
    return 4 * push_slots + 1 + (2 * ground_knots if ground_knots else 0)


def push_force(t, e, push_slots: int) -> tuple:
    """``(fx, fy)`` (N) of the push slots of ``e`` at time ``t`` (CasADi)."""
    fx, fy = 0.0, 0.0
    for i in range(push_slots):
        t_on, t_off, px, py = (e[4 * i + k] for k in range(4))
        on = ca.logic_and(t >= t_on, t < t_off)
        fx = fx + ca.if_else(on, px, 0.0)
        fy = fy + ca.if_else(on, py, 0.0)
    return fx, fy


def slope_angle(e, push_slots: int):
    """The slope (rad, + uphill) in ``e``."""
    return e[4 * push_slots]


def ground_height(x, xd, e, push_slots: int, ground_knots: int) -> tuple:
    """Ground height ``h(x)`` (m) and its rate ``h'(x) xd`` (m/s) from the knots in ``e`` (CasADi;
    ``h = h_0 + sum_k m_k (clip(x, x_k, x_k+1) - x_k)``, flat beyond the ends)."""
    base = 4 * push_slots + 1
    xs = [e[base + k] for k in range(ground_knots)]
    h = e[base + ground_knots]
    slopes = [e[base + ground_knots + 1 + k] for k in range(ground_knots - 1)]
    local = 0.0
    for k, m in enumerate(slopes):
        h = h + m * (ca.fmin(ca.fmax(x, xs[k]), xs[k + 1]) - xs[k])
        local = local + ca.if_else(ca.logic_and(x > xs[k], x < xs[k + 1]), m, 0.0)
    return h, local * xd


def as_perturbations(value: Perturbations | Sequence[Push] | Push | Ground | None) -> Perturbations | None:
    """``value`` as :class:`Perturbations` (a Push, a list of pushes or a Ground alone are accepted)."""
    if value is None or isinstance(value, Perturbations):
        return value
    if isinstance(value, Push):
        return Perturbations(pushes=(value,))
    if isinstance(value, Ground):
        return Perturbations(ground=value)
    if isinstance(value, (list, tuple)):
        return Perturbations(pushes=tuple(value))
    raise ValueError(f"perturbations: expected a neuromech.environment.Perturbations, Push, list of Push or "
                     f"Ground, got {type(value).__name__}")
