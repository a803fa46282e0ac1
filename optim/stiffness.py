"""Table IV: re-optimised tendon stiffness of the clutch-spring units (Endo & Herr 2014, §IV-B).

Endo & Herr test their isometric hypothesis by re-optimising, for each of the six clutch
units (AD, AKP, KE, KF, KHP, KHA), the series-tendon stiffness so as to minimise the muscle's
metabolic energy over the mean gait cycle, with the unit still producing the forces and
length changes of the walking simulation.  This module solves that problem for one unit by
direct collocation with exact derivatives (CasADi ``nlpsol`` with the Ipopt shipped in casadi).

Problem (one unit, one leg, one mean gait cycle of duration ``T``, periodic)
---------------------------------------------------------------------------
Data on the cycle grid ``t_i = i h`` (``h = T/N``, ``i = 0..N-1``, node ``N`` is node 0):
MTU length change ``dl_i`` (:func:`neuromech.mtu.length_change`) and force ``F_i >= 0``.

Decision variables

* ``k`` tendon stiffness (as ``kappa = k / k_given``, bounded ``[KAPPA_MIN, KAPPA_MAX]``);
* ``c`` the tendon **rest-length offset** (see below), free;
* fibre length ``l_i`` at every node (``[L_NORM_MIN, L_NORM_MAX] l_opt`` of
  :mod:`neuromech.muscle`);
* activation ``a_j`` in [0, 1] at every collocation point (the midpoint of interval
  ``j = (t_{j-1}, t_j)``).

Collocation: the implicit midpoint rule (Gauss-Legendre with one point, second order): on
interval ``j`` the fibre length is linear, so its velocity is ``v_j = (l_j - l_{j-1}) / h`` and
at the midpoint ``l = (l_{j-1} + l_j)/2``, ``F = (F_{j-1} + F_j)/2``.  A velocity held per
interval has no spurious modes; the trapezoidal rule with velocity nodes would have, on a
periodic grid, a free odd-even velocity mode that the optimiser can exploit (it is cheaper to
lengthen than to shorten, see "Finding" below).

Constraints

* tendon (at every node where the unit carries force): ``k (dl_i + c - l_i) = F_i``, i.e. a
  linear tendon whose stretch is the MTU length change minus the fibre length plus the offset;
  at nodes where ``F_i = 0`` the tendon is slack, ``k (dl_i + c - l_i) <= 0`` (tension only, as
  :func:`neuromech.muscle.tendon_force`), and the fibre, unactivated, moves freely (but see
  engagement and release below);
* contractile element (at every loaded collocation point): ``a_j F_max f_L(l) f_V(v_j) = F``
  with :func:`neuromech.muscle.force_length` and :func:`neuromech.muscle.force_velocity`
  (F_max, l_opt of the unit, ``clutch_v_max``, from :mod:`neuromech.params`); on unloaded
  intervals ``a_j = 0``;
* fibre speed ``-v_max l_opt <= v_j <= U_MAX v_max l_opt`` (shortening: the Hill curve's domain,
  f_V = 0 at ``-v_max``; lengthening: a loose bound, :data:`U_MAX` = 5, where Aubert's branch
  is on its plateau);
* periodic fibre length (built in: node ``N`` is node 0).

Objective: the metabolic energy over the cycle, Krishnaswamy et al. 2011 (the paper's
eq. 13, :func:`neuromech.metabolics.krishnaswamy_power`):
``E = sum_j h a_j F_max v_max l_opt phi(-v_j / (v_max l_opt))``, divided (for scaling) by the
isometric clutch's energy

    E_iso = sum_i h (F_i / F_max) F_max v_max l_opt phi(0) = 0.07 v_max l_opt integral(F dt),

which is what the walker integrates for a clutch unit (activation F/F_max at zero fibre
velocity and l_opt; :func:`neuromech.walker.unit_metabolics`).  ``E / E_iso`` is the
ratio of the unit's COT contribution (both share the denominator m g d).

Engagement and release happen between samples.  At the slack sample next to a loaded one the
tendon is taken to be exactly at rest length (stretch 0, force 0), so the fibre velocity of the
interval in which the unit engages or releases follows from the data; left free (only slack,
stretch <= 0), the fibre could lengthen there at the cheapest speed while carrying the
interval's mean force, an artefact of the sampling.

The tendon rest length
~~~~~~~~~~~~~~~~~~~~~~
The walker knows each clutch unit only by its length *change* ``dl`` (the clutch locks at
whatever length the unit has at engagement), so the absolute MTU length and the tendon slack
length are not defined.  Only their difference enters the tendon stretch, so it enters as one
free offset ``c = l_mtu - dl - l_slack`` (m), common to the whole cycle (one tendon).  The
optimiser thereby also chooses where on the force-length curve the fibre works (the isometric
clutch works at ``l_opt``).

Smoothing (where Ipopt needs it)
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~
Both curves switch branch at zero fibre velocity, exactly where an isometric fibre sits:
``f_V`` has a kink there (slope 6 on Geyer's Hill branch, 19.4 on the Aubert branch) and
Krishnaswamy's ``phi`` a jump in its second derivative.  Each is written as the sum of its two
branches, ``f(v) = f(min(v, 0)) + f(max(v, 0)) - f(0)`` (exact, as both branches meet at
``f(0)``), and ``min``/``max`` are replaced by the smooth ``(v -+ sqrt(v^2 + eps^2))/2``
(``eps`` = :data:`SMOOTH_EPS` in units of ``v_max l_opt``).  The smooth arguments stay strictly
on their side of 0, so the library functions are called unchanged and each evaluates one
branch only.  The error is largest at ``v = 0``: ``f_V`` is raised by ``(19.4 - 6) eps / 2``
(6.7e-4 relative for eps = 1e-4) and ``phi`` by ``0.005 eps``; it decays like ``eps^2/|v|``
away from 0.  Every solve re-evaluates its solution with the exact curves
(activation recomputed so the exact CE reproduces the force) and reports that energy
beside the smoothed one (:attr:`UnitResult.smoothing_change`; the tests check < 1 %).

Finding: the isometric fibre is not the optimum of this problem
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~
Eliminating the activation, the cost per unit force is ``g(u) = phi(-u) / f_V(u)``
(``u = v / (v_max l_opt)``), with one-sided slopes at 0 of ``-1.28 - 0.07*6 = -1.70``
(shortening) and ``-1.27 - 0.07*19.4 = -2.63`` (lengthening).  For a force that a spring of
stiffness ``k0`` reproduces isometrically, another ``k`` puts the fibre at
``l = const + (1/k0 - 1/k) F``: it lengthens while the force rises and shortens while it falls
(or the reverse) by equal amounts, and the energy changes to first order by
``-(2.63 - 1.70) |1/k0 - 1/k| F_peak^2 / 2`` per force bump, a decrease on either side: the
isometric point is a ridge of the cost, with a local minimum on each side (hence the starts
on both sides, :data:`STARTS`; for a force bump symmetric in time the two minima cost nearly
the same, so the reported side is not meaningful there -- every start is listed in
:attr:`UnitResult.starts`).  So even for such data the re-optimised stiffness differs from
``k0`` and the energy is lower (by 1-2 % for the smooth bumps of the tests, which check the
slope).  This agrees in direction with the paper's Table IV (stiffness ratios 1.05-1.18, COT
ratios 0.58-0.99).  With the stiffness held at ``k0`` (``fix_k=True``) the isometric fibre at
``l_opt`` is the exact optimum, which the tests use as the closed-form case.  For data no
spring reproduces (a loop in the force-length plane, as means over unsteady strides have) the
isometric energy is not attainable, and the optimum can cost more than the walker's isometric
estimate (when the unit does net positive work, the fibre must shorten under load).

Forces at the walker's cap (a clutch holds at most F_max and slips beyond it) can be infeasible:
after a slip the fibre is held off l_opt, where a CE at full activation holds less than F_max
(a synthetic slipped bump is so reported in the tests).

The mean cycle's ``E_iso`` equals the walker's accumulated clutch energy per stride for steady
strides; over unsteady strides the two differ by the covariance of stride time and force
(``meta["energy_walker_J"]`` from :func:`cycles_from_simulation` gives the walker's value).

A failed solve (Ipopt's status other than ``Solve_Succeeded`` / ``Solved_To_Acceptable_Level``,
or a returned point that violates the constraints) is returned with that status and ``None``
for every number derived from the solution.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from neuromech import metabolics, muscle
from neuromech.metrics import EVENT_LOAD_BW, MIN_SWING
from neuromech.params import nominal

#: The six clutch-spring units, in the order of :data:`neuromech.mtu.CLUTCH`.
CLUTCH_UNITS: tuple[str, ...] = ("AD", "AKP", "KE", "KF", "KHP", "KHA")
#: Smoothing width of the branch switch of f_V and phi at zero velocity [v_max l_opt].
SMOOTH_EPS = 1e-4
#: Bounds on the stiffness ratio k / k_given (the NSGA-II bounds are 0.1-5 x nominal).
KAPPA_MIN, KAPPA_MAX = 0.05, 20.0
#: Upper bound on the lengthening velocity [v_max l_opt] (shortening is bounded by -1).
U_MAX = 5.0
#: Stiffness ratios k/k_given from which Ipopt is started (the best solution is kept).
STARTS = (1.0, 0.9, 1.1)
#: Ipopt iteration limit per start: solved units need 10-60; an infeasible one otherwise wanders
#: for thousands (seconds) before Ipopt gives up.
MAX_ITER = 300
#: Ipopt statuses counted as solved.
SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: Largest scaled constraint violation accepted in a returned solution (forces in F_max,
#: lengths in l_opt, velocities in v_max l_opt).
FEAS_TOL = 1e-6
#: Forces below this fraction of F_max count as zero (the unit is slack there): an activation
#: of ~1e-30 on an equality with a bound at 0 left Ipopt's multipliers unconverged.
FORCE_EPS = 1e-6
#: Tolerances of the periodicity check on the inputs: |x[-1] - x[0]| <= ATOL + RTOL * range.
PERIODIC_RTOL, PERIODIC_ATOL = 1e-3, 1e-12


# ----------------------------------------------------------------------------- data


@dataclass(frozen=True)
class UnitCycle:
    """One clutch unit over one mean gait cycle (arrays sampled at 0..100 %, both ends).

    ``length_change`` [m] and ``force`` [N] hold ``n >= 4`` samples equally spaced in time
    over ``duration`` [s], the last being the first again (periodic, as
    :func:`neuromech.gait.cycle_mean_sd` returns them).  ``k_given`` [N/m] is the unit's
    stiffness in the simulation (the NSGA-II value), ``f_max`` [N], ``l_opt`` [m] and
    ``v_max`` [l_opt/s] its fibre's Hill parameters.
    """

    name: str
    length_change: np.ndarray
    force: np.ndarray
    duration: float
    k_given: float
    f_max: float
    l_opt: float
    v_max: float
    meta: dict = field(default_factory=dict, compare=False)


@dataclass
class UnitResult:
    """Outcome of one re-optimisation.  On failure (``success`` False) every number derived
    from the solution is ``None``; ``status``, ``iterations`` and the times are still given."""

    unit: str
    success: bool
    status: str
    iterations: int | None  #: Ipopt iterations, summed over the starts
    solve_time_s: float | None  #: wall time of the Ipopt calls (all starts)
    build_time_s: float  #: building the NLP (0 when the cached solver was reused)
    k_given: float
    energy_iso_J: float  #: isometric clutch energy over the cycle (input-derived, as the walker)
    k_opt: float | None = None  #: re-optimised stiffness [N/m]
    stiffness_ratio: float | None = None  #: k_opt / k_given
    energy_opt_J: float | None = None  #: re-optimised energy over the cycle (smoothed curves)
    energy_exact_J: float | None = None  #: the same solution evaluated with the exact curves
    cot_ratio: float | None = None  #: energy_opt / energy_iso (= ratio of COT contributions)
    smoothing_change: float | None = None  #: energy_exact / energy_opt - 1
    offset_m: float | None = None  #: rest-length offset c [m]
    max_speed_norm: float | None = None  #: max |v| / (v_max l_opt) over loaded intervals
    fibre_length: np.ndarray | None = field(default=None, repr=False)  #: l_ce at the nodes [m]
    fibre_velocity: np.ndarray | None = field(default=None, repr=False)  #: per interval [m/s]
    activation: np.ndarray | None = field(default=None, repr=False)  #: per interval [0..1]
    #: every Ipopt start: kappa0, status, success, iterations, solve_time_s, stiffness_ratio, cot_ratio
    starts: list = field(default_factory=list, repr=False)

    def row(self) -> dict:
        """Scalar fields as a dict (no arrays), e.g. for a CSV or Markdown table."""
        d = asdict(self)
        for k in ("fibre_length", "fibre_velocity", "activation", "starts"):
            d.pop(k)
        return d


def _field_array(name: str, x) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return a


def _positive(name: str, x) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {x!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name}: must be a finite number > 0, got {v}")
    return v


def _check_periodic(name: str, a: np.ndarray) -> None:
    span = float(a.max() - a.min())
    gap = abs(a[-1] - a[0])
    if gap > PERIODIC_ATOL + PERIODIC_RTOL * span:
        raise ValueError(f"{name}: not periodic (last - first = {a[-1] - a[0]:.6g}, range {span:.6g}); "
                         "give 0..100 % of the cycle with the last sample equal to the first")


def validate_cycle(cycle: UnitCycle) -> UnitCycle:
    """Check a :class:`UnitCycle`; raises ``ValueError`` naming the offending field."""
    dl = _field_array("length_change", cycle.length_change)
    f = _field_array("force", cycle.force)
    if dl.size != f.size:
        raise ValueError(f"length_change and force: lengths differ ({dl.size} vs {f.size})")
    if f.size < 4:
        raise ValueError(f"force: need at least 4 samples over the cycle, got {f.size}")
    if np.any(f < 0):
        raise ValueError(f"force: negative values (min {f.min():.6g} N); a clutch unit pulls only")
    _check_periodic("length_change", dl)
    _check_periodic("force", f)
    vals = {n: _positive(n, getattr(cycle, n)) for n in ("duration", "k_given", "f_max", "l_opt", "v_max")}
    return UnitCycle(cycle.name, dl, f, meta=dict(cycle.meta), **vals)


def unit_cycle_from_params(unit: str, length_change, force, duration: float, P: Mapping[str, float],
                           **meta) -> UnitCycle:
    """A :class:`UnitCycle` with the unit's ``<unit>_k``, ``<unit>_f_max``, ``<unit>_l_opt``
    and ``clutch_v_max`` taken from ``P`` (parameter name -> value, :mod:`neuromech.params`)."""
    if unit not in CLUTCH_UNITS:
        raise ValueError(f"unit: {unit!r} is not a clutch unit {CLUTCH_UNITS}")
    return UnitCycle(unit, np.asarray(length_change, float), np.asarray(force, float), float(duration),
                     float(P[f"{unit}_k"]), float(P[f"{unit}_f_max"]), float(P[f"{unit}_l_opt"]),
                     float(P["clutch_v_max"]), meta=dict(meta))


# ----------------------------------------------------------------------------- curves


def _smax0(x, eps):
    """Smooth max(x, 0), strictly > 0."""
    return 0.5 * (x + ca.sqrt(x * x + eps * eps))


def _smin0(x, eps):
    """Smooth min(x, 0), strictly < 0."""
    return 0.5 * (x - ca.sqrt(x * x + eps * eps))


def fv_smooth(u, eps: float = SMOOTH_EPS):
    """Smoothed :func:`neuromech.muscle.force_velocity` of ``u = v/(v_max l_opt)`` (see module doc)."""
    return muscle.force_velocity(_smin0(u, eps)) + muscle.force_velocity(_smax0(u, eps)) - 1.0


def power_smooth(a, u, eps: float = SMOOTH_EPS):
    """Smoothed :func:`neuromech.metabolics.krishnaswamy_power` in units of F_max v_max l_opt."""
    phi0 = metabolics.krishnaswamy_phi(0.0)
    return (metabolics.krishnaswamy_power(a, 1.0, 1.0, _smin0(u, eps))
            + metabolics.krishnaswamy_power(a, 1.0, 1.0, _smax0(u, eps)) - a * phi0)


@lru_cache(maxsize=4)
def _exact_curves() -> ca.Function:
    """(l_norm, u) -> (f_L, f_V, phi(-u)) with the library's exact (branching) curves, vectorisable."""
    l, u = ca.SX.sym("l"), ca.SX.sym("u")
    return ca.Function("exact_curves", [l, u], [muscle.force_length(l), muscle.force_velocity(u),
                                                 metabolics.krishnaswamy_phi(-u)])


