"""Clutch-spring units: an isometric force source in series with a linear tendon spring.

When the state machine engages a unit its fibre length locks at that instant, so the tendon
is at rest length then; afterwards the tendon carries ``k * stretch`` (tension only), with
``stretch = l - l_lock`` the unit's length change since engagement.  The unit disengages by
itself when its spring returns to rest length after having been stretched.

The isometric force source cannot hold more than its ``f_max``: beyond it the fibre yields
(the lock slides so that the spring carries exactly ``f_max``), a slipping clutch that
dissipates the work done on it.  So a unit's activation ``F / f_max`` never exceeds 1.

State per unit (kept in the simulation state vector): ``mode`` (0 free, 1 engaged but not yet
stretched, 2 engaged and stretched) and ``lock`` (the unit length at engagement, m).  A unit
still in mode 1 when the state that engaged it ends is released (it stored nothing).

All functions are branch-free (CasADi ``if_else``/``fmax``) and accept floats or SX.
"""

from __future__ import annotations

import casadi as ca

FREE, ENGAGED, LOADED = 0.0, 1.0, 2.0
#: stretch (m) beyond which an engaged unit counts as loaded, at most.  It must exceed the
#: unit-length jitter of the stiff foot contact (~1e-5 m per 0.5 ms step in stance): with 1e-6 m
#: a unit engaged at a turning point of its length was "loaded" by one step of jitter and
#: released by the next (stretch back to <= 0), so AKP in stance never carried load.
STRETCH_EPS = 1e-3
#: ... and the force (fraction of f_max) beyond which it counts as loaded, whichever stretch is
#: smaller: a unit engaged but never loaded is released when its state ends, with a force jump of
#: at most this (0.5 % f_max, e.g. 4 N for the dorsiflexor, instead of k x 1 mm = 500 N for a
#: stiff one).
LOAD_EPS_FMAX = 5e-3


def clutch_force(mode, lock, length, k, f_max=ca.inf):
    """Tendon force (N) of a unit with stiffness ``k`` (N/m) at unit length ``length`` (m),
    capped at ``f_max`` (N)."""
    return ca.if_else(mode > 0.5, ca.fmin(f_max, k * ca.fmax(0.0, length - lock)), 0.0)


def fibre_velocity(mode, lock, length, rate, k, f_max):
    """Velocity (m/s, + lengthening) of the clutch unit's fibre: 0 while the isometric source
    holds; ``rate`` (the unit's lengthening rate, m/s) while the spring is at the ``f_max`` cap and
    the unit lengthens, i.e. the fibre yields and does the negative work ``-f_max rate``."""
    capped = ca.logic_and(mode > 0.5, k * (length - lock) >= f_max)
    return ca.if_else(ca.logic_and(capped, rate > 0.0), rate, 0.0)


def clutch_update(mode, lock, length, engage, state_active, k=None, f_max=None):
    """Mode and lock for the next step.

    ``length``: unit length now; ``engage``: 1 at the step where the engaging state is
    entered (the lock is taken at this length); ``state_active``: 1 while that state lasts;
    ``k``, ``f_max``: stiffness (N/m) and force cap (N); with both given, the load threshold
    is ``min(STRETCH_EPS, LOAD_EPS_FMAX f_max / k)`` and a lock stretched beyond ``f_max / k``
    slides (the fibre yields).  Returns ``(mode_next, lock_next)``.
    """
    eps = STRETCH_EPS if k is None or f_max is None else ca.fmin(STRETCH_EPS, LOAD_EPS_FMAX * f_max / k)
    if k is not None and f_max is not None:
        lock = ca.if_else(mode > 0.5, ca.fmax(lock, length - f_max / k), lock)
    stretch = length - lock
    loaded = ca.if_else(ca.logic_and(mode > 0.5, stretch > eps), LOADED, mode)
    released = ca.if_else(
        ca.logic_or(ca.logic_and(loaded > 1.5, stretch <= 0.0),
                    ca.logic_and(ca.logic_and(loaded > 0.5, loaded < 1.5), state_active < 0.5)),
        FREE, loaded)
    engage_now = ca.logic_and(engage > 0.5, released < 0.5)
    mode_next = ca.if_else(engage_now, ENGAGED, released)
    lock_next = ca.if_else(engage_now, length, lock)
    return mode_next, lock_next
