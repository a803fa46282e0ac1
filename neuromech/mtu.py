"""Geometry of the nine muscle-tendon units of each leg: constant moment arms.

Each unit spans one or two joints.  With joint angles in the model's convention (hip
flexion +, knee flexion +, ankle dorsiflexion +), a unit's length changes by
``sum_j s_j r_j theta_j``, where ``s_j = +1`` if a + rotation of joint j lengthens the unit.
A unit pulling with tension F >= 0 applies ``tau_j = -s_j r_j F`` at each joint it spans
(the same r for length and torque, so the geometry is energy-consistent: F dl = -tau dtheta).

Moment arms are parameters ``r_<UNIT>_<joint>`` of :mod:`neuromech.params`.
"""

from __future__ import annotations

from dataclasses import dataclass

JOINT_INDEX = {"hip": 0, "knee": 1, "ankle": 2}  # order of a leg's joints in q and tau


@dataclass(frozen=True)
class Unit:
    name: str
    kind: str                      # "hill" or "clutch"
    spans: tuple[tuple[str, int], ...]  # (joint, s) pairs
    muscle: str                    # the human muscle (group) it stands for, as named in
                                   # metabolics.DEFAULT_SLOW_TWITCH_FRACTION (its fibre types)
    description: str = ""

    def arm(self, joint: str) -> str:
        return f"r_{self.name}_{joint}"


#: The nine units and the human muscles they stand for: the one place of this mapping (the
#: metabolic models take each unit's fibre-type fraction by ``Unit.muscle``).
UNITS: tuple[Unit, ...] = (
    Unit("APF", "hill", (("ankle", +1),), "soleus", "ankle plantar flexor"),
    Unit("HE", "hill", (("hip", +1),), "gluteus_maximus", "hip extensor"),
    Unit("HF", "hill", (("hip", -1),), "iliopsoas", "hip flexor (grouped hip flexors)"),
    Unit("AD", "clutch", (("ankle", -1),), "tibialis_anterior", "ankle dorsiflexor"),
    Unit("AKP", "clutch", (("ankle", +1), ("knee", -1)), "gastrocnemius", "ankle-knee posterior"),
    Unit("KE", "clutch", (("knee", +1),), "vasti", "knee extensor"),
    Unit("KF", "clutch", (("knee", -1),), "biceps_femoris_short", "knee flexor (biceps femoris short head)"),
    Unit("KHP", "clutch", (("knee", -1), ("hip", +1)), "hamstrings", "knee-hip posterior"),
    Unit("KHA", "clutch", (("knee", +1), ("hip", -1)), "rectus_femoris", "knee-hip anterior"),
)
UNIT = {u.name: u for u in UNITS}
UNIT_NAMES: tuple[str, ...] = tuple(u.name for u in UNITS)
HILL: tuple[Unit, ...] = tuple(u for u in UNITS if u.kind == "hill")
CLUTCH: tuple[Unit, ...] = tuple(u for u in UNITS if u.kind == "clutch")


def length_change(unit: Unit, angles, P):
    """``sum_j s_j r_j theta_j`` (m); ``angles`` = (hip, knee, ankle) of one leg, ``P`` maps
    parameter names to values (floats or CasADi SX)."""
    return sum(s * P[unit.arm(j)] * angles[JOINT_INDEX[j]] for j, s in unit.spans)


def hill_mtu_length(unit: Unit, angles, P):
    """Length (m) of a Hill-type unit: ``l_opt + l_slack`` at its reference angle
    ``ref_<UNIT>`` (the same for every joint it spans), plus :func:`length_change` from there."""
    ref = P[f"ref_{unit.name}"]
    return (P[f"{unit.name}_l_opt"] + P[f"{unit.name}_l_slack"] + length_change(unit, angles, P)
            - length_change(unit, [ref] * 3, P))


def length_rate(unit: Unit, rates, P):
    """Time derivative of :func:`length_change` (m/s) for joint angular rates ``rates``."""
    return length_change(unit, rates, P)


def joint_torques(unit: Unit, force, P) -> list:
    """Torques (hip, knee, ankle) in N m that tension ``force`` (N) applies, ``-s r F``."""
    tau = [0.0, 0.0, 0.0]
    for j, s in unit.spans:
        tau[JOINT_INDEX[j]] = -s * P[unit.arm(j)] * force
    return tau
