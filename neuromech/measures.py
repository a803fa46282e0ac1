"""The paper's measures from gait signals (pure NumPy): energy transfer by biarticular units
(eq. 15), whole-body energies and percent recovery (eqs. 16-18), mechanical efficiencies
(eqs. 19-21) and the relative contributions of the soleus feedback terms (Section III-D).

The cost of transport (eq. 13) and the Table III fibre and elastic works of a simulated run are
computed once, from the accumulators the compiled step integrates every step, in
:mod:`neuromech.metrics` (``summarize``, ``energetics``).  Signal conventions (time, units,
strides, integrals): :mod:`neuromech.gait`.

Where the paper's equation bodies were lost in the text extraction (all of eqs. 13-21 in the
copy of Endo & Herr 2014 available to us), the docstrings say "our reconstruction" and
give the form implemented here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from neuromech.gait import as_signal, as_time, cycle_integrals
from neuromech.params import nominal

__all__ = [
    "G",
    "EnergyTransfer",
    "energy_transfer",
    "WholeBodyEnergies",
    "whole_body_energies",
    "positive_increments",
    "percent_recovery",
    "efficiencies",
    "feedback_contributions",
]

#: gravitational acceleration used as default, m/s^2: the parameter table's g
G = nominal("g")


# ----------------------------------------------------------------------------- eq. (15)


@dataclass(frozen=True)
class EnergyTransfer:
    """Eq. (15) per unit: ``normalized`` (dimensionless, mean over cycles), ``work_J``
    (J, mean over cycles) and ``per_cycle`` (dimensionless, one value per cycle)."""

    normalized: dict[str, float]
    work_J: dict[str, float]
    per_cycle: dict[str, np.ndarray] = field(default_factory=dict)


def energy_transfer(t, power_proximal_by_unit: Mapping[str, np.ndarray], body_weight: float,
                    leg_length: float, strides) -> EnergyTransfer:
    """Energy transfer across joints by biarticular units, eq. (15).

    ``E_{1->2} = W_prox / (M g L)``, with ``W_prox = ∮ P_prox dt`` the net work over a gait
    cycle done at the **proximal** joint by the biarticular unit spanning joints 1 (distal)
    and 2 (proximal), ``P_prox = tau_unit,prox * omega_prox`` (W; the unit's torque at the
    proximal joint times that joint's angular velocity, + = work done on the joint), ``M g`` =
    ``body_weight`` in **N** and ``L`` = ``leg_length`` in m.  Dimensionless.  Positive values
    mean distal -> proximal transfer (ankle -> knee for the ankle-knee posterior unit, knee ->
    hip for the knee-hip units): the paper reports such transfers (e.g. 0.13 J ankle -> knee
    and 1.9 J knee -> hip for participant 1) and normalises them by M g L as stated with
    eq. (15).  ``power_proximal_by_unit``: unit name -> P_prox(t).
    """
    t = as_time(t)
    mgl = float(body_weight) * float(leg_length)
    if mgl <= 0:
        raise ValueError("body_weight (N) and leg_length (m) must be positive")
    norm, work, per = {}, {}, {}
    for name, p in power_proximal_by_unit.items():
        w = cycle_integrals(t, as_signal(p, f"power of {name}"), strides).sum(axis=1)
        per[name] = w / mgl
        work[name] = float(w.mean())
        norm[name] = float(w.mean() / mgl)
    return EnergyTransfer(normalized=norm, work_J=work, per_cycle=per)


# ----------------------------------------------------------------------------- eqs. (16)-(18)


@dataclass(frozen=True)
class WholeBodyEnergies:
    """Whole-body mechanical energies, J (time series), see :func:`whole_body_energies`.

    ``kinetic = kinetic_com + kinetic_relative + kinetic_rotational``;
    ``total = potential + kinetic + elastic``.  ``com_pos``/``com_vel`` (N, 2) in m, m/s;
    ``com_height`` = ``com_pos[:, 1]``; ``com_speed`` = ``|com_vel|``.
    """

    potential: np.ndarray
    kinetic: np.ndarray
    elastic: np.ndarray
    total: np.ndarray
    kinetic_com: np.ndarray
    kinetic_relative: np.ndarray
    kinetic_rotational: np.ndarray
    com_pos: np.ndarray
    com_vel: np.ndarray
    com_height: np.ndarray
    com_speed: np.ndarray


def whole_body_energies(masses, seg_pos, seg_vel, seg_omega, *, radius_of_gyration=None,
                        inertia=None, spring_stiffness=None, spring_deflection=None,
                        elastic_energy=None, t=None, g: float = G) -> WholeBodyEnergies:
    """Potential, kinetic and elastic energy of the whole body, eqs. (16)-(17).

    Inputs: ``masses`` (s,) kg; segment CoM positions ``seg_pos`` and velocities ``seg_vel``
    (N, s, 2) in m and m/s (world x forward, y up; ``seg_vel=None`` differentiates
    ``seg_pos`` over ``t``); absolute angular velocities ``seg_omega`` (N, s) rad/s; and
    either ``radius_of_gyration`` r_i (s,) m about each CoM or ``inertia`` I_i (s,) kg m²
    (``I_i = m_i r_i²``).  Springs: ``spring_stiffness`` k_j (n,) N/m or N·m/rad and
    ``spring_deflection`` δ_j (N, n); ``elastic_energy`` (N,) or (N, m) J may add elements
    whose energy is not ½ k δ² (e.g. non-linear tendons).

    * eq. (17): ``r_com = Σ m_i r_i / M``, ``v_com = Σ m_i v_i / M`` (= d r_com/dt),
      ``h_com`` = vertical component of ``r_com``;
    * eq. (16): ``E_p = M g h_com``;
      ``E_k = ½ M |v_com|² + Σ ½ m_i |v_i - v_com|² + Σ ½ m_i (r_i ω_i)²``;
      ``E_el = Σ ½ k_j δ_j²``.

    By König's theorem ``E_k = Σ ½ m_i |v_i|² + Σ ½ I_i ω_i²``.  Potential energy is measured
    from h = 0 (the ground); the paper's Fig. 6 normalises energies by ``M g h_com`` in quiet
    standing, which callers can apply to the returned arrays.
    """
    m = as_signal(masses, "masses")
    pos = np.asarray(seg_pos, dtype=float)
    if pos.ndim != 3 or pos.shape[1:] != (m.size, 2):
        raise ValueError("seg_pos must have shape (N, n_segments, 2)")
    if seg_vel is None:
        if t is None:
            raise ValueError("give seg_vel or t")
        vel = np.gradient(pos, as_time(t), axis=0)
    else:
        vel = np.asarray(seg_vel, dtype=float)
    if vel.shape != pos.shape:
        raise ValueError("seg_vel must have the shape of seg_pos")
    om = np.asarray(seg_omega, dtype=float)
    if om.shape != pos.shape[:2]:
        raise ValueError("seg_omega must have shape (N, n_segments)")
    if (radius_of_gyration is None) == (inertia is None):
        raise ValueError("give exactly one of radius_of_gyration and inertia")
    inert = m * as_signal(radius_of_gyration, "radius_of_gyration") ** 2 if inertia is None \
        else as_signal(inertia, "inertia")

    M = m.sum()
    com = np.einsum("i,nij->nj", m, pos) / M
    vcom = np.einsum("i,nij->nj", m, vel) / M
    e_p = M * g * com[:, 1]
    e_com = 0.5 * M * np.sum(vcom**2, axis=1)
    vrel = vel - vcom[:, None, :]
    e_rel = 0.5 * np.einsum("i,ni->n", m, np.sum(vrel**2, axis=2))
    e_rot = 0.5 * np.einsum("i,ni->n", inert, om**2)
    e_k = e_com + e_rel + e_rot

    e_el = np.zeros(pos.shape[0])
    if spring_stiffness is not None or spring_deflection is not None:
        k = np.atleast_1d(np.asarray(spring_stiffness, dtype=float))
        d = np.asarray(spring_deflection, dtype=float).reshape(pos.shape[0], -1)
        if d.shape[1] != k.size:
            raise ValueError("spring_deflection must have shape (N, n_springs)")
        e_el = e_el + 0.5 * np.sum(k * d**2, axis=1)
    if elastic_energy is not None:
        e_el = e_el + np.asarray(elastic_energy, dtype=float).reshape(pos.shape[0], -1).sum(axis=1)

    return WholeBodyEnergies(
        potential=e_p, kinetic=e_k, elastic=e_el, total=e_p + e_k + e_el,
        kinetic_com=e_com, kinetic_relative=e_rel, kinetic_rotational=e_rot,
        com_pos=com, com_vel=vcom, com_height=com[:, 1], com_speed=np.linalg.norm(vcom, axis=1),
    )


def positive_increments(energy) -> float:
    """Sum of the positive increments ``Σ max(E[i+1] - E[i], 0)`` of an energy curve, J."""
    e = as_signal(energy, "energy")
    return float(np.clip(np.diff(e), 0.0, None).sum())


def percent_recovery(E_p, E_k, E_el=None, mode: str = "paper") -> float:
    """Percentage recovery of mechanical energy, % (Cavagna; eqs. (17)-(18), our reconstruction).

    ``REC = (W_a + W_b - W_tot) / (W_a + W_b) * 100`` with W the sum of positive increments
    (:func:`positive_increments`) of each energy curve over the given samples and ``W_tot``
    that of the sum of the curves.  Pass whole cycles (e.g. one cycle from
    :func:`normalize_cycle`, whose first and last samples are the same phase).

    * ``E_el is None``: Cavagna/Willems recovery between potential ``a = E_p`` and kinetic
      ``b = E_k`` energy;
    * ``E_el`` given, ``mode="paper"`` (eq. 18 as described in Section II-F-2): recovery
      between the potential+kinetic curve ``a = E_p + E_k`` and the elastic curve
      ``b = E_el``;
    * ``E_el`` given, ``mode="separate"``: three components,
      ``(W_p + W_k + W_el - W_tot) / (W_p + W_k + W_el)``.

    100 % when the curves are equal in shape and amplitude but opposite in sign (constant
    total energy); 0 % when they rise and fall together.
    """
    ep = as_signal(E_p, "E_p")
    ek = as_signal(E_k, "E_k")
    if E_el is None:
        curves = [ep, ek]
    else:
        eel = as_signal(E_el, "E_el")
        if mode == "paper":
            curves = [ep + ek, eel]
        elif mode == "separate":
            curves = [ep, ek, eel]
        else:
            raise ValueError("mode must be 'paper' or 'separate'")
    if any(c.shape != ep.shape for c in curves):
        raise ValueError("energy curves must have the same length")
    w_parts = sum(positive_increments(c) for c in curves)
    if w_parts == 0:
        return np.nan
    w_tot = positive_increments(np.sum(curves, axis=0))
    return 100.0 * (w_parts - w_tot) / w_parts


# ----------------------------------------------------------------------------- eqs. (19)-(21)


def efficiencies(metabolic_energy: float, *, joint_work_pos: float | None = None,
                 joint_work_neg: float | None = None, ce_work_pos: float | None = None,
                 com_work_pos: float | None = None,
                 com_work_neg: float | None = None) -> dict[str, float]:
    """Mechanical efficiencies of walking, eqs. (19)-(21) (our reconstruction), dimensionless.

    All works in J over the same interval as ``metabolic_energy`` E_met (J; the paper uses
    "the same metabolic cost as Umberger et al."); negative works may be given with either
    sign (their magnitude is used).  Keys are returned only when their inputs are given:

    * ``"eta19"`` = ``W+_COM / E_met`` and ``"eta19_pos_neg"`` = ``(W+_COM + |W-_COM|) / E_met``:
      eq. (19), Donelan et al.'s definition from the work done by the ground reaction forces
      on the centre of mass (the paper's text says (19) uses GRF work on the COM and "does not
      include positive and negative joint work"; whether it adds |W-| was lost, so both
      readings are given);
    * ``"eta_joint_pos"`` = ``W+_joint / E_met``: positive joint work only;
    * ``"eta20"`` = ``(W+_joint + |W-_joint|) / E_met``: eq. (20), Umberger et al.'s
      definition with the total positive and negative work summed over all joints;
    * ``"eta21"`` = ``W+_CE / E_met``: eq. (21), Neptune et al.'s definition with the positive
      work of all contractile elements.

    Joint works per cycle can be computed with :func:`neuromech.gait.cycle_work`; the CE work of
    a simulated run is :func:`neuromech.metrics.energetics`' ``FibPos_J``.
    """
    e = float(metabolic_energy)
    if e <= 0:
        raise ValueError("metabolic_energy must be positive")
    out: dict[str, float] = {}
    if com_work_pos is not None:
        out["eta19"] = float(com_work_pos) / e
        if com_work_neg is not None:
            out["eta19_pos_neg"] = (float(com_work_pos) + abs(float(com_work_neg))) / e
    if joint_work_pos is not None:
        out["eta_joint_pos"] = float(joint_work_pos) / e
        if joint_work_neg is not None:
            out["eta20"] = (float(joint_work_pos) + abs(float(joint_work_neg))) / e
    if ce_work_pos is not None:
        out["eta21"] = float(ce_work_pos) / e
    return out


# ----------------------------------------------------------------------------- Section III-D


def feedback_contributions(force_term, velocity_term, length_term, t=None,
                           stance=None) -> dict[str, float]:
    """Relative contribution of the soleus feedback terms to its stimulation (Section III-D).

    Inputs are the three feedback terms of the soleus stimulation (eq. 5), each already
    normalised as in the paper (force by F_max, velocity by v_max, length by l_opt, times its
    gain), as time series.  ``stance``: boolean mask (N,) selecting the stance samples
    (default: all samples); ``t`` gives the sample weights ``dt`` (default: uniform).

    Returns ``"force"``, ``"velocity"``, ``"length"``: fraction of the integrated absolute
    stimulation, ``∫_stance |s_i| dt / Σ_j ∫_stance |s_j| dt`` (our measure; they sum to 1),
    and ``"peak_force"``, ``"peak_velocity"``, ``"peak_length"``: the largest absolute value
    in stance (the paper quotes peak values, e.g. 0.65 for the force term).
    """
    terms = {"force": as_signal(force_term, "force_term"),
             "velocity": as_signal(velocity_term, "velocity_term"),
             "length": as_signal(length_term, "length_term")}
    n = terms["force"].size
    if any(v.size != n for v in terms.values()):
        raise ValueError("feedback terms must have the same length")
    w = np.ones(n) if t is None else np.gradient(as_time(t))
    if w.size != n:
        raise ValueError("t must have the length of the feedback terms")
    mask = np.ones(n, dtype=bool) if stance is None else np.asarray(stance, dtype=bool)
    if mask.shape != (n,):
        raise ValueError("stance must be a boolean mask of the terms' length")
    integ = {k: float(np.sum(np.abs(v[mask]) * w[mask])) for k, v in terms.items()}
    total = sum(integ.values())
    out = {k: (v / total if total > 0 else np.nan) for k, v in integ.items()}
    for k, v in terms.items():
        out[f"peak_{k}"] = float(np.max(np.abs(v[mask]))) if mask.any() else np.nan
    return out
