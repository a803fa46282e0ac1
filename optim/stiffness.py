"""Table IV: re-optimised tendon stiffness of the clutch-spring units (Endo & Herr 2014, §IV-B).

Endo & Herr test their isometric hypothesis by re-optimising, for each of the six clutch
units (AD, AKP, KE, KF, KHP, KHA), the series-tendon stiffness so as to minimise the muscle's
metabolic energy, with the unit still producing the forces and length changes of the walking
simulation.  This module solves that problem for one unit by direct collocation with exact
derivatives (CasADi ``nlpsol`` with the Ipopt shipped in casadi).

The data: what the walker did, not a mean cycle
-----------------------------------------------
A clutch force is ``k max(0, dl - lock)``, with kinks at engagement and release whose times
vary from stride to stride.  A mean over strides of force and length taken separately is
therefore no spring's: it has low-force "shoulders" far below the lock, which no fibre held
at one length can produce (the solver had to soften the tendon to stay feasible).  So the
problem is posed on the record itself: every loaded episode of the analysed strides
(:func:`cycles_from_simulation`), one common stiffness and rest-length offset, the energy
reported per stride.  A periodic mean cycle (``UnitCycle.periodic``) is still accepted, e.g.
for synthetic cycles; its episodes may wrap around the cycle's ends.

Each episode is taken in its own **lock-relative coordinate**: ``x = dl - lock``, the unit's
length change since its clutch locked (``UnitCycle.lock``, the walker's recorded
``clutch_lock`` state).  The walker knows a clutch unit only by this stretch -- it locks at
whatever length the unit has at engagement, and its isometric fibre is at ``l_opt`` in every
episode -- so one tendon rest length common to all episodes is one offset in this coordinate.
(In absolute MTU length the locks of WBDS01's AKP spread over 12 mm, a quarter of its l_opt;
a common absolute rest length would put the walker's own fibre off l_opt in most episodes.)
Where the walker's clutch slipped at ``F_max`` its lock slid with the yield; the recorded lock
follows it, as the walker's energetics do (they charge isometric holding there too).

Problem (one unit, one leg)
---------------------------
Data on the sample grid ``t_i = i h``: lock-relative length change ``x_i`` and force
``F_i >= 0``.  A sample is *loaded* where ``F_i >= FORCE_EPS F_max``; an *episode* is a run of
loaded samples; its *slack neighbours* are the unloaded samples just before and after it.  The
nodes of the NLP are the samples of every episode and its two slack neighbours (an always
loaded periodic cycle is one episode that closes on itself); between episodes the tendon is
slack and the unactivated fibre is free, so the unloaded samples farther out do not enter.

Decision variables

* ``k`` tendon stiffness (as ``kappa = k / k_given``, bounded ``[KAPPA_MIN, KAPPA_MAX]``);
* ``c`` the tendon **rest-length offset**, free: tendon stretch ``x + c - l`` (in the walker,
  ``c = l_opt`` and the fibre is at ``l_opt``);
* fibre length ``l_m`` at every node (``[L_NORM_MIN, L_NORM_MAX] l_opt`` of
  :mod:`neuromech.muscle`);
* activation ``a_m`` in [0, 1] at every loaded node.

Constraints

* tendon, at every loaded node: ``k (x_m + c - l_m) = F_m``, a linear tendon (imposed as
  ``kappa (x_m + c - l_m) = F_m / k_given``, a stretch in l_opt: a soft tendon such as KF's,
  0.02 F_max per l_opt, is then scaled like a stiff one);
* tendon, at every slack neighbour: ``k (x_m + c - l_m) <= 0`` -- the tendon is slack (tension
  only, as :func:`neuromech.muscle.tendon_force`), an inequality: when release falls between
  samples while the unit is still shortening, the stretch there is negative, and the fibre
  need not follow the unit;
* contractile element, at every loaded node: ``a_m F_max f_L(l_m) f_V(u_m) = F_m``
  (:func:`neuromech.muscle.force_length`, :func:`neuromech.muscle.force_velocity`; F_max,
  l_opt of the unit, ``clutch_v_max``, from :mod:`neuromech.params`), with the fibre velocity
  ``u_m`` [v_max l_opt] the three-point derivative through the node's neighbours in its
  episode: the loaded samples before and after it, and at an episode's ends the instant at
  which the force vanishes, where the tendon is at rest and so (``x = 0`` in the lock-relative
  coordinate) the fibre is at ``c``; that instant is where ``x``, linear between the slack
  neighbour and the loaded sample, crosses 0 (:func:`_velocity_stencil`).  Inside an episode
  this is the central difference.  The free fibre at a slack sample never enters a loaded
  node's velocity or energy: left to it, the fibre could lengthen at the cheapest speed there.
  Nor do one-sided differences at an episode's ends: over an episode of two samples they give
  both samples the velocity of the rise (or the fall) alone, and a rising two-sample spike cost
  0.33 E_iso at the stiffness bound.  (Within an episode the tendon equality fixes ``l`` by
  ``k`` and ``c``, so the central difference has no free odd-even mode.)
* fibre speed on every interval between nodes of one episode (slack neighbours included):
  ``-v_max l_opt <= v <= U_MAX v_max l_opt`` (shortening: the Hill curve's domain; lengthening:
  a loose bound, :data:`U_MAX` = 5, where Aubert's branch is on its plateau).

Objective: the metabolic energy (Krishnaswamy et al. 2011, the paper's eq. 13,
:func:`neuromech.metabolics.krishnaswamy_power`), the sum over loaded nodes
``E = sum_m h a_m F_max v_max l_opt phi(-u_m)`` -- the trapezoid rule with the force going to
zero at the slack neighbours -- divided (for scaling) by the isometric clutch's energy over the
same samples

    E_iso = sum_i h (F_i / F_max) F_max v_max l_opt phi(0) = 0.07 v_max l_opt integral(F dt),

which is what the walker integrates for a clutch unit (activation F/F_max at zero fibre
velocity and l_opt; :func:`neuromech.walker.unit_metabolics`).  ``E / E_iso`` is the ratio of
the unit's COT contributions (both share the denominator m g d).  Energies are reported per
stride (``UnitCycle.strides``).

The isometric point, and where the solves start
-----------------------------------------------
For data a spring reproduces -- every episode of the walker's -- the **isometric point** is
feasible: the walker's own stiffness (``kappa = 1``), the fibre fixed at ``l_opt`` at every
loaded node (``c = l_opt``), at a slack neighbour where it is or, should the unit already be
longer than its lock there, as much longer, activation ``F / (F_max f_L f_V(0))``.  With the
exact curves it costs exactly ``E_iso`` (with the smoothing below, 0.99934 E_iso: ``f_V(0)`` is
raised by 6.7e-4).  :func:`isometric_point` builds it and reports its constraint violation and
cost.  Every solve starts from it or from a point no dearer (below), so an optimum above it
means a defect (of the data or of the solve), not a finding: a COT ratio above
``1 + DEFECT_TOL`` is reported in :attr:`UnitResult.defect` and kept out of the tables' means.

The cost has a ridge at the isometric stiffness (see "Finding" below) with a local minimum on
either side, so the stiffness is re-optimised twice, once with ``kappa <= 1`` and once with
``kappa >= 1`` (:data:`SIDES`, :attr:`UnitResult.sides`), and the cheaper is kept.  Each starts
from the isometric point moved along the tendon line by :data:`SIDE_STEP` (1 %) into its side
(same offset, the fibre where that tendon puts it), if that is as feasible and no dearer --
for spring data it is cheaper, the ridge falling off both ways -- else from the isometric point
itself: on the ridge the isometric point is a KKT point of either side's problem (the top of
the smoothed ridge), and Ipopt stopped there (WBDS01 KE's ``kappa <= 1`` side: 0.99934 at
``kappa = 1``, against 0.9873 at 0.968 from the stepped start).
:attr:`UnitResult.side_gap` is the relative cost difference of the two; where both are minima
off ``kappa = 1`` and their costs differ by less than :data:`RIDGE_RTOL` (0.1 %),
:attr:`UnitResult.ridge` says so: the direction of the stiffness ratio is then not a finding.
A kept stiffness ratio at its side's outer bound (``KAPPA_MIN`` or ``KAPPA_MAX``) is flagged in
:attr:`UnitResult.k_at_bound`: a limit of the NLP, not an optimum.

The tendon rest length
~~~~~~~~~~~~~~~~~~~~~~
The walker knows each clutch unit only by its length *change*, so the absolute MTU length
and the tendon slack length are not defined.  Only their difference enters the tendon stretch,
so it enters as one free offset ``c``, common to the whole record (one tendon).  The optimiser
thereby also chooses where on the force-length curve the fibre works (the isometric clutch
works at ``l_opt``).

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
isometric point is a ridge of the cost, with a local minimum on each side; for a force bump
symmetric in time the two minima cost nearly the same.  So even for such data the
re-optimised stiffness differs from ``k0`` and the energy is lower (by 1-2 % for the smooth
bumps of the tests, which check the slope).  With the stiffness held at ``k0``
(``fix_k=True``) the isometric fibre at ``l_opt`` is the exact optimum, which the tests use as
the closed-form case.  For data no spring reproduces (a loop in the force-length plane) the
isometric point is infeasible, and the optimum can cost more than the isometric estimate (when
the unit does net positive work, the fibre must shorten under load): a defect of the data.

Forces at the walker's cap (a clutch holds at most F_max and slips beyond it) can be infeasible
when given in one frame: after a slip the fibre is held off l_opt, where a CE at full
activation holds less than F_max (a synthetic slipped bump is so reported in the tests).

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
#: The two solves per unit, each from the isometric point: (label, kappa lower, kappa upper).
SIDES: tuple[tuple[str, float, float], ...] = (("k <= k_given", KAPPA_MIN, 1.0), ("k >= k_given", 1.0, KAPPA_MAX))
#: Each side's solve starts this far (in k/k_given) from the isometric point into its side.
SIDE_STEP = 0.01
#: Ipopt iteration limit per solve: solved units need 10-60; an infeasible one otherwise wanders
#: for thousands (seconds) before Ipopt gives up.
MAX_ITER = 300
#: Ipopt statuses counted as solved.
SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: Largest scaled constraint violation accepted in a returned solution (tendon stretch and
#: lengths in l_opt, CE forces in F_max, velocities in v_max l_opt).
FEAS_TOL = 1e-6
#: Forces below this fraction of F_max count as zero (the unit is slack there): an activation
#: of ~1e-30 on an equality with a bound at 0 left Ipopt's multipliers unconverged.
FORCE_EPS = 1e-6
#: A COT ratio above 1 + DEFECT_TOL is a defect: every solve starts from the isometric point or a
#: point no dearer.
DEFECT_TOL = 1e-3
#: Two minima on either side of k_given whose costs differ by less than this (relative) are a
#: ridge: the side of the better one is not a finding.
RIDGE_RTOL = 1e-3
#: A side's minimum counts as off the isometric stiffness when |kappa - 1| exceeds this.
KAPPA_TOL = 1e-3
#: Ipopt's bound_push and bound_frac: the isometric start (kappa = 1 on a side's bound) is moved
#: into the interior by this little only, so that it stays feasible (Ipopt's 1e-2 moved it off the
#: tendon constraint by 1 % of the force, and one side then wandered into local infeasibility).
START_PUSH = 1e-9
#: Ipopt's mu_max: from the isometric start, which is feasible and near a minimum, the adaptive
#: barrier parameter is kept this small; left free it rose to 1e-2 and pushed the iterates far
#: away (through points where MUMPS needed repeated reallocations: 40 s for one unit, not 1 s).
START_MU_MAX = 1e-4
#: Tolerances of the periodicity check on the inputs: |x[-1] - x[0]| <= ATOL + RTOL * range.
PERIODIC_RTOL, PERIODIC_ATOL = 1e-3, 1e-12


# ----------------------------------------------------------------------------- data


@dataclass(frozen=True)
class UnitCycle:
    """One clutch unit's force and length change, sampled every ``duration / (n - 1)`` s.

    Either a periodic mean cycle (``periodic``, the default: 0..100 % with the last sample the
    first again, as :func:`neuromech.gait.cycle_mean_sd` returns them) or a record over
    ``strides`` gait cycles that begins and ends slack (``periodic=False``, as
    :func:`cycles_from_simulation` returns it).  ``length_change`` [m] and ``force`` [N] hold
    ``n >= 4`` samples; ``lock`` [m], if given, the length change at which the unit's clutch
    locked, per sample (read at loaded samples only; each episode is taken relative to its own
    lock, and its slack neighbours relative to the lock of their loaded neighbour); ``None``
    means one frame for the whole cycle.  ``duration`` [s] is the time from the first sample
    to the last, ``k_given`` [N/m] the unit's stiffness in the simulation (the NSGA-II value),
    ``f_max`` [N], ``l_opt`` [m] and ``v_max`` [l_opt/s] its fibre's Hill parameters.
    Energies are reported per stride: over the samples, divided by ``strides``.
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
    lock: np.ndarray | None = None
    strides: int = 1
    periodic: bool = True


