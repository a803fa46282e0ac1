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
:func:`step_checks` is the same checks as CasADi expressions, which the compiled step runs on
every integration step (:func:`neuromech.walker.step_check`, a flag in the state), so that a
failure between recorded samples is seen; the runner then finds its step with the
SampleChecker, one step at a time (:func:`neuromech.runner.simulate`).  Both read their columns
from :class:`CheckColumns` and their limits from the constants below.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from eom.params import standing_hip_height
from neuromech import mtu, muscle
from neuromech.checks import check_config_fields
from neuromech.params import PARAM_NAMES


class Status(StrEnum):
    """Outcome of a run (a ``str``: ``Status.FELL == "fell"``)."""

    COMPLETED = "completed"
    FELL = "fell"
    BLEW_UP = "blew_up"
    INFEASIBLE_START = "infeasible_start"
    TIMED_OUT = "timed_out"


STATUSES: tuple[str, ...] = tuple(s.value for s in Status)

FALL_HIP_FRACTION = 0.6
FALL_PITCH = math.radians(60.0)
#: |generalized velocity| (m/s or rad/s) beyond which a run has blown up
RUNAWAY_SPEED = 50.0
#: |joint angle| (rad) beyond which a joint has turned over (physically impossible)
RUNAWAY_JOINT_ANGLE = math.pi
#: hip height (multiples of the standing hip height) beyond which the body has been launched
RUNAWAY_HEIGHT_FACTOR = 5.0
#: |fibre velocity| (m/s): 100 x the fastest maximum shortening velocity the bounds allow
RUNAWAY_FIBRE_SPEED = 1.5e3
#: |force| (N) of a unit or a contact point, |torque| (N m), |power| (W), |energy| (J)
RUNAWAY_FORCE = 1e7
RUNAWAY_TORQUE = 1e6
RUNAWAY_POWER = 1e7
RUNAWAY_ENERGY = 1e8
#: a muscle starts in isometric equilibrium if |v_ce| <= this x v_max l_opt
EQUILIBRIUM_TOL = 1e-3
#: slack on range checks of floating-point states (relative, or absolute for 0/1 bounds)
_EPS = 1e-9


@dataclass(frozen=True)
class Violation:
    """First failing sample ``index`` of the rows checked, its ``status`` and ``cause``."""

    index: int
    status: Status
    cause: str


def _fmt(v: float) -> str:
    return f"{v:.6g}"


#: state elements with a set of allowed values (contiguous integers), by element-name prefix
DISCRETE_STATES = {"fsm_ankle_": (1, 2, 3), "fsm_knee_": (1, 2, 3, 4), "fsm_hip_": (1, 2),
                   "knee_swing_flexed_": (0, 1), "foot_loaded_": (0, 1), "clutch_mode_": (0, 1, 2),
                   "sliding_": (0, 1)}
#: state elements that cannot be negative (times by name ending, positive works by prefix) or positive
NONNEG_SUFFIXES = ("_time_r", "_time_l")
NONNEG_PREFIXES = ("W_ce_pos_", "W_el_pos_", "W_joint_pos_")
NONPOS_PREFIXES = ("W_ce_neg_", "W_joint_neg_")
#: state blocks (by prefix) that accumulate an energy: their rate is a power, at most RUNAWAY_POWER
ACCUMULATOR_BLOCKS = ("E_met", "W_")
#: output blocks (by prefix) with a runaway limit on their magnitude: (prefixes, limit, what, unit)
OUTPUT_LIMITS = ((("vce_",), RUNAWAY_FIBRE_SPEED, "fibre velocity", "m/s"),
                 (("force_", "grf_"), RUNAWAY_FORCE, "force", "N"),
                 (("tau_", "lig_"), RUNAWAY_TORQUE, "torque", "N m"),
                 (("P_met",), RUNAWAY_POWER, "power", "W"),
                 (("energy",), RUNAWAY_ENERGY, "energy", "J"))
#: relative margin of the compiled step's accumulator-rate check (:func:`step_checks`) below
#: RUNAWAY_POWER: the checker's rate is a difference of two states over a difference of two
#: times, which rounding makes up to ~1e-7 larger than the step's increment over dt
RATE_MARGIN = 1e-6
#: relative margin by which :func:`step_checks` narrows the fibre-length range (it divides by
#: l_opt where the checker multiplies: a few roundings)
RANGE_MARGIN = 1e-12