# ----------------------------------------------------------------------------- NLP


@dataclass(frozen=True)
class _Built:
    solver: ca.Function
    n: int
    build_time: float


@lru_cache(maxsize=16)
def _build(n: int, eps: float, verbose: bool, max_iter: int, tol: float) -> _Built:
    """Ipopt solver for ``n`` intervals; data enter as parameters, so one solver serves all
    units with that grid (the loaded/slack pattern is set through the bounds)."""
    t0 = time.perf_counter()
    kappa, c = ca.SX.sym("kappa"), ca.SX.sym("c")
    lam = ca.SX.sym("l", n)  # fibre length / l_opt at nodes
    a = ca.SX.sym("a", n)  # activation at interval midpoints (interval j: node j-1 -> j)
    dl = ca.SX.sym("dl", n)  # MTU length change / l_opt
    f = ca.SX.sym("f", n)  # force / F_max
    hv = ca.SX.sym("hv")  # h * v_max (v_max in l_opt/s), so that u = (lam - lam_prev) / hv
    kref = ca.SX.sym("kref")  # k_given l_opt / F_max
    lam_prev = ca.vertcat(lam[n - 1], lam[: n - 1])
    f_prev = ca.vertcat(f[n - 1], f[: n - 1])
    u = (lam - lam_prev) / hv  # v / (v_max l_opt) per interval
    lmid, fmid = 0.5 * (lam + lam_prev), 0.5 * (f + f_prev)
    g_tendon = kappa * kref * (dl + c - lam) - f
    g_ce = a * muscle.force_length(lmid) * fv_smooth(u, eps) - fmid
    e_iso = metabolics.krishnaswamy_phi(0.0) * ca.sum1(fmid)
    obj = ca.sum1(power_smooth(a, u, eps)) / e_iso
    x = ca.vertcat(kappa, c, lam, a)
    p = ca.vertcat(dl, f, hv, kref)
    g = ca.vertcat(g_tendon, g_ce, u)
    opts = {"ipopt.print_level": 5 if verbose else 0, "print_time": bool(verbose),
            "ipopt.sb": "yes", "ipopt.max_iter": max_iter, "ipopt.tol": tol,
            "ipopt.mu_strategy": "adaptive"}
    solver = ca.nlpsol("stiffness_reopt", "ipopt", {"x": x, "p": p, "f": obj, "g": g}, opts)
    return _Built(solver, n, time.perf_counter() - t0)