@dataclass
class UnitResult:
    """Outcome of one re-optimisation.  On failure (``success`` False) every number derived
    from the solution is ``None``; ``status``, ``iterations`` and the times are still given.
    Energies are per stride."""

    unit: str
    success: bool
    status: str
    iterations: int | None  #: Ipopt iterations, summed over the solves
    solve_time_s: float | None  #: wall time of the Ipopt calls (all solves)
    build_time_s: float  #: building the NLP
    k_given: float
    energy_iso_J: float  #: isometric clutch energy per stride (input-derived, as the walker)
    iso_violation: float | None = None  #: largest scaled constraint violation of the isometric point
    iso_cot_ratio: float | None = None  #: the NLP's (smoothed) cost at the isometric point / E_iso
    k_opt: float | None = None  #: re-optimised stiffness [N/m]
    stiffness_ratio: float | None = None  #: k_opt / k_given
    energy_opt_J: float | None = None  #: re-optimised energy per stride (smoothed curves)
    energy_exact_J: float | None = None  #: the same solution evaluated with the exact curves
    cot_ratio: float | None = None  #: energy_opt / energy_iso (= ratio of COT contributions)
    smoothing_change: float | None = None  #: energy_exact / energy_opt - 1
    offset_m: float | None = None  #: rest-length offset c [m] (l_opt for the walker's own fibre)
    max_speed_norm: float | None = None  #: max |v| / (v_max l_opt) over loaded samples
    #: the other side's minimum's cost over the kept one's, minus 1 (None: fix_k or a side failed)
    side_gap: float | None = None
    #: both sides' minima off k_given and within RIDGE_RTOL of cost: the side is not a finding
    ridge: bool | None = None
    #: why the result is not a finding (COT ratio above the isometric point's), else None
    defect: str | None = None
    #: the kept stiffness ratio is at its side's outer bound (KAPPA_MIN or KAPPA_MAX): a limit of
    #: the NLP, not an optimum
    k_at_bound: bool | None = None
    episodes: int | None = None  #: loaded episodes in the data
    fibre_length: np.ndarray | None = field(default=None, repr=False)  #: l_ce per sample [m], NaN where slack
    fibre_velocity: np.ndarray | None = field(default=None, repr=False)  #: per sample [m/s], NaN where slack
    activation: np.ndarray | None = field(default=None, repr=False)  #: per sample [0..1], 0 where slack
    #: every solve: side, kappa bounds, status, success, iterations, solve_time_s, stiffness_ratio, cot_ratio
    sides: list = field(default_factory=list, repr=False)

    def row(self) -> dict:
        """Scalar fields as a dict (no arrays), e.g. for a CSV or Markdown table."""
        d = asdict(self)
        for k in ("fibre_length", "fibre_velocity", "activation", "sides"):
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
    vals = {n: _positive(n, getattr(cycle, n)) for n in ("duration", "k_given", "f_max", "l_opt", "v_max")}
    if isinstance(cycle.strides, bool) or not isinstance(cycle.strides, int | np.integer) or cycle.strides < 1:
        raise ValueError(f"strides: must be an integer >= 1, got {cycle.strides!r}")
    lock = None
    if cycle.lock is not None:
        lock = np.asarray(cycle.lock, dtype=float)
        if lock.shape != f.shape:
            raise ValueError(f"lock: shape {lock.shape} differs from force's {f.shape}")
        if not np.all(np.isfinite(lock[f >= FORCE_EPS * vals["f_max"]])):
            raise ValueError("lock: NaN or infinite at a loaded sample")
    if cycle.periodic:
        _check_periodic("length_change", dl)
        _check_periodic("force", f)
    elif f[0] >= FORCE_EPS * vals["f_max"] or f[-1] >= FORCE_EPS * vals["f_max"]:
        raise ValueError("force: a record (periodic=False) must begin and end slack (force 0), "
                         f"got {f[0]:.6g} N and {f[-1]:.6g} N")
    return UnitCycle(cycle.name, dl, f, meta=dict(cycle.meta), lock=lock, strides=int(cycle.strides),
                     periodic=bool(cycle.periodic), **vals)