def fibre_length_range(unit: str, P) -> tuple:
    """``(lo, hi)``: the fibre lengths (m) of Hill unit ``unit`` that the checks allow, the
    model's range ``[L_NORM_MIN, L_NORM_MAX] l_opt`` widened by ``_EPS`` (``P`` maps names to
    numbers or CasADi symbols)."""
    l_opt = P[f"{unit}_l_opt"]
    return muscle.L_NORM_MIN * l_opt * (1 - _EPS), muscle.L_NORM_MAX * l_opt * (1 + _EPS)


class CheckColumns:
    """The columns of the state layout ``L`` and the output layout ``Yl`` that each check reads
    (by block and element name), shared by :class:`SampleChecker` and the compiled step's
    :func:`step_checks`, so that both check the same elements with the same limits."""

    def __init__(self, L, Yl):
        xn, yn = L.element_names, Yl.element_names
        xi = {n: i for i, n in enumerate(xn)}
        yi = {n: i for i, n in enumerate(yn)}
        #: (state column, Hill unit) of every fibre length; (output column, state column) of each
        #: MTU length and its fibre
        self.lce, self.lmtu = [], []
        for blk, sl in L.blocks.items():
            if blk.startswith("lce_"):
                for k in range(sl.start, sl.stop):
                    self.lce.append((k, xn[k].split("_")[1]))
                    ym = yi.get("lmtu_" + xn[k][len("lce_"):])
                    if ym is not None:
                        self.lmtu.append((ym, k))
        self.discrete = []
        for pre, vals in DISCRETE_STATES.items():
            cols = [i for n, i in xi.items() if n.startswith(pre)]
            if cols:
                self.discrete.append((np.array(cols), np.array(vals, float)))
        self.nonneg_x = np.array([i for n, i in xi.items() if n.endswith(NONNEG_SUFFIXES)
                                  or n.startswith(NONNEG_PREFIXES)], int)
        self.nonpos_x = np.array([i for n, i in xi.items() if n.startswith(NONPOS_PREFIXES)], int)
        self.act_cols = np.array([k for b, sl in L.blocks.items() if b.startswith("act_")
                                  for k in range(sl.start, sl.stop)], int)
        self.acc_cols = np.array([k for b, sl in L.blocks.items() if b.startswith(ACCUMULATOR_BLOCKS)
                                  for k in range(sl.start, sl.stop)], int)
        q = L["q"]
        self.q0 = q.start
        self.joint_cols = np.arange(q.start + 3, q.stop)
        self.qd_cols = np.arange(L["qd"].start, L["qd"].stop)

        def ycols(*prefixes):
            return np.array([k for b, sl in Yl.blocks.items() if b.startswith(prefixes)
                             for k in range(sl.start, sl.stop)], int)

        self.stim_cols = ycols("stim_")
        #: (output columns, limit, what, unit) of each runaway limit on a magnitude
        self.limited = [(ycols(*pre), lim, what, unit) for pre, lim, what, unit in OUTPUT_LIMITS]
        self.ke_col = yi.get("E_kinetic")
        #: state columns that the step's non-finite check reads (:func:`step_checks`): the
        #: coordinates, their rates, the fibre lengths and the newest entry of each delay buffer
        self.finite_x = np.array([k for b, sl in L.blocks.items() if b in ("q", "qd") or b.startswith("lce_")
                                  for k in range(sl.start, sl.stop)]
                                 + [sl.stop - 1 for b, sl in L.blocks.items()
                                    if b.startswith("buf_") and sl.stop > sl.start],
                                 int)


