"""How a run ends, checked against every state and output: status, cause and the sample.

:class:`Status` is the outcome of :func:`neuromech.runner.simulate`:

* ``completed``: the run reached its duration with every state and output finite and
  physical (see below);
* ``fell``: the hip dropped below :data:`FALL_HIP_FRACTION` of its standing height or the
  HAT pitched beyond :data:`FALL_PITCH`;
* ``blew_up``: a state or output became non-finite or physically impossible: a fibre length
  outside the model's range ``[L_NORM_MIN, L_NORM_MAX] l_opt`` (so never negative), a
  negative muscle-tendon or tendon length, an activation or stimulation outside [0, 1], a
  state-machine or clutch state that is not one of its values, a runaway velocity, joint
  angle, hip height, fibre velocity, force, torque, power or energy (the ``RUNAWAY_*``
  limits, far beyond anything a walking body produces, far below numerical blow-ups);
* ``infeasible_start``: the initial state already fails a check, or a muscle has no
  isometric equilibrium (:func:`check_initial_state`);
* ``timed_out``: the wall-clock limit given to ``simulate`` ran out.

:class:`SampleChecker` finds the first of some rows of states and outputs (recorded samples,
or single steps) that fails a check (blow-ups rank before falls at the same row).
:func:`neuromech.criteria.step_checks` is the same checks as CasADi expressions, which the
compiled step runs on every integration step (:func:`neuromech.walker.step_check`, a flag in the
state), so that a failure between recorded samples is seen; the runner then finds its step with
the SampleChecker, one step at a time (:func:`neuromech.runner.simulate`).  Both read their
columns from :class:`neuromech.criteria.CheckColumns` and their limits from the constants of
:mod:`neuromech.criteria` (importable from here too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from eom.params import standing_hip_height
from neuromech import mtu, muscle
from neuromech.checks import check_config_fields
from neuromech.criteria import (  # noqa: F401 - the limits stay importable from here
    EPS,
    FALL_HIP_FRACTION,
    FALL_PITCH,
    RUNAWAY_ENERGY,
    RUNAWAY_FIBRE_SPEED,
    RUNAWAY_FORCE,
    RUNAWAY_HEIGHT_FACTOR,
    RUNAWAY_JOINT_ANGLE,
    RUNAWAY_POWER,
    RUNAWAY_SPEED,
    RUNAWAY_TORQUE,
    CheckColumns,
    fibre_length_range,
)
from neuromech.params import PARAM_NAMES


class Status(StrEnum):
    """Outcome of a run (a ``str``: ``Status.FELL == "fell"``)."""

    COMPLETED = "completed"
    FELL = "fell"
    BLEW_UP = "blew_up"
    INFEASIBLE_START = "infeasible_start"
    TIMED_OUT = "timed_out"


STATUSES: tuple[str, ...] = tuple(s.value for s in Status)

#: slack on range checks of floating-point states (relative, or absolute for 0/1 bounds)
_EPS = EPS
#: a muscle starts in isometric equilibrium if |v_ce| <= this x v_max l_opt
EQUILIBRIUM_TOL = 1e-3


@dataclass(frozen=True)
class Violation:
    """First failing sample ``index`` of the rows checked, its ``status`` and ``cause``."""

    index: int
    status: Status
    cause: str


def _fmt(v: float) -> str:
    return f"{v:.6g}"


class SampleChecker:
    """Checks rows of recorded states ``X`` and outputs ``Y`` of one run (see module doc).

    Blocks are found by name in :func:`neuromech.walker.state_layout` and
    :func:`neuromech.walker.output_layout`; blocks this checker does not know are checked for
    finiteness only.
    """

    def __init__(self, p: np.ndarray, cfg):
        from neuromech.walker import output_layout, state_layout

        self.L, self.Yl = state_layout(cfg), output_layout()
        self.x_names, self.y_names = self.L.element_names, self.Yl.element_names
        P = dict(zip(PARAM_NAMES, np.asarray(p, float).tolist()))
        self.stand = float(standing_hip_height(P))
        self.dt = cfg.dt
        g = CheckColumns(self.L, self.Yl)
        # fibre lengths and their range; MTU lengths and the matching fibre
        self.lce_cols = [k for k, _ in g.lce]
        ranges = [fibre_length_range(unit, P) for _, unit in g.lce]
        self.lce_lo, self.lce_hi = np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges])
        self.lmtu_cols, self.lmtu_lce = [y for y, _ in g.lmtu], [x for _, x in g.lmtu]
        self.discrete = g.discrete
        self.nonneg_x, self.nonpos_x, self.act_cols, self.acc_cols = g.nonneg_x, g.nonpos_x, g.act_cols, g.acc_cols
        self.q0, self.joint_cols, self.qd_cols = g.q0, g.joint_cols, g.qd_cols
        self.stim_cols = g.stim_cols
        self.vce_cols, self.force_cols, self.torque_cols, self.power_cols, self.energy_cols = (
            cols for cols, *_ in g.limited)
        self.limited = g.limited
        self.ke_col = g.ke_col

    # -- helpers ---------------------------------------------------------------------
    def _names(self, which: str):
        return self.x_names if which == "x" else self.y_names

    def first(self, t: np.ndarray, X: np.ndarray, Y: np.ndarray, t_prev: float | None = None,
              x_prev: np.ndarray | None = None) -> Violation | None:
        """First row of ``(t, X, Y)`` that fails a check; ``x_prev`` at ``t_prev`` is the
        state before the first row (for the accumulators' rates).  None if every row passes."""
        X = np.atleast_2d(np.asarray(X, float))
        Y = np.atleast_2d(np.asarray(Y, float))
        t = np.atleast_1d(np.asarray(t, float))
        n = X.shape[0]
        if n == 0:
            return None
        found: list[tuple[int, int, Status, str]] = []

        def elementwise(rank, status, which, cols, mask2d, msg):
            """``mask2d`` (n x len(cols)): failing elements; ``msg(name, value, j)``."""
            rows = np.flatnonzero(mask2d.any(axis=1)) if mask2d.size else np.array([], int)
            if rows.size:
                i = int(rows[0])
                j = int(np.flatnonzero(mask2d[i])[0])
                M = X if which == "x" else Y
                c = int(cols[j])
                found.append((i, rank, status, msg(self._names(which)[c], float(M[i, c]), j)))

        with np.errstate(all="ignore"):
            B = Status.BLEW_UP
            allx = np.arange(X.shape[1])
            ally = np.arange(Y.shape[1])
            elementwise(0, B, "x", allx, ~np.isfinite(X), lambda nm, v, j: f"numerical blow-up (non-finite state {nm})")
            elementwise(1, B, "y", ally, ~np.isfinite(Y),
                        lambda nm, v, j: f"numerical blow-up (non-finite output {nm})")
            if self.lce_cols:
                L = X[:, self.lce_cols]
                elementwise(2, B, "x", self.lce_cols, (L < self.lce_lo) | (L > self.lce_hi),
                            lambda nm, v, j: (f"{'negative ' if v <= 0 else ''}fibre length {nm} = {_fmt(v)} m "
                                              f"outside the model's range [{_fmt(self.lce_lo[j])}, "
                                              f"{_fmt(self.lce_hi[j])}] m"))
            if self.act_cols.size:
                A = X[:, self.act_cols]
                elementwise(3, B, "x", self.act_cols, (A < -_EPS) | (A > 1 + _EPS),
                            lambda nm, v, j: f"activation {nm} = {_fmt(v)} outside [0, 1]")
            for cols, vals in self.discrete:
                D = X[:, cols]
                bad = np.min(np.abs(D[:, :, None] - vals[None, None, :]), axis=2) > 1e-6
                elementwise(4, B, "x", cols, bad,
                            lambda nm, v, j, vals=vals: f"impossible state {nm} = {_fmt(v)} "
                                                        f"(allowed {[int(a) for a in vals]})")
            if self.nonneg_x.size:
                elementwise(5, B, "x", self.nonneg_x, X[:, self.nonneg_x] < -_EPS,
                            lambda nm, v, j: f"impossible negative {nm} = {_fmt(v)}")
            if self.nonpos_x.size:
                elementwise(5, B, "x", self.nonpos_x, X[:, self.nonpos_x] > _EPS,
                            lambda nm, v, j: f"impossible positive {nm} = {_fmt(v)}")
            elementwise(6, B, "x", self.qd_cols, np.abs(X[:, self.qd_cols]) > RUNAWAY_SPEED,
                        lambda nm, v, j: f"runaway velocity {nm} = {_fmt(v)} (limit {RUNAWAY_SPEED:g})")
            elementwise(6, B, "x", self.joint_cols, np.abs(X[:, self.joint_cols]) > RUNAWAY_JOINT_ANGLE,
                        lambda nm, v, j: f"joint angle {nm} = {_fmt(v)} rad beyond +-180 deg")
            hip = X[:, self.q0 + 1]
            elementwise(6, B, "x", [self.q0 + 1], (hip > RUNAWAY_HEIGHT_FACTOR * self.stand)[:, None],
                        lambda nm, v, j: (f"runaway hip height {_fmt(v)} m (> {RUNAWAY_HEIGHT_FACTOR:g} x standing "
                                          f"height {_fmt(self.stand)} m)"))
            # outputs
            if self.stim_cols.size:
                S = Y[:, self.stim_cols]
                elementwise(7, B, "y", self.stim_cols, (S < -_EPS) | (S > 1 + _EPS),
                            lambda nm, v, j: f"stimulation {nm} = {_fmt(v)} outside [0, 1]")
            if self.lmtu_cols:
                Lm = Y[:, self.lmtu_cols]
                elementwise(8, B, "y", self.lmtu_cols, Lm <= 0,
                            lambda nm, v, j: f"negative muscle-tendon length {nm} = {_fmt(v)} m")
                tendon = Lm - X[:, self.lmtu_lce]
                elementwise(8, B, "y", self.lmtu_cols, tendon < 0,
                            lambda nm, v, j: f"negative tendon length: {nm} = {_fmt(v)} m is shorter than its fibre")
            for cols, lim, what, unit in self.limited:
                if cols.size:
                    elementwise(9, B, "y", cols, np.abs(Y[:, cols]) > lim,
                                lambda nm, v, j, what=what, unit=unit, lim=lim:
                                f"runaway {what} {nm} = {_fmt(v)} {unit} (limit {lim:g} {unit})")
            if self.ke_col is not None:
                elementwise(9, B, "y", [self.ke_col], (Y[:, self.ke_col] < -1e-6)[:, None],
                            lambda nm, v, j: f"negative kinetic energy {nm} = {_fmt(v)} J")
            # accumulators: energy rates between rows (and from the state before the first row)
            if self.acc_cols.size and (n > 1 or x_prev is not None):
                A = X[:, self.acc_cols]
                tt = t
                prepended = x_prev is not None and t_prev is not None
                if prepended:
                    A = np.vstack([np.asarray(x_prev, float)[self.acc_cols], A])
                    tt = np.concatenate([[t_prev], t])
                dtr = np.diff(tt)
                rate = np.abs(np.diff(A, axis=0)) / np.where(dtr > 0, dtr, np.inf)[:, None]
                bad = rate > RUNAWAY_POWER
                # rate row i belongs to X row i if the previous state was prepended, else to row i + 1
                mask = bad if prepended else np.vstack([np.zeros((1, bad.shape[1]), bool), bad])
                elementwise(9, B, "x", self.acc_cols, mask,
                            lambda nm, v, j: f"runaway energy accumulator {nm} = {_fmt(v)} J "
                                             f"(rising faster than {RUNAWAY_POWER:g} W)")
            # falls
            elementwise(20, Status.FELL, "x", [self.q0 + 1], (hip < FALL_HIP_FRACTION * self.stand)[:, None],
                        lambda nm, v, j: (f"hip too low ({_fmt(v)} m < {FALL_HIP_FRACTION:g} x standing height "
                                          f"{_fmt(self.stand)} m)"))
            elementwise(21, Status.FELL, "x", [self.q0 + 2], (np.abs(X[:, self.q0 + 2]) > FALL_PITCH)[:, None],
                        lambda nm, v, j: f"HAT pitch beyond 60 deg ({math.degrees(v):.1f} deg)")
        if not found:
            return None
        i, _, status, cause = min(found, key=lambda f: (f[0], f[1]))
        return Violation(i, status, cause)


def check_initial_state(x: np.ndarray, p: np.ndarray, cfg, equilibrium: bool = True) -> str | None:
    """Why the initial state ``x`` cannot start a run (None if it can).

    Checks the shape, that every entry is finite, every fibre length inside the model's
    range and shorter than its muscle-tendon unit, every activation in [0, 1], and (with
    ``equilibrium``, for states built by :func:`neuromech.runner.initial_state`) that every
    Hill muscle is in isometric equilibrium, ``|v_ce| <= EQUILIBRIUM_TOL v_max l_opt``.  The
    remaining checks of :class:`SampleChecker` apply to the first sample as well.
    """
    from neuromech.walker import LEG_Q, LEGS, hill_params, state_layout

    L = state_layout(cfg)
    x = np.asarray(x, float)
    if x.shape != (L.size,):
        return f"initial state has shape {x.shape}, expected ({L.size},)"
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        return f"non-finite initial state {L.element_names[bad[0]]} = {x[bad[0]]}"
    P = dict(zip(PARAM_NAMES, np.asarray(p, float)))  # NumPy floats: x / 0 is inf or nan, not an exception
    q = x[L["q"]]
    with np.errstate(all="ignore"):
        for leg in LEGS:
            ang = q[LEG_Q[leg]]
            for k, u in enumerate(mtu.HILL):
                hp = hill_params(u.name, P)
                name = f"{u.name}_{leg}"
                lce = float(x[L[f"lce_{leg}"].start + k])
                act = float(x[L[f"act_{leg}"].start + k])
                l_mtu = float(mtu.hill_mtu_length(u, ang, P))
                lo, hi = muscle.L_NORM_MIN * hp.l_opt, muscle.L_NORM_MAX * hp.l_opt
                if not lo * (1 - _EPS) <= lce <= hi * (1 + _EPS):
                    neg = "negative " if lce <= 0 else ""
                    return (f"{neg}fibre length lce_{name} = {_fmt(lce)} m at the start, outside the model's range "
                            f"[{_fmt(lo)}, {_fmt(hi)}] m (MTU length {_fmt(l_mtu)} m): no isometric equilibrium")
                if l_mtu <= 0 or lce > l_mtu:
                    return (f"muscle-tendon unit {name} is {_fmt(l_mtu)} m long at the start, shorter than its "
                            f"fibre ({_fmt(lce)} m): no isometric equilibrium")
                if not -_EPS <= act <= 1 + _EPS:
                    return f"activation act_{name} = {_fmt(act)} outside [0, 1] at the start"
                if equilibrium:
                    v, _ = muscle.fibre_velocity(lce, act, l_mtu, hp)
                    v = float(v)
                    vref = hp.v_max * hp.l_opt
                    if not (math.isfinite(v) and abs(v) <= EQUILIBRIUM_TOL * vref):
                        roots = isometric_lengths(hp, act, l_mtu)
                        where = (f"its isometric equilibrium lies at l_ce = {_fmt(roots[0])} m "
                                 f"({roots[0] / hp.l_opt:.3g} l_opt)" if roots else
                                 f"no isometric equilibrium exists in the model's fibre range "
                                 f"[{_fmt(lo)}, {_fmt(min(hi, l_mtu))}] m")
                        return (f"{name} is not in isometric equilibrium at the start: fibre velocity {_fmt(v)} m/s "
                                f"at l_ce = {_fmt(lce)} m, MTU length {_fmt(l_mtu)} m; {where}")
    return None


def isometric_lengths(hp, act: float, l_mtu: float, n: int = 400) -> list[float]:
    """Fibre lengths (m) in the model's range ``[L_NORM_MIN, L_NORM_MAX] l_opt`` (and below the
    MTU length) where the fibre velocity changes sign from lengthening to shortening: the
    stable isometric equilibria of the unit at activation ``act`` (a scan of ``n`` points,
    refined by bisection)."""
    lo, hi = muscle.L_NORM_MIN * hp.l_opt, min(muscle.L_NORM_MAX * hp.l_opt, l_mtu)
    if not hi > lo:
        return []

    def vel(lc):
        with np.errstate(all="ignore"):
            return float(muscle.fibre_velocity(lc, act, l_mtu, hp)[0])

    grid = np.linspace(lo, hi, n)
    v = np.array([vel(lc) for lc in grid])
    out = []
    for k in np.flatnonzero((v[:-1] > 0) & (v[1:] <= 0)):
        a, b = grid[k], grid[k + 1]
        for _ in range(50):
            m = 0.5 * (a + b)
            a, b = (m, b) if vel(m) > 0 else (a, m)
        out.append(0.5 * (a + b))
    return out


def check_config(cfg) -> None:
    """ValueError naming the field for every wrong type or value of a SimConfig."""
    from neuromech.walker import SimConfig

    if not isinstance(cfg, SimConfig):
        raise ValueError(f"cfg must be a neuromech.walker.SimConfig or None, got {type(cfg).__name__}")
    check_config_fields(cfg)