def unit_cycle_from_params(unit: str, length_change, force, duration: float, P: Mapping[str, float],
                           *, lock=None, strides: int = 1, periodic: bool = True,
                           meta: Mapping | None = None) -> UnitCycle:
    """A :class:`UnitCycle` with the unit's ``<unit>_k``, ``<unit>_f_max``, ``<unit>_l_opt``
    and ``clutch_v_max`` taken from ``P`` (parameter name -> value, :mod:`neuromech.params`);
    the other fields as :class:`UnitCycle`'s."""
    if unit not in CLUTCH_UNITS:
        raise ValueError(f"unit: {unit!r} is not a clutch unit {CLUTCH_UNITS}")
    return UnitCycle(unit, np.asarray(length_change, float), np.asarray(force, float), float(duration),
                     float(P[f"{unit}_k"]), float(P[f"{unit}_f_max"]), float(P[f"{unit}_l_opt"]),
                     float(P["clutch_v_max"]), meta=dict(meta or {}),
                     lock=None if lock is None else np.asarray(lock, float), strides=strides, periodic=periodic)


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


# ----------------------------------------------------------------------------- episodes


def loaded_samples(cycle: UnitCycle) -> np.ndarray:
    """Boolean per sample: the unit carries force there (``F >= FORCE_EPS F_max``)."""
    return np.asarray(cycle.force, float) >= FORCE_EPS * cycle.f_max


def _runs(mask: np.ndarray) -> list[np.ndarray]:
    """Index runs where the 1-D boolean ``mask`` is true, in order (no wrapping)."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return [np.arange(a, b) for a, b in zip(edges[::2], edges[1::2])]


def episodes(cycle: UnitCycle) -> list[np.ndarray]:
    """The loaded episodes of a cycle: runs of loaded samples, each as its sample indices in
    time order.  For a periodic cycle the samples are the ring ``0..n-2`` (the last sample is
    the first again), a run may wrap around its end, and a ring loaded throughout is one run."""
    loaded = loaded_samples(cycle)
    if not cycle.periodic:
        return _runs(loaded)
    ring = loaded[:-1]
    if ring.all():
        return [np.arange(ring.size)]
    order = (int(np.argmin(ring)) + np.arange(ring.size)) % ring.size  # start at a slack sample
    return [order[r] for r in _runs(ring[order])]


@dataclass(frozen=True)
class _Grid:
    """The NLP's nodes: the samples of every episode and its slack neighbours (normalised)."""

    sample: np.ndarray  #: input sample index of each node
    x: np.ndarray  #: lock-relative length change [l_opt]
    f: np.ndarray  #: force [F_max], 0 at slack neighbours
    loaded: np.ndarray  #: node carries force
    prev: np.ndarray  #: previous node of the same episode, -1 if none
    next: np.ndarray  #: next node of the same episode, -1 if none
    episodes: int
    n_samples: int  #: input samples that carry data (n - 1 for a periodic cycle)


def _grid(cy: UnitCycle) -> _Grid:
    """Nodes of the validated cycle ``cy``: per episode its slack neighbour before, its loaded
    samples and its slack neighbour after (an always-loaded ring closes on itself), each taken
    relative to the lock of the episode (its loaded neighbour's for a slack neighbour)."""
    n_samples = cy.force.size - 1 if cy.periodic else cy.force.size
    lock = np.zeros(cy.force.size) if cy.lock is None else cy.lock
    sample, ref, loaded, prev, nxt = [], [], [], [], []
    runs = episodes(cy)
    for run in runs:
        closed = run.size == n_samples and cy.periodic
        nodes = run if closed else np.r_[(run[0] - 1) % n_samples, run, (run[-1] + 1) % n_samples]
        ref_s = run if closed else np.r_[run[0], run, run[-1]]
        m0, m = len(sample), nodes.size
        sample += nodes.tolist()
        ref += ref_s.tolist()
        loaded += [True] * m if closed else [False] + [True] * run.size + [False]
        idx = np.arange(m0, m0 + m)
        prev += (np.roll(idx, 1) if closed else np.r_[-1, idx[:-1]]).tolist()
        nxt += (np.roll(idx, -1) if closed else np.r_[idx[1:], -1]).tolist()
    s = np.asarray(sample, dtype=int)
    ld = np.asarray(loaded, dtype=bool)
    x = (cy.length_change[s] - lock[np.asarray(ref, dtype=int)]) / cy.l_opt
    f = np.where(ld, cy.force[s] / cy.f_max, 0.0)
    return _Grid(s, x, f, ld, np.asarray(prev, dtype=int), np.asarray(nxt, dtype=int), len(runs), n_samples)


