"""Ankle, knee and hip state machines of each leg (Endo & Herr 2014, Section II-D, Fig. 2).

States are stored as floats (1, 2, 3, ...) in the simulation state and updated once per step
from gait events detected in that step:

* ankle: 1 heel strike -> (foot flat) 2 -> (toe off) 3 -> (heel strike) 1.
  Foot flat is the ball (forefoot) loaded while the foot is in contact, so a landing on the
  ball is foot flat at once and starts stance.
  State 1 engages the ankle dorsiflexor (AD); state 2 runs the soleus (APF) reflexes;
  state 3 holds the ankle with a low-gain PD.
* knee: 1 -> (maximum knee flexion in stance) 2 -> (toe off) 3 -> (knee angle down to
  ``knee_ref`` while extending, after maximum swing flexion) 4 -> (maximum knee extension in
  swing) 1.  Entering 1 engages KE, 2 AKP, 3 KHA, 4 KHP and KF.
* hip: 1 (stance: HAT balance PD) from foot flat to toe off, 2 (swing: thigh PD) otherwise.

Safety transitions, our addition so a missed event cannot lock a machine: a heel strike
moves knee states 3 and 4 to 1; a toe off moves ankle state 1 to 3 and knee states 1 and 2
to 3.  A touchdown counts as a heel strike only after ``swing_min`` seconds of swing
(:func:`foot_contact`): a swing foot that scuffs the ground early in swing neither resets the
knee machine (which would lock the swinging knee with the knee extensor) nor ends swing
control.  The knee's 1 -> 2 transition ("maximum knee flexion during stance") needs the foot
in contact, so a knee that flexes again in late swing does not engage AKP in the air.
The knee's "maximum swing flexion passed" flag is part of the state.  Also ours:
contact events are debounced (:func:`foot_contact`) and the knee's velocity events (maximum
flexion/extension) count only after ``knee_refractory`` seconds in the current knee state,
so velocity jitter right after a transition cannot fire them.
"""

from __future__ import annotations

from enum import IntEnum

import casadi as ca


class Ankle(IntEnum):
    """Ankle machine states (Fig. 2a)."""

    LOADING = 1   #: heel strike to foot flat: dorsiflexor (AD) engaged
    STANCE = 2    #: foot flat to toe off: soleus (APF) reflexes
    SWING = 3     #: toe off to heel strike: low-gain PD


class Knee(IntEnum):
    """Knee machine states (Fig. 2b)."""

    EARLY_STANCE = 1  #: knee extensor (KE) engaged (from max swing extension or heel strike)
    LATE_STANCE = 2   #: from max stance flexion: ankle-knee posterior (AKP) engaged
    EARLY_SWING = 3   #: from toe off: knee-hip anterior (KHA) engaged
    LATE_SWING = 4    #: from knee_ref in swing extension: knee-hip posterior (KHP) and knee flexor (KF)


class Hip(IntEnum):
    """Hip machine states (Fig. 2c)."""

    STANCE = 1  #: HAT balance PD
    SWING = 2   #: thigh PD


def _is(state, k: int):
    return ca.logic_and(state > k - 0.5, state < k + 0.5)


def ankle_next(state, heel_strike, foot_flat, toe_off):
    A = Ankle
    s1 = ca.if_else(ca.logic_and(_is(state, A.LOADING), foot_flat), float(A.STANCE), state)
    s2 = ca.if_else(ca.logic_and(ca.logic_or(_is(s1, A.STANCE), _is(s1, A.LOADING)), toe_off), float(A.SWING), s1)
    return ca.if_else(ca.logic_and(_is(s2, A.SWING), heel_strike), float(A.LOADING), s2)


def knee_next(state, swing_flexed, heel_strike, toe_off, max_flexion, max_extension, below_ref, in_contact=1.0):
    """Return (state_next, swing_flexed_next).

    ``max_flexion``/``max_extension``: the knee velocity changed sign this step (flexing to
    extending / extending to flexing); ``below_ref``: knee angle <= knee_ref; ``in_contact``:
    the foot is in (debounced) ground contact, required for 1 -> 2 (the walker also requires
    ``knee_refractory`` seconds since heel strike, so the impact's jitter is not the stance
    flexion peak).
    """
    K = Knee
    in_stance_1 = ca.logic_and(_is(state, K.EARLY_STANCE), in_contact > 0.5)
    s = ca.if_else(ca.logic_and(in_stance_1, ca.logic_and(max_flexion, ca.logic_not(heel_strike))),
                   float(K.LATE_STANCE), state)
    s = ca.if_else(ca.logic_and(ca.logic_or(_is(s, K.EARLY_STANCE), _is(s, K.LATE_STANCE)), toe_off),
                   float(K.EARLY_SWING), s)
    flexed = ca.if_else(ca.logic_and(_is(s, K.EARLY_SWING), max_flexion), 1.0, swing_flexed)
    s = ca.if_else(ca.logic_and(ca.logic_and(_is(s, K.EARLY_SWING), flexed > 0.5), below_ref), float(K.LATE_SWING), s)
    s = ca.if_else(ca.logic_and(_is(s, K.LATE_SWING), max_extension), float(K.EARLY_STANCE), s)
    s = ca.if_else(ca.logic_and(ca.logic_or(_is(s, K.EARLY_SWING), _is(s, K.LATE_SWING)), heel_strike),
                   float(K.EARLY_STANCE), s)
    flexed = ca.if_else(_is(s, K.EARLY_SWING), flexed, 0.0)
    return s, flexed


def foot_contact(loaded, off_time, phase_time, raw_loaded, dt, debounce, swing_min=0.0):
    """Debounced foot contact.

    Returns ``(heel_strike, toe_off, loaded_next, off_time_next, phase_time_next)``.
    ``raw_loaded``: the foot's load exceeds the threshold at this step; ``phase_time``: time (s)
    since the last heel strike (in stance) or toe off (in swing).  A heel strike is the
    first loaded step of a foot in swing once it has been in swing for ``swing_min`` s; a
    touchdown earlier in swing is a scuff and fires nothing (if
    the foot is still loaded when ``swing_min`` is reached, the heel strike fires then).  A toe
    off needs ``debounce`` seconds of continuous unloading (``off_time`` counts them), so a foot
    bouncing on the stiff contact does not toggle the state machines (our additions; detection
    of toe off lags by ``debounce``).
    """
    off_next = ca.if_else(raw_loaded, 0.0, off_time + dt)
    was = loaded > 0.5
    heel_strike = ca.logic_and(ca.logic_and(ca.logic_not(was), raw_loaded), phase_time >= swing_min - 1e-12)
    toe_off = ca.logic_and(was, off_next >= debounce - 1e-12)
    loaded_next = ca.if_else(toe_off, 0.0, ca.if_else(heel_strike, 1.0, loaded))
    phase_next = ca.if_else(ca.logic_or(heel_strike, toe_off), 0.0, phase_time + dt)
    return heel_strike, toe_off, loaded_next, off_next, phase_next


def hip_next(state, foot_flat, toe_off):
    s = ca.if_else(ca.logic_and(_is(state, Hip.SWING), foot_flat), float(Hip.STANCE), state)
    return ca.if_else(ca.logic_and(_is(s, Hip.STANCE), toe_off), float(Hip.SWING), s)


def entered(before, after, k: int):
    """1 when the machine enters state k in this step."""
    return ca.logic_and(ca.logic_not(_is(before, k)), _is(after, k))


def in_state(state, k: int):
    return _is(state, k)
