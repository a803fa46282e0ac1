"""The criteria of a run's checks, in one place: the limits (``FALL_*``, ``RUNAWAY_*``), the
state and output columns each check reads (:class:`CheckColumns`), and the checks as CasADi
expressions that the compiled step runs on every integration step (:func:`step_checks`, used by
:func:`neuromech.walker.step_check`).  :class:`neuromech.outcome.SampleChecker` checks recorded
rows with the same columns and limits.  Knows neither the walker nor the runner (they import it).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from eom.params import standing_hip_height
from neuromech import muscle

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
#: slack on range checks of floating-point states (relative, or absolute for 0/1 bounds)
EPS = 1e-9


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
    model's range ``[L_NORM_MIN, L_NORM_MAX] l_opt`` widened by ``EPS`` (``P`` maps names to
    numbers or CasADi symbols)."""
    l_opt = P[f"{unit}_l_opt"]
    return muscle.L_NORM_MIN * l_opt * (1 - EPS), muscle.L_NORM_MAX * l_opt * (1 + EPS)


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


def step_checks(x, y: dict, increments: dict, P, L, Yl, dt: float):
    """The checks of :class:`neuromech.outcome.SampleChecker` as CasADi expressions, for the compiled step
    (:func:`neuromech.walker.step_check`) to run on every integration step.

    ``x``: the state at step n (an SX vector in the order of ``L``, the state layout of
    :func:`neuromech.walker.state_layout`; ``Yl`` is its output layout);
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
    blown += [ca.mmin(l_norm) < muscle.L_NORM_MIN * (1 - EPS) * (1 + RANGE_MARGIN),
              ca.mmax(l_norm) > muscle.L_NORM_MAX * (1 + EPS) * (1 - RANGE_MARGIN)]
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