@dataclass(frozen=True)
class _Stencil:
    """Fibre velocity at the loaded nodes ``m``:
    ``u = (wb l[ib] + wl l[m] + wa l[ia] + wc c) / (h v_max)`` [v_max l_opt]."""

    m: np.ndarray
    ib: np.ndarray
    wb: np.ndarray
    wl: np.ndarray
    ia: np.ndarray
    wa: np.ndarray
    wc: np.ndarray

    def velocity(self, lam, c, hv: float):
        """``u`` for fibre lengths ``lam`` and offset ``c`` (NumPy values or CasADi MX)."""
        if isinstance(lam, ca.MX):
            pick, w = (lambda i: lam[i.tolist()]), (lambda v: ca.DM(v / hv))
        else:
            pick, w = (lambda i: lam[i]), (lambda v: v / hv)
        return (w(self.wb) * pick(self.ib) + w(self.wl) * pick(self.m) + w(self.wa) * pick(self.ia)
                + w(self.wc) * c)


#: Smallest distance [h] from a loaded sample to the zero-force instant next to it.
MIN_GAP = 1e-3


def _velocity_stencil(gr: _Grid) -> _Stencil:
    """The three-point derivative at every loaded node through its two neighbours: the loaded
    sample before and after it where there is one, else the instant at which the force vanishes,
    where the tendon is at rest and, in the lock-relative coordinate (``x = 0`` there), the fibre
    is at ``c``.  That instant is where ``x``, linear between the slack neighbour and the loaded
    sample, crosses 0 (at the slack sample if it does not cross).  Uniform spacing gives the
    central difference; a loaded node's energy never draws on the free fibre at a slack sample."""
    m = np.flatnonzero(gr.loaded)
    p, q = gr.prev[m], gr.next[m]
    pl = (p >= 0) & gr.loaded[np.maximum(p, 0)]
    ql = (q >= 0) & gr.loaded[np.maximum(q, 0)]
    xm, xb, xa = gr.x[m], gr.x[np.maximum(p, 0)], gr.x[np.maximum(q, 0)]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross_b = np.where((xb < 0) & (xm > 0), xb / (xb - xm), 0.0)  # from the slack sample, in h
        cross_a = np.where((xa < 0) & (xm > 0), xm / (xm - xa), 1.0)  # from the loaded sample, in h
    hb = np.where(pl, 1.0, np.maximum(1.0 - cross_b, MIN_GAP))
    ha = np.where(ql, 1.0, np.maximum(cross_a, MIN_GAP))
    wb, wl, wa = -ha / (hb * (hb + ha)), (ha - hb) / (hb * ha), hb / (ha * (hb + ha))
    return _Stencil(m, np.where(pl, p, m), np.where(pl, wb, 0.0), wl, np.where(ql, q, m), np.where(ql, wa, 0.0),
                    np.where(pl, 0.0, wb) + np.where(ql, 0.0, wa))


# ----------------------------------------------------------------------------- NLP


@dataclass(frozen=True)
class _Problem:
    """The NLP of one unit: symbolic pieces, bounds, and the isometric point."""

    cy: UnitCycle
    grid: _Grid
    nlp: dict  #: {"x", "f", "g"} (MX)
    fg: ca.Function  #: x -> (objective, g)
    lbx: np.ndarray  #: bounds with kappa in [KAPPA_MIN, KAPPA_MAX]
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    x_iso: np.ndarray  #: the isometric point (see module doc)
    hv: float  #: h v_max [l_opt]
    kref: float  #: k_given l_opt / F_max
    stencil: _Stencil
    eps: float
    build_time: float


def _problem(cy: UnitCycle, eps: float) -> _Problem:
    """Build the NLP of the validated, loaded cycle ``cy`` (see the module docstring)."""
    t0 = time.perf_counter()
    gr = _grid(cy)
    m_all, ld = gr.sample.size, np.flatnonzero(gr.loaded)
    h = cy.duration / (cy.force.size - 1)
    hv = h * cy.v_max  # so that a velocity is (difference of lam) / hv, in v_max l_opt
    kref = cy.k_given * cy.l_opt / cy.f_max
    stencil = _velocity_stencil(gr)
    i0 = np.flatnonzero(gr.next >= 0)  # intervals (i0 -> next) inside an episode
    i1 = gr.next[i0]

    xv = ca.MX.sym("x", 2 + m_all + ld.size)  # kappa, c, fibre length / l_opt at the nodes, activation
    kappa, c, lam, a = xv[0], xv[1], xv[2:2 + m_all], xv[2 + m_all:]
    u = stencil.velocity(lam, c, hv)  # fibre velocity at the loaded nodes
    u_int = (lam[i1.tolist()] - lam[i0.tolist()]) / hv
    g_tendon = kappa * (ca.DM(gr.x) + c - lam) - ca.DM(gr.f / kref)  # stretch error [l_opt] x kappa
    ce, power = _node_function(float(eps)).map(int(ld.size))(a.T, lam[ld.tolist()].T, u.T, ca.DM(gr.f[ld]).T)
    g_ce = ce.T
    e_iso = metabolics.krishnaswamy_phi(0.0) * float(np.sum(gr.f))
    obj = ca.sum2(power) / e_iso
    g = ca.vertcat(g_tendon, g_ce, u_int)
    inf = np.inf
    lbx = np.concatenate([[KAPPA_MIN, -inf], np.full(m_all, muscle.L_NORM_MIN), np.zeros(ld.size)])
    ubx = np.concatenate([[KAPPA_MAX, inf], np.full(m_all, muscle.L_NORM_MAX), np.ones(ld.size)])
    lbg = np.concatenate([np.where(gr.loaded, 0.0, -inf), np.zeros(ld.size), np.full(i0.size, -1.0)])
    ubg = np.concatenate([np.zeros(m_all), np.zeros(ld.size), np.full(i0.size, U_MAX)])
    fg = ca.Function("stiffness_fg", [xv], [obj, g])
    x_iso = _isometric_point(gr, kref, eps)
    return _Problem(cy, gr, {"x": xv, "f": obj, "g": g}, fg, lbx, ubx, lbg, ubg, x_iso, hv, kref, stencil,
                    float(eps), time.perf_counter() - t0)


@lru_cache(maxsize=4)
def _node_function(eps: float) -> ca.Function:
    """(a, l, u, f) -> (CE residual a f_L(l) f_V(u) - f, metabolic power a phi(-u)) at one loaded
    node, in F_max and F_max v_max l_opt (smoothed curves), to be mapped over the nodes."""
    a, l, u, f = (ca.SX.sym(k) for k in "aluf")
    return ca.Function("stiffness_node", [a, l, u, f],
                       [a * muscle.force_length(l) * fv_smooth(u, eps) - f, power_smooth(a, u, eps)])


