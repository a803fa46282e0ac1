"""Symbolic derivation of the planar 7-segment, 9-DoF body with ``sympy.physics.mechanics``.

Coordinates ``q`` (all angles in rad, lengths in m), in this order (:data:`COORDINATES`):

====  ============  ==========================================================================
 0    ``x``         hip joint, horizontal position in the world (+ = walking direction)
 1    ``y``         hip joint, height above the ground (+ = up)
 2    ``pitch``     HAT pitch from vertical, + = trunk leaning forward
 3-5  ``hip_r``, ``knee_r``, ``ankle_r``  right-leg joint angles
 6-8  ``hip_l``, ``knee_l``, ``ankle_l``  left-leg joint angles
====  ============  ==========================================================================

Joint angles follow the convention of the shipped human data (``neuromech/data``): hip flexion +,
knee flexion +, ankle dorsiflexion +.  **Zero pose**: trunk vertical, both legs straight
and vertical below the hip, feet at right angles to the shanks (soles horizontal).

Segment orientations, measured counter-clockwise about world z from the world axes
(world x forward, y up), are therefore

* HAT:   ``-pitch``
* thigh: ``hip - pitch``                 (knee in front of the hip when > 0)
* shank: ``hip - pitch - knee``
* foot:  ``hip - pitch - knee + ankle``  (toes up when > 0)

Inputs: six joint torques ``tau`` ordered as the joint coordinates (hip_r, knee_r,
ankle_r, hip_l, knee_l, ankle_l), each positive in the positive direction of its angle,
acting on the distal segment with the reaction on the proximal one (so the internal
*extensor* moment of the data is ``-tau`` at all three joints); and external forces
``fext`` in world axes at the contact points, ordered (heel_r x, y, ball_r x, y,
heel_l x, y, ball_l x, y), in N.

Equations of motion: ``M(q) qdd = F(q, qd, tau, fext)``, with ``qd = u`` (Kane's method).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import sympy as sp
import sympy.physics.mechanics as me

from eom.params import BODY_PARAM_NAMES

COORDINATES: tuple[str, ...] = (
    "x", "y", "pitch", "hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l",
)
COORDINATE_UNITS: tuple[str, ...] = ("m", "m") + ("rad",) * 7
JOINTS: tuple[str, ...] = COORDINATES[3:]
CONTACT_FORCES: tuple[str, ...] = tuple(
    f"{pt}_{side}_{ax}" for side in ("r", "l") for pt in ("heel", "ball") for ax in ("x", "y")
)
SEGMENTS: tuple[str, ...] = ("hat", "thigh_r", "shank_r", "foot_r", "thigh_l", "shank_l", "foot_l")
N_Q = len(COORDINATES)
N_TAU = len(JOINTS)
N_FEXT = len(CONTACT_FORCES)


@dataclass
class BodySymbolics:
    """Everything symbolic about the body, as plain SymPy symbols (no functions of time).

    Matrices are column vectors unless noted.  ``contact_pos``/``contact_vel`` are 8x1
    (heel_r x, y, ball_r x, y, heel_l x, y, ball_l x, y); ``seg_com_pos``/``seg_com_vel``
    are 14x1 (x, y of each segment in :data:`SEGMENTS` order); ``seg_angle``/``seg_omega``
    are 7x1 absolute angles (counter-clockwise, rad) and angular velocities.
    """

    q: sp.Matrix
    u: sp.Matrix
    tau: sp.Matrix
    fext: sp.Matrix
    p: sp.Matrix
    mass_matrix: sp.Matrix
    forcing: sp.Matrix
    contact_pos: sp.Matrix
    contact_vel: sp.Matrix
    seg_com_pos: sp.Matrix
    seg_com_vel: sp.Matrix
    seg_angle: sp.Matrix
    seg_omega: sp.Matrix
    com_pos: sp.Matrix
    com_vel: sp.Matrix
    kinetic_energy: sp.Expr
    potential_energy: sp.Expr
    joint_pos: sp.Matrix = field(default_factory=lambda: sp.zeros(0, 1))


@lru_cache(maxsize=1)
def derive_body() -> BodySymbolics:
    """Derive the body equations of motion (takes a few seconds; cached per process)."""
    t = me.dynamicsymbols._t
    qf = me.dynamicsymbols(" ".join(f"q_{n}" for n in COORDINATES))
    uf = me.dynamicsymbols(" ".join(f"u_{n}" for n in COORDINATES))
    tau = sp.symbols(" ".join(f"tau_{n}" for n in JOINTS))
    fext = sp.symbols(" ".join(f"F_{n}" for n in CONTACT_FORCES))
    P = dict(zip(BODY_PARAM_NAMES, sp.symbols(" ".join(BODY_PARAM_NAMES))))
    g = P["g"]

    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    qx, qy, pitch = qf[0], qf[1], qf[2]
    T = N.orientnew("T", "Axis", (-pitch, N.z))
    hip = O.locatenew("hip", qx * N.x + qy * N.y)

    bodies: list[tuple[str, me.ReferenceFrame, me.Point, sp.Symbol, sp.Symbol]] = []
    hat_com = hip.locatenew("hat_com", P["c_hat"] * T.y)
    bodies.append(("hat", T, hat_com, P["m_hat"], P["i_hat"]))

    loads: list = []
    contacts: list[me.Point] = []
    joints: list[me.Point] = [hip]
    frames = {"hat": T}
    fidx = 0
    for side, (qh, qk, qa), (th, tk, ta) in (
        ("r", qf[3:6], tau[0:3]),
        ("l", qf[6:9], tau[3:6]),
    ):
        A = T.orientnew(f"A_{side}", "Axis", (qh, T.z))          # thigh
        S = A.orientnew(f"S_{side}", "Axis", (-qk, A.z))         # shank
        Fr = S.orientnew(f"F_{side}", "Axis", (qa, S.z))          # foot
        knee = hip.locatenew(f"knee_{side}", -P["l_thigh"] * A.y)
        ankle = knee.locatenew(f"ankle_{side}", -P["l_shank"] * S.y)
        joints += [knee, ankle]
        bodies.append((f"thigh_{side}", A, hip.locatenew("c", -P["c_thigh"] * A.y), P["m_thigh"], P["i_thigh"]))
        bodies.append((f"shank_{side}", S, knee.locatenew("c", -P["c_shank"] * S.y), P["m_shank"], P["i_shank"]))
        bodies.append((f"foot_{side}", Fr,
                       ankle.locatenew("c", P["foot_com_x"] * Fr.x + P["foot_com_y"] * Fr.y),
                       P["m_foot"], P["i_foot"]))
        heel = ankle.locatenew(f"heel_{side}", P["heel_x"] * Fr.x + P["heel_y"] * Fr.y)
        ball = ankle.locatenew(f"ball_{side}", P["ball_x"] * Fr.x + P["ball_y"] * Fr.y)
        for pt in (heel, ball):
            contacts.append(pt)
            loads.append((pt, fext[fidx] * N.x + fext[fidx + 1] * N.y))
            fidx += 2
        # joint torque pairs: + in the + direction of each joint angle
        loads += [(A, th * N.z), (T, -th * N.z)]
        loads += [(S, -tk * N.z), (A, tk * N.z)]
        loads += [(Fr, ta * N.z), (S, -ta * N.z)]
        frames.update({f"thigh_{side}": A, f"shank_{side}": S, f"foot_{side}": Fr})

    qd_to_u = {qi.diff(t): ui for qi, ui in zip(qf, uf)}

    def vel(pt: me.Point) -> me.Vector:
        return pt.pos_from(O).dt(N).subs(qd_to_u)

    rigid = []
    for name, frame, com, m, inertia in bodies:
        com.set_vel(N, vel(com))
        frame.set_ang_vel(N, frame.ang_vel_in(N).subs(qd_to_u))
        rb = me.RigidBody(name, com, frame, m, (me.inertia(frame, 0, 0, inertia), com))
        rigid.append(rb)
        loads.append((com, -m * g * N.y))
    for pt in contacts:
        pt.set_vel(N, vel(pt))

    kane = me.KanesMethod(N, q_ind=qf, u_ind=uf, kd_eqs=[qi.diff(t) - ui for qi, ui in zip(qf, uf)])
    kane.kanes_equations(rigid, loads)

    q = sp.Matrix(sp.symbols(" ".join(COORDINATES)))
    u = sp.Matrix(sp.symbols(" ".join(f"{n}_d" for n in COORDINATES)))
    plain = {**dict(zip(uf, u)), **dict(zip(qf, q))}

    def clean(expr):
        return sp.sympify(expr).xreplace(plain)

    def xy(vec: me.Vector) -> list:
        return [clean(vec.dot(N.x)), clean(vec.dot(N.y))]

    mtot = sum(b[3] for b in bodies)
    com_pos = sum((b[2].pos_from(O) * b[3] for b in bodies), me.Vector(0)) / mtot
    com_vel = sum((b[2].vel(N) * b[3] for b in bodies), me.Vector(0)) / mtot
    ke = sum(rb.kinetic_energy(N) for rb in rigid)
    pe = sum(b[3] * g * b[2].pos_from(O).dot(N.y) for b in bodies)
    angles = {"hat": -pitch}
    for side, (qh, qk, qa) in (("r", qf[3:6]), ("l", qf[6:9])):
        angles[f"thigh_{side}"] = qh - pitch
        angles[f"shank_{side}"] = qh - pitch - qk
        angles[f"foot_{side}"] = qh - pitch - qk + qa

    return BodySymbolics(
        q=q,
        u=u,
        tau=sp.Matrix(tau),
        fext=sp.Matrix(fext),
        p=sp.Matrix([P[n] for n in BODY_PARAM_NAMES]),
        mass_matrix=kane.mass_matrix.xreplace(plain),
        forcing=kane.forcing.xreplace(plain),
        contact_pos=sp.Matrix([c for pt in contacts for c in xy(pt.pos_from(O))]),
        contact_vel=sp.Matrix([c for pt in contacts for c in xy(pt.vel(N))]),
        seg_com_pos=sp.Matrix([c for b in bodies for c in xy(b[2].pos_from(O))]),
        seg_com_vel=sp.Matrix([c for b in bodies for c in xy(b[2].vel(N))]),
        seg_angle=sp.Matrix([clean(angles[s]) for s in SEGMENTS]),
        seg_omega=sp.Matrix([clean(frames[s].ang_vel_in(N).dot(N.z)) for s in SEGMENTS]),
        com_pos=sp.Matrix(xy(com_pos)),
        com_vel=sp.Matrix(xy(com_vel)),
        kinetic_energy=clean(ke),
        potential_energy=clean(pe),
        joint_pos=sp.Matrix([c for pt in joints for c in xy(pt.pos_from(O))]),
    )