def step_checks(x, y: dict, increments: dict, P, cfg, dt: float):
    """The checks of :class:`SampleChecker` as CasADi expressions, for the compiled step
    (:func:`neuromech.walker.step_check`) to run on every integration step.

    ``x``: the state at step n (an SX vector in :func:`neuromech.walker.state_layout` order);
    ``y``: its outputs that the step computes anyway, by output element name; ``increments``:
    each accumulator block's increment (J) over the step n -> n+1, by block name.  Returns
    ``(blown, fell, runaway_rate)`` (0/1): a blow-up or a fall criterion fails at step n, an
    accumulator rises faster than ``RUNAWAY_POWER`` over the step (a failure of step n+1).

    The thresholds are the checker's (this module's constants); some checks are supersets,
    cheaper in code: a sum is non-finite if any element is (or, harmlessly, if it overflows), the
    magnitudes of an output group are summed before their limit is applied (so are the
    accumulators' increments), and the rate limit is ``RATE_MARGIN`` low.  The step may thus
    detect where the checker finds nothing (the runner then clears its flag and goes on), never
    the other way round, except for what it leaves to the recorded samples and to every step the
    runner refines:

    * outputs the step does not compute (``P_met_um``, ``P_met_bh``, the ``energy`` block and the
      centre of mass: ~30 % of the step);
    * what the step cannot produce from a state that passed, so that the recorded samples see it
      first: a discrete state other than its allowed values (each is set to a constant or
      kept), a negative time or positive-work accumulator or a positive negative-work one (each
      adds ``dt``, ``fmax(., 0)`` or ``fmin(., 0)``), an activation or a stimulation outside
      [0, 1] (the stimulation is clipped to ``[prestim, 1]``, also for NaN, and the activation
      relaxes towards it), a non-finite soleus feedback (from the checked buffers), and a
      non-finite state that none of ``q``, ``qd``, ``lce_*`` and the buffers' newest entries
      (the non-finite check) shows: the older buffer entries were the newest once, the
      accumulators' increments are checked, the clutch locks, anchors and GRF peaks follow from
      joint angles, contact points and ground forces, the rest are counters and flags;
    * ``P_met_kr``, which is ``E_met_kr``'s rate (the rate check covers it).
    """
    import casadi as ca

    from neuromech.walker import output_layout, state_layout

    L, Yl = state_layout(cfg), output_layout()
    g = CheckColumns(L, Yl)
    yi = {n: i for i, n in enumerate(Yl.element_names)}
    ycol = {yi[n]: v for n, v in y.items()}

    def total(vals, absolute=True):
        vals = [ca.fabs(v) for v in vals] if absolute else list(vals)
        return sum(vals[1:], vals[0])

    def beyond(value, lim):
        """``value > lim``, or ``value`` NaN."""
        return ca.logic_not(value <= lim)

    blown = [ca.logic_not(ca.fabs(total([x[int(k)] for k in g.finite_x], absolute=False)) < ca.inf)]  # inf, NaN
    # fibre lengths: l_ce / l_opt (the muscle model's own l_norm) inside the checker's range,
    # narrowed by RANGE_MARGIN, so that rounding cannot let a length the checker refuses pass
    l_norm = ca.vertcat(*(x[k] / P[f"{unit}_l_opt"] for k, unit in g.lce))
    blown += [ca.mmin(l_norm) < muscle.L_NORM_MIN * (1 - _EPS) * (1 + RANGE_MARGIN),
              ca.mmax(l_norm) > muscle.L_NORM_MAX * (1 + _EPS) * (1 - RANGE_MARGIN)]
    qd = [ca.fabs(x[int(k)]) for k in g.qd_cols]
    joints = [ca.fabs(x[int(k)]) for k in g.joint_cols]
    blown += [ca.mmax(ca.vertcat(*qd)) > RUNAWAY_SPEED, ca.mmax(ca.vertcat(*joints)) > RUNAWAY_JOINT_ANGLE]
    stand = standing_hip_height(P)
    hip = x[g.q0 + 1]
    blown.append(hip > RUNAWAY_HEIGHT_FACTOR * stand)
    lmtu = [(ycol[ym], x[k]) for ym, k in g.lmtu if ym in ycol]
    if lmtu:
        blown += [ca.mmin(ca.vertcat(*(m for m, _ in lmtu))) <= 0,
                  ca.mmin(ca.vertcat(*(m - lc for m, lc in lmtu))) < 0]
    for cols, lim, _, _ in g.limited:
        have = [ycol[int(k)] for k in cols if int(k) in ycol and not Yl.element_names[int(k)].startswith("P_met")]
        if have:
            blown.append(beyond(total(have), lim))
    fell = ca.logic_or(hip < FALL_HIP_FRACTION * stand, ca.fabs(x[g.q0 + 2]) > FALL_PITCH)
    parts = []
    for blk, inc in increments.items():
        n = inc.numel()
        vals = [inc[i] for i in range(n)]
        if (blk + "_").startswith(NONNEG_PREFIXES):
            parts.append(total(vals, absolute=False))           # fmax(., 0) increments
        elif (blk + "_").startswith(NONPOS_PREFIXES):
            parts.append(-total(vals, absolute=False))          # fmin(., 0) increments
        else:
            parts.append(total(vals))
    rate = beyond(total(parts, absolute=False), RUNAWAY_POWER * (1 - RATE_MARGIN) * dt) if parts else ca.SX(0)
    out = blown[0]
    for c in blown[1:]:
        out = ca.logic_or(out, c)
    return out, fell, rate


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