def _isometric_point(gr: _Grid, kref: float, eps: float) -> np.ndarray:
    """NLP variables of the isometric point: ``kappa = 1``, the fibre fixed at ``l_opt`` at every
    loaded node, the offset that fits the tendon to the force there in the force-weighted mean
    (exact for spring data), the fibre at a slack neighbour at ``l_opt`` or, should the tendon
    otherwise be stretched there, as much longer, activation ``F / (F_max f_L(1) f_V(0))``
    (smoothed f_V).  Its tendon residual is zero only for data a spring reproduces."""
    ld = gr.loaded
    c0 = 1.0 + float(np.sum(gr.f[ld] * (gr.f[ld] / kref - gr.x[ld])) / np.sum(gr.f[ld]))
    lam = np.where(ld, 1.0, np.maximum(1.0, gr.x + c0))
    lam = np.clip(lam, muscle.L_NORM_MIN, muscle.L_NORM_MAX)
    a = np.clip(gr.f[ld] / float(ca.DM(fv_smooth(0.0, eps))), 0.0, 1.0)
    return np.concatenate([[1.0, c0], lam, a])


def _stepped_point(prob: _Problem, kappa0: float) -> np.ndarray:
    """The isometric point moved along the tendon line to stiffness ratio ``kappa0``: same offset,
    the fibre where that tendon puts it at the loaded nodes (``l = x + c - F/k``; for spring data
    ``l_opt + (1/k_given - 1/k) F``), at a slack neighbour where its loaded neighbour is or longer
    if the tendon would be stretched, activation from the smoothed CE (at most 1)."""
    gr = prob.grid
    c0 = float(prob.x_iso[1])
    lam = gr.x + c0 - gr.f / (kappa0 * prob.kref)
    slack = np.flatnonzero(~gr.loaded)
    beside = np.where(gr.prev[slack] >= 0, gr.prev[slack], gr.next[slack])  # the loaded neighbour
    lam[slack] = np.maximum(lam[beside], gr.x[slack] + c0)
    lam = np.clip(lam, muscle.L_NORM_MIN, muscle.L_NORM_MAX)
    ld = prob.stencil.m
    u = prob.stencil.velocity(lam, c0, prob.hv)
    fl = np.asarray(muscle.force_length(ca.DM(lam[ld])), float).ravel()
    fv = np.asarray(ca.DM(fv_smooth(ca.DM(u), prob.eps)), float).ravel()
    a = np.clip(gr.f[ld] / np.maximum(fl * fv, 1e-12), 0.0, 1.0)
    return np.concatenate([[kappa0, c0], lam, a])


def _violation(prob: _Problem, x: np.ndarray, lbx: np.ndarray, ubx: np.ndarray) -> tuple[float, float]:
    """``(objective, largest scaled constraint violation)`` of the NLP at ``x``."""
    obj, g = (np.asarray(v, float).ravel() for v in prob.fg(x))
    viol = np.concatenate([np.maximum(prob.lbg - g, 0), np.maximum(g - prob.ubg, 0),
                           np.maximum(lbx - x, 0), np.maximum(x - ubx, 0)])
    return float(obj[0]), float(np.max(viol)) if np.all(np.isfinite(g)) else math.inf


def isometric_energy(cycle: UnitCycle) -> float:
    """Energy [J] per stride of the isometric clutch as the walker computes it: activation
    F/F_max at l_opt and zero fibre velocity, Krishnaswamy's phi(0) = 0.07, summed over the
    samples (a periodic cycle's last sample, its first again, once)."""
    f = np.asarray(cycle.force, float)
    if cycle.periodic:
        f = f[:-1]
    h = cycle.duration / (np.asarray(cycle.force).size - 1)
    return float(metabolics.krishnaswamy_phi(0.0) * cycle.v_max * cycle.l_opt * h * f.sum() / cycle.strides)


def isometric_point(cycle: UnitCycle, *, eps: float = SMOOTH_EPS) -> dict:
    """The walker's isometric point in the re-optimisation of ``cycle`` (module docstring):
    ``{"violation": largest scaled constraint violation (0 when feasible; tendon stretch and
    lengths in l_opt, CE forces in F_max, velocities in v_max l_opt), "cot_ratio": the NLP's (smoothed) energy
    there / E_iso, "episodes": number of loaded episodes}``.  Raises ``ValueError`` for an
    invalid or unloaded cycle."""
    cy = validate_cycle(cycle)
    if not loaded_samples(cy).any():
        raise ValueError("force: the unit is never loaded, so there is no isometric point")
    prob = _problem(cy, float(eps))
    lbx, ubx = prob.lbx.copy(), prob.ubx.copy()
    obj, viol = _violation(prob, prob.x_iso, lbx, ubx)
    scale = _energy_scale(cy) * metabolics.krishnaswamy_phi(0.0) * float(np.sum(prob.grid.f))
    return {"violation": viol, "cot_ratio": obj * scale / isometric_energy(cy), "episodes": prob.grid.episodes}


def _energy_scale(cy: UnitCycle) -> float:
    """J per stride per unit of (activation x phi) at one sample."""
    return cy.f_max * cy.v_max * cy.l_opt * cy.duration / (cy.force.size - 1) / cy.strides


def _solver(prob: _Problem, verbose: bool, max_iter: int, tol: float) -> ca.Function:
    opts = {"ipopt.print_level": 5 if verbose else 0, "print_time": bool(verbose),
            "ipopt.sb": "yes", "ipopt.max_iter": max_iter, "ipopt.tol": tol,
            "ipopt.mu_strategy": "adaptive", "ipopt.bound_push": START_PUSH, "ipopt.bound_frac": START_PUSH,
            "ipopt.mu_max": START_MU_MAX}
    return ca.nlpsol("stiffness_reopt", "ipopt", prob.nlp, opts)