def isometric_energy(cycle: UnitCycle) -> float:
    """Energy [J] over the cycle of the isometric clutch as the walker computes it:
    activation F/F_max at l_opt and zero fibre velocity, Krishnaswamy's phi(0) = 0.07."""
    f = np.asarray(cycle.force, float)[:-1]
    h = cycle.duration / f.size
    return float(metabolics.krishnaswamy_phi(0.0) * cycle.v_max * cycle.l_opt * h * f.sum())


def reoptimise_unit(cycle: UnitCycle, *, fix_k: bool = False, starts: Sequence[float] = STARTS,
                    eps: float = SMOOTH_EPS, verbose: bool = False, max_iter: int = MAX_ITER,
                    tol: float = 1e-9) -> UnitResult:
    """Re-optimise the tendon stiffness of one clutch unit (see the module docstring).

    Ipopt is started from each stiffness ratio in ``starts`` (default :data:`STARTS`: the
    given stiffness and one on each side of it, as the cost has a ridge at the isometric
    stiffness with a local minimum on either side) and the lowest solved energy is kept; every
    start is listed in :attr:`UnitResult.starts`, and ``iterations`` and ``solve_time_s`` are
    summed over them.  ``fix_k`` holds the stiffness at ``k_given`` (one start; only offset,
    fibre and activation are free).  ``verbose`` prints Ipopt's log (quiet by default).

    Invalid inputs raise ``ValueError`` naming the field; if no start solves, the result has
    ``success`` False, the status of the first start and ``None`` numbers.
    """
    cy = validate_cycle(cycle)
    n = cy.force.size - 1
    h = cy.duration / n
    dl = cy.length_change[:-1] / cy.l_opt
    f = cy.force[:-1] / cy.f_max
    f = np.where(f < FORCE_EPS, 0.0, f)
    e_iso = isometric_energy(cy)
    base = dict(unit=cy.name, k_given=cy.k_given, energy_iso_J=e_iso)
    if not np.any(f > 0):
        return UnitResult(success=False, status="No_Load (force is zero over the cycle)", iterations=0,
                          solve_time_s=0.0, build_time_s=0.0, **base)
    kappas = (1.0,) if fix_k else tuple(float(k) for k in starts)
    if not kappas or any(not (KAPPA_MIN <= k <= KAPPA_MAX) for k in kappas):
        raise ValueError(f"starts: need stiffness ratios in [{KAPPA_MIN}, {KAPPA_MAX}], got {starts!r}")
    cached = _build.cache_info().currsize
    built = _build(n, float(eps), bool(verbose), int(max_iter), float(tol))
    build_time = built.build_time if _build.cache_info().currsize > cached else 0.0
    kref = cy.k_given * cy.l_opt / cy.f_max
    hv = h * cy.v_max
    loaded = f > 0
    f_prev = np.roll(f, 1)
    fmid = 0.5 * (f + f_prev)
    loaded_int = fmid > 0

    inf = np.inf
    k_lo, k_hi = (1.0, 1.0) if fix_k else (KAPPA_MIN, KAPPA_MAX)
    lbx = np.concatenate([[k_lo, -inf], np.full(n, muscle.L_NORM_MIN), np.zeros(n)])
    ubx = np.concatenate([[k_hi, inf], np.full(n, muscle.L_NORM_MAX), np.where(loaded_int, 1.0, 0.0)])
    # the tendon is at rest length (stretch 0) at the slack samples next to a loaded one
    taut = loaded | np.roll(loaded, 1) | np.roll(loaded, -1)
    lbg = np.concatenate([np.where(taut, 0.0, -inf), np.where(loaded_int, 0.0, -inf), np.full(n, -1.0)])
    ubg = np.concatenate([np.zeros(n), np.where(loaded_int, 0.0, inf), np.full(n, U_MAX)])
    pval = np.concatenate([dl, f, [hv, kref]])
    curves = _exact_curves().map(n)

    def initial_guess(kappa0: float) -> np.ndarray:
        # spring kappa0 * k_given, offset putting the force-weighted fibre length at l_opt
        ks = kappa0 * kref
        c0 = float(np.sum(f * (f / ks - dl)) / np.sum(f)) + 1.0
        lam0 = np.clip(dl + c0 - f / ks, muscle.L_NORM_MIN, muscle.L_NORM_MAX)
        u0 = (lam0 - np.roll(lam0, 1)) / hv
        fl0, fv0, _ = (np.asarray(v).ravel() for v in curves(0.5 * (lam0 + np.roll(lam0, 1)), u0))
        a0 = np.where(loaded_int, np.clip(fmid / np.maximum(fl0 * np.maximum(fv0, 1e-3), 1e-3), 0, 1), 0)
        return np.concatenate([[kappa0, c0], lam0, a0])

    runs = []
    for kappa0 in kappas:
        t0 = time.perf_counter()
        sol = built.solver(x0=initial_guess(kappa0), p=pval, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        dt = time.perf_counter() - t0
        stats = built.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        x = np.asarray(sol["x"]).ravel()
        g = np.asarray(sol["g"]).ravel()
        viol = float(np.max(np.concatenate([np.maximum(lbg - g, 0), np.maximum(g - ubg, 0),
                                            np.maximum(lbx - x, 0), np.maximum(x - ubx, 0)])))
        ok = bool(status in SOLVED and np.all(np.isfinite(x)) and viol <= FEAS_TOL)
        if status in SOLVED and not ok:
            status = f"{status} (rejected: constraint violation {viol:.2g})"
        runs.append(dict(kappa0=kappa0, status=status, success=ok, iterations=int(stats.get("iter_count", -1)),
                         solve_time_s=dt, stiffness_ratio=float(x[0]) if ok else None,
                         cot_ratio=float(sol["f"]) if ok else None, _x=x))
    good = [r for r in runs if r["success"]]
    best = min(good, key=lambda r: r["cot_ratio"]) if good else runs[0]
    res = UnitResult(success=bool(good), status=best["status"], iterations=sum(r["iterations"] for r in runs),
                     solve_time_s=sum(r["solve_time_s"] for r in runs), build_time_s=build_time,
                     starts=[{k: v for k, v in r.items() if k != "_x"} for r in runs], **base)
    if not good:
        return res
    x = best["_x"]
    kappa, c = x[0], x[1]
    lam, a = x[2:2 + n], x[2 + n:]
    u = (lam - np.roll(lam, 1)) / hv
    lmid = 0.5 * (lam + np.roll(lam, 1))
    scale = cy.f_max * cy.v_max * cy.l_opt * h  # J per unit of (a * phi) per interval
    e_opt = best["cot_ratio"] * e_iso
    fl, fv, phi = (np.asarray(v).ravel() for v in curves(lmid, u))
    a_exact = np.where(loaded_int, fmid / np.maximum(fl * fv, 1e-300), 0.0)
    e_exact = float(scale * np.sum(a_exact * phi))
    res.k_opt = float(kappa * cy.k_given)
    res.stiffness_ratio = float(kappa)
    res.energy_opt_J = e_opt
    res.energy_exact_J = e_exact
    res.cot_ratio = e_opt / e_iso
    res.smoothing_change = e_exact / e_opt - 1.0
    res.offset_m = float(c * cy.l_opt)
    res.max_speed_norm = float(np.max(np.abs(u[loaded_int])))
    res.fibre_length = lam * cy.l_opt
    res.fibre_velocity = u * cy.v_max * cy.l_opt
    res.activation = a
    return res


# ----------------------------------------------------------------------------- table


def stiffness_table(cycles: Mapping[str, UnitCycle] | Sequence[UnitCycle], *, cot_total: float | None = None,
                    body_mass: float | None = None, distance: float | None = None, legs: int = 2,
                    **solve_kw) -> dict:
    """Table IV for one participant: one :class:`UnitResult` per clutch unit.

    ``cycles``: the units' :class:`UnitCycle` (e.g. from :func:`cycles_from_simulation`).
    If ``cot_total`` (the simulation's net COT, J/(N m)), ``body_mass`` [kg] and ``distance``
    (travelled per cycle, m) are given, the total COT is re-estimated by replacing each unit's
    isometric energy with its re-optimised one, on ``legs`` legs:
    ``COT' = COT + legs * sum(E_opt - E_iso) / (m g d)``; it is ``None`` if any unit failed.

    Returns ``{"rows": [UnitResult, ...], "cot_total": ..., "cot_reestimated": ...}``.
    """
    items = list(cycles.values()) if isinstance(cycles, Mapping) else list(cycles)
    rows = [reoptimise_unit(c, **solve_kw) for c in items]
    cot_new = None
    if cot_total is not None and body_mass is not None and distance is not None:
        if all(r.success for r in rows):
            d_e = sum(r.energy_opt_J - r.energy_iso_J for r in rows)
            cot_new = float(cot_total + legs * d_e / (body_mass * nominal("g") * distance))
    return {"rows": rows, "cot_total": cot_total, "cot_reestimated": cot_new}


def markdown(rows: Sequence[UnitResult]) -> str:
    """The rows as a Markdown table (failed solves show their status and no numbers)."""

    def fmt(v, spec):
        return "-" if v is None else format(v, spec)

    out = ["| unit | k ratio | COT ratio | k_opt [N/m] | E_iso [J] | E_opt [J] | smoothing | iter | status "
           "| time [s] |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r.unit} | {fmt(r.stiffness_ratio, '.3f')} | {fmt(r.cot_ratio, '.3f')} | "
                   f"{fmt(r.k_opt, '.0f')} | {fmt(r.energy_iso_J, '.3f')} | {fmt(r.energy_opt_J, '.3f')} | "
                   f"{fmt(r.smoothing_change, '.1e')} | {fmt(r.iterations, 'd')} | {r.status} | "
                   f"{fmt(r.solve_time_s, '.3f')} |")
    return "\n".join(out)


# ----------------------------------------------------------------------------- extraction


# Gait events as in the reports: a foot is loaded above EVENT_LOAD_BW of body weight, and an
# unloading shorter than MIN_SWING s is a bounce (neuromech.metrics, imported above)


def _body(P: Mapping[str, float]) -> tuple[float, float]:
    from eom.params import total_mass

    return float(total_mass(P)), float(P["g"])


def cycles_from_simulation(res, *, leg: str = "r", n: int = 101, threshold: float | None = None,
                           min_swing: float = MIN_SWING, units: Sequence[str] = CLUTCH_UNITS) -> dict[str, UnitCycle]:
    """Mean-cycle data of the clutch units of one leg from a :class:`neuromech.runner.SimResult`.

    Strides are cut at the leg's heel strikes (:func:`neuromech.gait.detect_events` on
    ``grf_heel_y_<leg>``/``grf_ball_y_<leg>``; ``threshold`` N, default :data:`EVENT_LOAD_BW`
    body weights; unloadings shorter than ``min_swing`` s merged), on the record up to its
    first non-finite sample; every complete stride is used, however few (one is enough).  The
    unit length change is :func:`neuromech.mtu.length_change` of the recorded joint angles,
    the force the recorded ``force_<unit>_<leg>``; both are averaged over strides on ``n``
    points (:func:`neuromech.gait.cycle_mean_sd`), the duration is the mean stride time.

    An unsteady walk does not close its mean cycle exactly: the length change's end mismatch
    is removed by subtracting a linear ramp, the force's by giving both ends their mean (a
    ramp would lift the zero force of the slack phase); both mismatches are recorded in
    ``meta["end_mismatch"]``.  Forces below :data:`FORCE_EPS` F_max are set to 0.  ``meta`` also
    holds ``strides``, ``stride_span`` (first and last heel strike, s), ``distance`` (hip travel
    per stride, m), ``body_mass`` (kg), ``g`` and, when the record has the walker's accumulator
    ``E_met_kr_<unit>_<leg>``, ``energy_walker_J``, the unit's isometric energy per stride as
    the walker integrated it.
    Raises ``ValueError`` if there is no complete stride.
    """
    from neuromech import mtu
    from neuromech.gait import cycle_mean_sd, detect_events
    from neuromech.params import PARAM_NAMES

    if leg not in ("r", "l"):
        raise ValueError(f"leg: must be 'r' or 'l', got {leg!r}")
    by_name = {u.name: u for u in mtu.CLUTCH}
    for name in units:
        if name not in by_name:
            raise ValueError(f"units: {name!r} is not a clutch unit {CLUTCH_UNITS}")
    P = dict(zip(PARAM_NAMES, np.asarray(res.p, float)))
    mass, g = _body(P)
    t = np.asarray(res.t, float)
    sig = {"heel": res.y(f"grf_heel_y_{leg}"), "ball": res.y(f"grf_ball_y_{leg}"),
           "hip": res.x(f"hip_{leg}"), "knee": res.x(f"knee_{leg}"), "ankle": res.x(f"ankle_{leg}")}
    sig.update({name: res.y(f"force_{name}_{leg}") for name in units})
    bad = ~np.all(np.isfinite(np.column_stack([np.asarray(v, float) for v in sig.values()])), axis=1)
    m = int(np.argmax(bad)) if bad.any() else t.size
    t = t[:m]
    sig = {k: np.asarray(v, float)[:m] for k, v in sig.items()}
    thr = EVENT_LOAD_BW * mass * g if threshold is None else float(threshold)
    hs = np.asarray(detect_events(t, sig["heel"], sig["ball"], thr, min_swing).heel_strike, float) \
        if t.size >= 2 else np.empty(0)
    if hs.size < 2:
        raise ValueError(f"simulation: fewer than two heel strikes of leg {leg!r} "
                         f"({hs.size} in {t[-1] if t.size else 0.0:.2f} s), so no complete stride")
    strides = int(hs.size - 1)
    duration = float((hs[-1] - hs[0]) / strides)
    try:
        x_hip = np.asarray(res.x("x"), float)[:m]
        distance = float((np.interp(hs[-1], t, x_hip) - np.interp(hs[0], t, x_hip)) / strides)
    except (ValueError, KeyError):
        distance = None
    angles = (sig["hip"], sig["knee"], sig["ankle"])
    ramp = np.linspace(0.0, 1.0, n)
    out = {}
    for name in units:
        dl_m = cycle_mean_sd(t, np.asarray(mtu.length_change(by_name[name], angles, P), float), hs, n).mean
        f_m = cycle_mean_sd(t, sig[name], hs, n).mean
        mism = {"length_change": float(dl_m[-1] - dl_m[0]), "force": float(f_m[-1] - f_m[0])}
        dl_m = dl_m - ramp * mism["length_change"]
        f_m[0] = f_m[-1] = 0.5 * (f_m[0] + f_m[-1])
        f_m[f_m < FORCE_EPS * P[f"{name}_f_max"]] = 0.0
        meta = dict(leg=leg, strides=strides, stride_span=(float(hs[0]), float(hs[-1])), end_mismatch=mism,
                    distance=distance, body_mass=mass, g=g)
        try:
            acc = np.asarray(res.x(f"E_met_kr_{name}_{leg}"), float)[:m]
            meta["energy_walker_J"] = float((np.interp(hs[-1], t, acc) - np.interp(hs[0], t, acc)) / strides)
        except (ValueError, KeyError):
            pass
        out[name] = unit_cycle_from_params(name, dl_m, f_m, duration, P, **meta)
    return out


def walker_cot(res, cycles: Mapping[str, UnitCycle]) -> float | None:
    """Net COT (J/(N m); Krishnaswamy, every unit of both legs, no basal rate) of the walker
    over the strides :func:`cycles_from_simulation` used, from the record's ``E_met_kr_*``
    accumulators; ``None`` if they or the distance are missing."""
    meta = next(iter(cycles.values())).meta
    names = [k for k in getattr(res, "x_names", []) if k.startswith("E_met_kr_")]
    span, distance = meta.get("stride_span"), meta.get("distance")
    if not names or span is None or not distance:
        return None
    t = np.asarray(res.t, float)
    e = sum(np.interp(span[1], t, res.x(k)) - np.interp(span[0], t, res.x(k)) for k in names)
    return float(e / (meta["body_mass"] * meta["g"] * distance * meta["strides"]))


def table_from_simulation(res, *, leg: str = "r", n: int = 101, legs: int = 2, **solve_kw) -> dict:
    """Table IV from a simulation record: :func:`cycles_from_simulation`, then
    :func:`stiffness_table` with the walker's COT (:func:`walker_cot`) re-estimated.  Adds
    ``strides``, ``stride_time`` and ``distance`` to the returned dict."""
    cycles = cycles_from_simulation(res, leg=leg, n=n)
    meta = next(iter(cycles.values())).meta
    out = stiffness_table(cycles, cot_total=walker_cot(res, cycles), body_mass=meta["body_mass"],
                          distance=meta["distance"], legs=legs, **solve_kw)
    out.update(strides=meta["strides"], stride_time=next(iter(cycles.values())).duration,
               distance=meta["distance"])
    return out


# ----------------------------------------------------------------------------- command line


def write_table(tab: dict, out_dir) -> list:
    """Write ``stiffness_table.csv`` (one row per unit, scalar fields), ``.md`` and ``.json``
    (rows with their Ipopt starts, and the COT) into ``out_dir``; returns the paths."""
    import csv
    import json
    from pathlib import Path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = tab["rows"]
    recs = [r.row() for r in rows]
    with open(out / "stiffness_table.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(recs[0]))
        w.writeheader()
        w.writerows({k: ("" if v is None else v) for k, v in rec.items()} for rec in recs)
    extra = {k: v for k, v in tab.items() if k != "rows"}
    (out / "stiffness_table.md").write_text(markdown(rows) + "\n\n" + "\n".join(
        f"- {k}: {v}" for k, v in extra.items()) + "\n")
    doc = dict(extra, rows=[dict(r.row(), starts=r.starts) for r in rows])
    (out / "stiffness_table.json").write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return [out / f"stiffness_table.{e}" for e in ("csv", "md", "json")]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m optim.stiffness --participant 1 [--params FILE] [--duration 20] [--out DIR]``:
    simulate, extract the mean cycle of one leg's clutch units, re-optimise each, print the
    table (and write it with ``--out``).  Exit status 2 on bad inputs or no complete stride."""
    import argparse
    import sys

    from neuromech.inputs import sim_parser, simulate_from_cli

    ap = sim_parser("python -m optim.stiffness", main.__doc__, raw_description=False)
    ap.add_argument("--leg", default="r", choices=("r", "l"))
    ap.add_argument("--n", type=int, default=101, help="samples per mean cycle (0..100 %%)")
    ap.add_argument("--out", default=None, help="folder for stiffness_table.{csv,md,json}")
    ap.add_argument("--verbose", action="store_true", help="print Ipopt's log")

    def check(a: argparse.Namespace) -> None:
        if a.n < 5:
            raise ValueError(f"--n: need at least 5 samples, got {a.n}")

    try:  # the simulation's and the extraction's errors are usage errors too
        run = simulate_from_cli(ap, argv, check)
        if isinstance(run, int):
            return run
        args, res = run
        tab = table_from_simulation(res, leg=args.leg, n=args.n, verbose=args.verbose)
    except (ValueError, FileNotFoundError, OSError) as e:
        print(f"{ap.prog}: error: {e}", file=sys.stderr)
        return 2
    print(markdown(tab["rows"]))
    print(f"strides {tab['strides']}, stride time {tab['stride_time']:.3f} s, distance/stride {tab['distance']:.3f} m, "
          f"COT {tab['cot_total']} -> re-estimated {tab['cot_reestimated']}")
    if args.out:
        for f in write_table(tab, args.out):
            print(f"wrote {f}")
    return 0


__all__ = [
    "CLUTCH_UNITS", "FORCE_EPS", "KAPPA_MAX", "KAPPA_MIN", "MAX_ITER", "SMOOTH_EPS", "SOLVED", "STARTS", "U_MAX",
    "UnitCycle", "UnitResult",
    "cycles_from_simulation", "fv_smooth", "isometric_energy", "markdown", "power_smooth", "reoptimise_unit",
    "stiffness_table", "table_from_simulation", "unit_cycle_from_params", "validate_cycle", "walker_cot",
    "write_table",
]


if __name__ == "__main__":
    raise SystemExit(main())