def reoptimise_unit(cycle: UnitCycle, *, fix_k: bool = False, eps: float = SMOOTH_EPS, verbose: bool = False,
                    max_iter: int = MAX_ITER, tol: float = 1e-9) -> UnitResult:
    """Re-optimise the tendon stiffness of one clutch unit (see the module docstring).

    Ipopt is started twice (:data:`SIDES`), with the stiffness ratio bounded to ``<= 1`` and to
    ``>= 1`` (the cost has a ridge at the isometric stiffness with a local minimum on either
    side), each from the isometric point stepped into its side (module docstring), and the
    cheaper solution is kept; both are listed in :attr:`UnitResult.sides`,
    :attr:`UnitResult.side_gap` is their relative cost difference, :attr:`UnitResult.ridge` says
    whether they are two minima of (within :data:`RIDGE_RTOL`) the same cost, and ``iterations``
    and ``solve_time_s`` are summed over them.  ``fix_k`` holds the stiffness at ``k_given`` (one
    solve from the isometric point; only offset, fibre and activation are free).  A COT ratio
    above ``1 + DEFECT_TOL`` sets :attr:`UnitResult.defect`, a stiffness at a side's outer bound
    :attr:`UnitResult.k_at_bound`.
    ``verbose`` prints Ipopt's log (quiet by default).

    Invalid inputs raise ``ValueError`` naming the field; if no solve succeeds, the result has
    ``success`` False, the status of the first solve and ``None`` numbers.
    """
    cy = validate_cycle(cycle)
    e_iso = isometric_energy(cy)
    base = dict(unit=cy.name, k_given=cy.k_given, energy_iso_J=e_iso)
    if not loaded_samples(cy).any():
        return UnitResult(success=False, status="No_Load (force is zero over the cycle)", iterations=0,
                          solve_time_s=0.0, build_time_s=0.0, episodes=0, **base)
    prob = _problem(cy, float(eps))
    t0 = time.perf_counter()
    solver = _solver(prob, bool(verbose), int(max_iter), float(tol))
    build_time = prob.build_time + time.perf_counter() - t0
    iso_obj, iso_viol = _violation(prob, prob.x_iso, prob.lbx, prob.ubx)
    scale = _energy_scale(cy) * metabolics.krishnaswamy_phi(0.0) * float(np.sum(prob.grid.f))  # J per stride / obj
    base.update(build_time_s=build_time, episodes=prob.grid.episodes, iso_violation=iso_viol,
                iso_cot_ratio=iso_obj * scale / e_iso)

    sides = (("k = k_given", 1.0, 1.0),) if fix_k else SIDES
    runs = [_solve_side(prob, solver, side, scale / e_iso) for side in sides]
    good = [r for r in runs if r["success"]]
    best = min(good, key=lambda r: r["cot_ratio"]) if good else runs[0]
    res = UnitResult(success=bool(good), status=best["status"], iterations=sum(r["iterations"] for r in runs),
                     solve_time_s=sum(r["solve_time_s"] for r in runs),
                     sides=[{k: v for k, v in r.items() if k != "_x"} for r in runs], **base)
    if not good:
        return res
    _fill_solution(res, prob, best["_x"], scale, e_iso)
    if not fix_k:
        res.side_gap, res.ridge = _ridge(runs)
    outer = [b for b in best["kappa_bounds"] if b != 1.0]  # the side's bound away from k_given
    res.k_at_bound = bool(outer and abs(res.stiffness_ratio - outer[0]) <= KAPPA_TOL * outer[0])
    if res.cot_ratio > 1.0 + DEFECT_TOL:
        why = (f"the isometric point violates the constraints by {iso_viol:.2g}: the data are not a spring's"
               if iso_viol > FEAS_TOL else "the isometric point is feasible: the solve did not descend from it")
        res.defect = f"COT ratio {res.cot_ratio:.4f} > 1 + {DEFECT_TOL:g} ({why})"
    return res


def _side_start(prob: _Problem, k_lo: float, k_hi: float) -> tuple[np.ndarray, str]:
    """Where a side's solve starts: the isometric point stepped by SIDE_STEP into the side
    (:func:`_stepped_point`) when that is at least as feasible and no dearer, else the isometric
    point itself.  On the ridge the isometric point is a KKT point of either side's problem (the
    top of the smoothed ridge), where Ipopt may stop."""
    iso_obj, iso_viol = _violation(prob, prob.x_iso, prob.lbx, prob.ubx)
    if k_lo == k_hi:
        return prob.x_iso.copy(), "isometric point"
    kappa0 = 1.0 - SIDE_STEP if k_hi <= 1.0 else 1.0 + SIDE_STEP
    x0 = _stepped_point(prob, min(max(kappa0, k_lo), k_hi))
    obj, viol = _violation(prob, x0, prob.lbx, prob.ubx)
    if viol <= max(iso_viol, FEAS_TOL) and obj <= iso_obj:
        return x0, f"isometric point stepped to k/k_given = {x0[0]:g}"
    return prob.x_iso.copy(), "isometric point"


def _solve_side(prob: _Problem, solver: ca.Function, side: tuple[str, float, float], ratio_per_obj: float) -> dict:
    """One Ipopt solve with ``side[1] <= kappa <= side[2]`` from :func:`_side_start`."""
    label, k_lo, k_hi = side
    lbx, ubx = prob.lbx.copy(), prob.ubx.copy()
    lbx[0], ubx[0] = k_lo, k_hi
    x0, start = _side_start(prob, k_lo, k_hi)
    x0[0] = min(max(x0[0], k_lo), k_hi)
    t0 = time.perf_counter()
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=prob.lbg, ubg=prob.ubg)
    dt = time.perf_counter() - t0
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    x = np.asarray(sol["x"]).ravel()
    _, viol = _violation(prob, x, lbx, ubx)
    ok = bool(status in SOLVED and np.all(np.isfinite(x)) and viol <= FEAS_TOL)
    if status in SOLVED and not ok:
        status = f"{status} (rejected: constraint violation {viol:.2g})"
    return dict(side=label, kappa_bounds=(k_lo, k_hi), start=start, status=status, success=ok,
                iterations=int(stats.get("iter_count", -1)), solve_time_s=dt,
                stiffness_ratio=float(x[0]) if ok else None,
                cot_ratio=float(sol["f"]) * ratio_per_obj if ok else None, _x=x)


def _ridge(runs: Sequence[dict]) -> tuple[float | None, bool | None]:
    """``(side_gap, ridge)`` of the two side solves: the costlier minimum's cost over the
    cheaper's, minus 1, and whether both are minima off kappa = 1 (by more than KAPPA_TOL) within
    RIDGE_RTOL of each other; ``(None, None)`` if a side failed."""
    if len(runs) != 2 or not all(r["success"] for r in runs):
        return None, None
    lo, hi = sorted(r["cot_ratio"] for r in runs)
    gap = hi / lo - 1.0
    off = all(abs(r["stiffness_ratio"] - 1.0) > KAPPA_TOL for r in runs)
    return float(gap), bool(off and gap <= RIDGE_RTOL)


def _fill_solution(res: UnitResult, prob: _Problem, x: np.ndarray, scale: float, e_iso: float) -> None:
    """Numbers and per-sample arrays of the solution ``x`` into ``res`` (exact-curve re-evaluation)."""
    cy, gr = prob.cy, prob.grid
    m_all, ld = gr.sample.size, np.flatnonzero(gr.loaded)
    kappa, c = x[0], x[1]
    lam, a = x[2:2 + m_all], x[2 + m_all:]
    u = _velocity_stencil(gr).velocity(lam, c, prob.hv)
    obj = float(np.asarray(prob.fg(x)[0]).ravel()[0])
    fl, fv, phi = (np.asarray(v).ravel() for v in _exact_curves().map(ld.size)(lam[ld], u))
    a_exact = gr.f[ld] / np.maximum(fl * fv, 1e-300)
    e_opt = obj * scale
    e_exact = float(scale / (metabolics.krishnaswamy_phi(0.0) * np.sum(gr.f)) * np.sum(a_exact * phi))
    res.k_opt = float(kappa * cy.k_given)
    res.stiffness_ratio = float(kappa)
    res.energy_opt_J = e_opt
    res.energy_exact_J = e_exact
    res.cot_ratio = e_opt / e_iso
    res.smoothing_change = e_exact / e_opt - 1.0
    res.offset_m = float(c * cy.l_opt)
    res.max_speed_norm = float(np.max(np.abs(u)))
    s = gr.sample[ld]
    res.fibre_length = np.full(gr.n_samples, np.nan)
    res.fibre_length[s] = lam[ld] * cy.l_opt
    res.fibre_velocity = np.full(gr.n_samples, np.nan)
    res.fibre_velocity[s] = u * cy.v_max * cy.l_opt
    res.activation = np.zeros(gr.n_samples)
    res.activation[s] = a


# ----------------------------------------------------------------------------- table


def stiffness_table(cycles: Mapping[str, UnitCycle] | Sequence[UnitCycle], *, cot_total: float | None = None,
                    body_mass: float | None = None, distance: float | None = None, legs: int = 2,
                    **solve_kw) -> dict:
    """Table IV for one participant: one :class:`UnitResult` per clutch unit.

    ``cycles``: the units' :class:`UnitCycle` (e.g. from :func:`cycles_from_simulation`).
    If ``cot_total`` (the simulation's net COT, J/(N m)), ``body_mass`` [kg] and ``distance``
    (travelled per stride, m) are given, the total COT is re-estimated by replacing each unit's
    isometric energy per stride with its re-optimised one, on ``legs`` legs:
    ``COT' = COT + legs * sum(E_opt - E_iso) / (m g d)``; it is ``None`` if any unit failed or
    has a defect (:attr:`UnitResult.defect`).

    Returns ``{"rows": [UnitResult, ...], "cot_total": ..., "cot_reestimated": ...}``.
    """
    items = list(cycles.values()) if isinstance(cycles, Mapping) else list(cycles)
    rows = [reoptimise_unit(c, **solve_kw) for c in items]
    cot_new = None
    if cot_total is not None and body_mass is not None and distance is not None:
        if all(r.success and r.defect is None for r in rows):
            d_e = sum(r.energy_opt_J - r.energy_iso_J for r in rows)
            cot_new = float(cot_total + legs * d_e / (body_mass * nominal("g") * distance))
    return {"rows": rows, "cot_total": cot_total, "cot_reestimated": cot_new}


def markdown(rows: Sequence[UnitResult]) -> str:
    """The rows as a Markdown table (failed solves show their status and no numbers; "other
    side" is :attr:`UnitResult.side_gap` in %, a ridge or a defect is named in its column)."""

    def fmt(v, spec):
        return "-" if v is None else format(v, spec)

    out = ["| unit | k ratio | COT ratio | other side [%] | ridge | defect | k_opt [N/m] | E_iso [J] | E_opt [J] "
           "| iso violation | smoothing | episodes | iter | status | time [s] |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ridge = "-" if r.ridge is None else ("yes" if r.ridge else "no")
        gap = None if r.side_gap is None else 100.0 * r.side_gap
        out.append(f"| {r.unit} | {fmt(r.stiffness_ratio, '.3f')} | {fmt(r.cot_ratio, '.4f')} | {fmt(gap, '.2f')} | "
                   f"{ridge} | {r.defect or '-'} | {fmt(r.k_opt, '.0f')} | {fmt(r.energy_iso_J, '.3f')} | "
                   f"{fmt(r.energy_opt_J, '.3f')} | {fmt(r.iso_violation, '.1e')} | "
                   f"{fmt(r.smoothing_change, '.1e')} | {fmt(r.episodes, 'd')} | {fmt(r.iterations, 'd')} | "
                   f"{r.status} | {fmt(r.solve_time_s, '.3f')} |")
    return "\n".join(out)


# ----------------------------------------------------------------------------- extraction


# Gait events as in the reports: a foot is loaded above EVENT_LOAD_BW of body weight, and an
# unloading shorter than MIN_SWING s is a bounce (neuromech.metrics, imported above)


def _body(P: Mapping[str, float]) -> tuple[float, float]:
    from eom.params import total_mass

    return float(total_mass(P)), float(P["g"])


def _recorded(res, kind: str, name: str, m: int | None = None) -> np.ndarray:
    """``res.x(name)`` or ``res.y(name)`` as floats (up to sample ``m``); ``ValueError`` naming
    the signal if the record lacks it."""
    try:
        v = np.asarray(getattr(res, kind)(name), float)
    except (KeyError, ValueError) as e:
        raise ValueError(f"simulation: the record has no {name!r} ({e})") from None
    return v if m is None else v[:m]


def _centroid(t: np.ndarray, force: np.ndarray, run: np.ndarray) -> float:
    """Force-weighted mean time [s] of an episode."""
    return float(np.sum(t[run] * force[run]) / np.sum(force[run]))


def _stride_window(t: np.ndarray, hs: np.ndarray, forces: Sequence[np.ndarray],
                   runs: Sequence[Sequence[np.ndarray]]) -> np.ndarray:
    """The heel strikes that bound the analysed strides, such that no episode touching the
    record's first or last sample is counted (it has no slack sample there; the one at the end is
    cut): the first heel strike after the centroid of an episode loaded at the start, and none at
    or after the centroid of the part recorded of an episode loaded at the end (its full centroid
    is later)."""
    lo, hi = -math.inf, math.inf
    for force, unit_runs in zip(forces, runs):
        for r in unit_runs:
            if r[0] == 0:
                lo = max(lo, _centroid(t, force, r))
            if r[-1] == t.size - 1:
                hi = min(hi, _centroid(t, force, r))
    return hs[(hs > lo) & (hs <= hi)]


def cycles_from_simulation(res, *, leg: str = "r", threshold: float | None = None, min_swing: float = MIN_SWING,
                           units: Sequence[str] = CLUTCH_UNITS) -> dict[str, UnitCycle]:
    """Every loaded episode of the clutch units of one leg over the analysed strides of a
    :class:`neuromech.runner.SimResult`, as one record per unit (:class:`UnitCycle` with
    ``periodic=False``; nothing is averaged, see the module docstring).

    Strides are cut at the leg's heel strikes (:func:`neuromech.gait.detect_events` on
    ``grf_heel_y_<leg>``/``grf_ball_y_<leg>``; ``threshold`` N, default :data:`EVENT_LOAD_BW`
    body weights; unloadings shorter than ``min_swing`` s merged), on the (uniformly sampled)
    record up to its first non-finite sample; every complete stride is used, however few.  An
    episode (a run of samples where ``force_<unit>_<leg> >= FORCE_EPS F_max``) belongs to the
    analysed strides when its force-weighted mean time lies between the first and the last heel
    strike, so it counts once wherever its engagement falls; heel strikes are dropped so that an
    episode loaded at the record's first or last sample (no slack sample there; cut at the end)
    is not counted.  A unit's record runs from the slack
    sample before its first episode to the one after its last.  The length change is
    :func:`neuromech.mtu.length_change` of the recorded joint angles, the lock the recorded
    ``clutch_lock_<unit>_<leg>`` (at every loaded sample the force is ``k (dl - lock)``, capped).

    ``meta`` holds ``leg``, ``t0`` (time of the record's first sample, s), ``strides``,
    ``stride_span`` (first and last heel strike, s), ``stride_time`` (mean, s), ``distance``
    (hip travel per stride, m), ``body_mass`` (kg), ``g``, ``episodes``, ``slipped_samples``
    (loaded samples at the force cap F_max) and, when the record has the walker's accumulator
    ``E_met_kr_<unit>_<leg>``, ``energy_walker_J``, the unit's isometric energy per stride as the
    walker integrated it over the strides.
    Raises ``ValueError`` if there is no complete stride or a needed signal is missing.
    """
    from neuromech import mtu
    from neuromech.gait import detect_events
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
    sig.update({name: _recorded(res, "y", f"force_{name}_{leg}") for name in units})
    sig.update({f"lock_{name}": _recorded(res, "x", f"clutch_lock_{name}_{leg}") for name in units})
    bad = ~np.all(np.isfinite(np.column_stack([np.asarray(v, float) for v in sig.values()])), axis=1)
    m = int(np.argmax(bad)) if bad.any() else t.size
    t = t[:m]
    sig = {k: np.asarray(v, float)[:m] for k, v in sig.items()}
    if t.size >= 3 and not np.allclose(np.diff(t), t[1] - t[0], rtol=1e-6, atol=1e-12):
        raise ValueError("simulation: the record is not uniformly sampled")
    thr = EVENT_LOAD_BW * mass * g if threshold is None else float(threshold)
    hs = np.asarray(detect_events(t, sig["heel"], sig["ball"], thr, min_swing).heel_strike, float) \
        if t.size >= 2 else np.empty(0)
    runs = {name: _runs(sig[name] >= FORCE_EPS * P[f"{name}_f_max"]) for name in units}
    hs = _stride_window(t, hs, [sig[name] for name in units], [runs[name] for name in units])
    if hs.size < 2:
        raise ValueError(f"simulation: fewer than two heel strikes of leg {leg!r} "
                         f"({hs.size} in {t[-1] if t.size else 0.0:.2f} s), so no complete stride")
    strides = int(hs.size - 1)
    span = (float(hs[0]), float(hs[-1]))
    try:
        x_hip = np.asarray(res.x("x"), float)[:m]
        distance = float((np.interp(span[1], t, x_hip) - np.interp(span[0], t, x_hip)) / strides)
    except (ValueError, KeyError):
        distance = None
    angles = (sig["hip"], sig["knee"], sig["ankle"])
    out = {}
    for name in units:
        f_max = P[f"{name}_f_max"]
        force = sig[name]
        kept = [r for r in runs[name] if span[0] <= _centroid(t, force, r) < span[1]]
        if kept:
            win = np.arange(kept[0][0] - 1, kept[-1][-1] + 2)
            f_win = force[win].copy()
        else:  # no episode in the analysed strides: an unloaded record over them
            win = np.arange(np.searchsorted(t, span[0]), np.searchsorted(t, span[1]) + 1)
            f_win = np.zeros(win.size)
        inside = np.zeros(t.size, bool)
        for r in kept:
            inside[r] = True
        f_win[~inside[win]] = 0.0  # loaded samples of the window belong to counted episodes only
        dl = np.asarray(mtu.length_change(by_name[name], angles, P), float)[win]
        meta = dict(leg=leg, t0=float(t[win[0]]), strides=strides, stride_span=span,
                    stride_time=(span[1] - span[0]) / strides,
                    distance=distance, body_mass=mass, g=g, episodes=len(kept),
                    slipped_samples=int(np.sum(force[inside] >= f_max * (1.0 - 1e-9))))
        try:
            acc = np.asarray(res.x(f"E_met_kr_{name}_{leg}"), float)[:m]
            meta["energy_walker_J"] = float((np.interp(span[1], t, acc) - np.interp(span[0], t, acc)) / strides)
        except (ValueError, KeyError):
            pass
        out[name] = unit_cycle_from_params(name, dl, f_win, float(t[win[-1]] - t[win[0]]), P,
                                           lock=sig[f"lock_{name}"][win], strides=strides, periodic=False, meta=meta)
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


def table_from_simulation(res, *, leg: str = "r", legs: int = 2, **solve_kw) -> dict:
    """Table IV from a simulation record: :func:`cycles_from_simulation`, then
    :func:`stiffness_table` with the walker's COT (:func:`walker_cot`) re-estimated.  Adds
    ``strides``, ``stride_time`` and ``distance`` to the returned dict."""
    cycles = cycles_from_simulation(res, leg=leg)
    meta = next(iter(cycles.values())).meta
    out = stiffness_table(cycles, cot_total=walker_cot(res, cycles), body_mass=meta["body_mass"],
                          distance=meta["distance"], legs=legs, **solve_kw)
    out.update(strides=meta["strides"], stride_time=meta["stride_time"], distance=meta["distance"])
    return out


# ----------------------------------------------------------------------------- command line


def write_table(tab: dict, out_dir) -> list:
    """Write ``stiffness_table.csv`` (one row per unit, scalar fields), ``.md`` and ``.json``
    (rows with their Ipopt solves per side, and the COT) into ``out_dir``; returns the paths."""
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
    doc = dict(extra, rows=[dict(r.row(), sides=r.sides) for r in rows])
    (out / "stiffness_table.json").write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return [out / f"stiffness_table.{e}" for e in ("csv", "md", "json")]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m optim.stiffness --participant 1 [--params FILE] [--duration 20] [--out DIR]``:
    simulate, take every loaded episode of one leg's clutch units over the analysed strides,
    re-optimise each unit, print the table (and write it with ``--out``).  Exit status 2 on bad
    inputs or no complete stride."""

    from neuromech.cli import UsageError, output_folder, run
    from neuromech.inputs import sim_inputs, sim_parser
    from neuromech.runner import simulate

    ap = sim_parser("python -m optim.stiffness", main.__doc__, raw_description=False)
    ap.add_argument("--leg", default="r", choices=("r", "l"), help="r or l")
    ap.add_argument("--out", default=None, help="folder for stiffness_table.{csv,md,json}")
    ap.add_argument("--verbose", action="store_true", help="print Ipopt's log")

    def body() -> int:
        args = ap.parse_args(argv)
        out = None if args.out is None else output_folder("--out", args.out)
        res = simulate(sim_inputs(args), args.duration)
        try:  # the extraction's errors (no complete stride) are usage errors too
            tab = table_from_simulation(res, leg=args.leg, verbose=args.verbose)
        except ValueError as e:
            raise UsageError(str(e)) from None
        print(markdown(tab["rows"]))
        print(f"strides {tab['strides']}, stride time {tab['stride_time']:.3f} s, distance/stride "
              f"{tab['distance']:.3f} m, COT {tab['cot_total']} -> re-estimated {tab['cot_reestimated']}")
        if out is not None:
            for f in write_table(tab, out):
                print(f"wrote {f}")
        return 0

    return run(ap.prog, body)


__all__ = [
    "CLUTCH_UNITS", "DEFECT_TOL", "FORCE_EPS", "KAPPA_MAX", "KAPPA_MIN", "KAPPA_TOL", "MAX_ITER", "RIDGE_RTOL",
    "SIDES", "SMOOTH_EPS", "SOLVED", "U_MAX", "UnitCycle", "UnitResult",
    "cycles_from_simulation", "episodes", "fv_smooth", "isometric_energy", "isometric_point", "loaded_samples",
    "markdown", "power_smooth", "reoptimise_unit", "stiffness_table", "table_from_simulation",
    "unit_cycle_from_params", "validate_cycle", "walker_cot", "write_table",
]


if __name__ == "__main__":
    raise SystemExit(main())
