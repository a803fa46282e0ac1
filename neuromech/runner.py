"""Run the compiled walker: the result type, the initial state, chunked simulation with outcome
checks and records.

``simulate(p, duration)`` runs compiled chunks (:func:`neuromech.walker.load_walker`), trimmed
to the requested duration, and checks every integration step: a non-finite or physically
impossible value ends the run as ``blew_up``, a hip lower than ``FALL_HIP_FRACTION`` of its
standing height or |HAT pitch| beyond ``FALL_PITCH`` as ``fell``.  The compiled step runs the
checks itself on every step (:func:`neuromech.walker.step_check`, a flag in the state); after
each chunk the runner reads the flags of its samples and checks the samples by name
(:class:`neuromech.outcome.SampleChecker`), and the first sample interval where either says a
check failed is stepped through one step at a time from the sample before it, each step checked
by the SampleChecker (``_refine``): the run ends at the first failing step, with its status and
cause.  So the status, its time and its cause do not depend on the recording interval
(``SimConfig.substeps``, ``--record-every``).  An initial state that fails
:func:`neuromech.outcome.check_initial_state` ends it as ``infeasible_start``, a wall-clock
``timeout`` as ``timed_out``.  Every run ends with a :class:`SimResult` holding its
:class:`Status`, a human-readable cause and its time; none raises.

Measures of a result: :mod:`neuromech.metrics`; files: :mod:`neuromech.writers`; plots:
:mod:`neuromech.plots`; the command line: :mod:`neuromech.simulate`.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field, replace

import numpy as np

from neuromech import mtu, muscle
from neuromech.checks import real_number
from neuromech.environment import Ground, Perturbations, Push, as_perturbations
from neuromech.outcome import (
    FALL_HIP_FRACTION,
    FALL_PITCH,
    RUNAWAY_SPEED,
    STATUSES,
    SampleChecker,
    Status,
    Violation,
    check_config,
    check_initial_state,
)
from neuromech.params import PARAM_NAMES, validate
from neuromech.recording import Records, Sink
from neuromech.walker import LEG_Q, LEGS, SimConfig, load_walker, output_layout, state_layout

__all__ = ["FALL_HIP_FRACTION", "FALL_PITCH", "MAX_DURATION", "RUNAWAY_SPEED", "STATUSES", "SimResult", "Status",
           "Violation", "check_initial_state", "initial_state", "simulate", "start_state"]

#: simulated duration allowed (s)
MAX_DURATION = 3600.0


@dataclass(repr=False)
class SimResult:
    """Recorded samples (``t``, states ``X`` [n x nx], outputs ``Y`` [n x ny]) and outcome.

    ``status``: one of :class:`Status` (``"completed"``, ``"fell"``, ``"blew_up"``,
    ``"infeasible_start"``, ``"timed_out"``); ``cause``: how it fell, which state blew up, ...;
    ``t_end``: the time it happened (the duration for a completed run).  For ``fell`` and
    ``blew_up`` the last sample is the integration step where it happened (not on the
    recording grid); an ``infeasible_start`` holds the initial state only.
    """

    t: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    status: str
    cause: str
    t_end: float
    cfg: SimConfig
    p: np.ndarray
    x_names: list[str] = field(default_factory=list)
    y_names: list[str] = field(default_factory=list)

    @property
    def fell(self) -> bool:
        """Backward compatible: ``status == "fell"`` (a run that blew up or could not start
        did not fall: test ``completed`` for "walked the whole duration")."""
        return self.status == Status.FELL

    @property
    def completed(self) -> bool:
        """``status == "completed"``: the whole duration with finite, physical samples."""
        return self.status == Status.COMPLETED

    def __repr__(self) -> str:
        """One line: outcome, time, records (``print(res)`` does not print the arrays)."""
        how = "" if self.completed else f" ({self.cause})"
        return (f"SimResult({self.status}{how} at t = {self.t_end:.3f} s; {len(self.t)} samples of "
                f"{self.X.shape[1]} states and {self.Y.shape[1]} outputs, dt = {self.cfg.dt} s)")

    def x(self, name: str) -> np.ndarray:
        return self.X[:, self.x_names.index(name)]

    def y(self, name: str) -> np.ndarray:
        return self.Y[:, self.y_names.index(name)]


def _winter_pose(pct: float) -> tuple[np.ndarray, np.ndarray]:
    """Winter (1991) hip, knee, ankle angles (rad) and rates (rad per % cycle) at ``pct``."""
    from neuromech.reference_data import load_reference

    ref = load_reference("winter1991")
    g = np.asarray(ref.gait_cycle_pct, float)
    ang, rate = [], []
    for name in ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg"):
        m = np.radians(np.asarray(ref.mean[name], float))
        ang.append(np.interp(pct % 100, g, m))
        rate.append(np.interp(pct % 100, g, np.gradient(m, g)))
    return np.array(ang), np.array(rate)


def initial_state(p: np.ndarray, cfg: SimConfig, speed: float = 1.3, stride_time: float = 1.14,
                  joint_rates: float = 1.0) -> np.ndarray:
    """A start at right heel strike: joint angles and rates from Winter's data (right leg at
    0 %, left at 50 %; hip angles + HAT pitch, so the thighs keep Winter's orientation in the
    world; the left ankle adjusted so its ball is level with the right heel), HAT
    at its reference pitch, right heel and left ball pressed in by half the static penetration,
    forward speed ``speed`` (m/s), joint rates ``joint_rates`` x Winter's; right leg in late
    swing (its heel-strike events fire on touch-down), left leg in push-off; muscles at
    isometric equilibrium with pre-stimulation."""
    from eom.body import load_body
    from eom.params import N_BODY_PARAMS
    from neuromech.walker import hill_params

    L = state_layout(cfg)
    x = np.zeros(L.size)
    P = dict(zip(PARAM_NAMES, p))
    q = np.zeros(9)
    qd = np.zeros(9)
    q[2] = P["hat_ref"]
    for leg, pct in (("r", 0.0), ("l", 50.0)):
        a, r = _winter_pose(pct)
        # Winter's trunk is close to vertical, ours leans forward by hat_ref: keep his thigh
        # orientation in the world (hip + pitch), else both legs are rotated back by hat_ref
        # and the trailing foot hangs ~7 cm above the ground at the double-support start
        a = a + np.array([q[2], 0.0, 0.0])
        q[LEG_Q[leg]] = a
        qd[LEG_Q[leg]] = joint_rates * r * 100.0 / stride_time
    body = load_body()
    pb = p[:N_BODY_PARAMS]

    def contacts(q_, qd_):
        return (np.array(v).ravel() for v in body["contact_points"](q_, qd_, pb))

    # trailing (left) ankle such that its ball is level with the leading (right) heel
    lo, hi = -0.6, 0.6
    for _ in range(60):
        q[8] = 0.5 * (lo + hi)
        cpos, _ = contacts(q, qd)
        # dorsiflexion (+) lifts the ball: a ball above the heel needs a smaller ankle angle
        lo, hi = (lo, q[8]) if cpos[7] > cpos[1] else (q[8], hi)
    # both points a little into the ground (about the static penetration under body weight)
    cpos, _ = contacts(q, qd)
    q[1] = -cpos[1] - 0.5 / (2.0 * P["contact_ky_bw"])  # static penetration, two points: 1/(2 k_bw)
    # forward speed ``speed`` with the trailing ball at rest: its velocity is speed + s c, where
    # c is what the joint (and pitch) rates contribute, so scale those rates by s = -speed / c
    # (Winter's rates at a stride time matching this speed on this body)
    qd[0] = 0.0
    _, cvel = contacts(q, qd)
    if cvel[6] < -1e-6:
        qd[2:] *= -speed / cvel[6]
    qd[0] = speed
    cpos, cvel = contacts(q, qd)
    x[L["q"]], x[L["qd"]] = q, qd
    # ankle, knee, hip state, swing-flexed flag, time in the knee state (s)
    fsm_init = {"r": (3.0, 4.0, 2.0, 1.0, 1.0), "l": (2.0, 2.0, 1.0, 0.0, 1.0)}
    for li, leg in enumerate(LEGS):
        x[L[f"fsm_{leg}"]] = fsm_init[leg]
        # loaded flag, unloaded time, time since heel strike / toe off (right: late swing, left: late stance)
        x[L[f"loaded_{leg}"]] = (1.0, 0.0, 0.5) if leg == "l" else (0.0, 1.0, 1.0)
        x[L[f"anchor_{leg}"]] = cpos[4 * li: 4 * li + 4: 2]
        ang = q[LEG_Q[leg]]
        lce, act = [], []
        units = [(P["prestim"], float(mtu.hill_mtu_length(u, ang, P)), hill_params(u.name, P)) for u in mtu.HILL]
        lce_eq = muscle.isometric_fibre_lengths(units)
        for u, l_eq in zip(mtu.HILL, lce_eq):
            hp = hill_params(u.name, P)
            lce.append(float(l_eq))
            act.append(P["prestim"])
            if u.name == "APF":  # steady soleus feedback histories: force and length now, no velocity
                _, f0 = muscle.fibre_velocity(lce[-1], act[-1], float(mtu.hill_mtu_length(u, ang, P)), hp)
                x[L[f"buf_apf_F_{leg}"]] = float(f0)
                x[L[f"buf_apf_l_{leg}"]] = lce[-1]
        x[L[f"lce_{leg}"]], x[L[f"act_{leg}"]] = lce, act
        x[L[f"buf_hf_l_{leg}"]] = lce[[u.name for u in mtu.HILL].index("HF")]  # steady length history
        x[L["ankle_swref"].start + li] = ang[2]  # the swing ankle reference starts at the ankle angle
        # the trailing leg's gastrocnemius (knee state 2) is engaged, locked where it stands
        if leg == "l":
            k = [u.name for u in mtu.CLUTCH].index("AKP")
            x[L[f"cmode_{leg}"].start + k] = 1.0
            x[L[f"clock_{leg}"].start + k] = float(mtu.length_change(mtu.CLUTCH[k], ang, P))
    # steady delay histories
    for leg in LEGS:
        hip = q[LEG_Q[leg]][0]
        x[L[f"buf_thigh_{leg}"]] = hip - q[2]
        x[L[f"buf_thigh_rate_{leg}"]] = qd[LEG_Q[leg]][0] - qd[2]
    x[L["buf_pitch"]] = q[2]
    return x


class _ChunkCall:
    """A chunk call through CasADi's function buffer (``Function.buffer``): NumPy arrays in and
    out, no DM conversion, which cost as much as the chunk itself.  Returns the states and outputs
    after each sample as rows."""

    def __init__(self, f) -> None:
        self.buf, self.trigger = f.buffer()
        self.x = np.zeros(f.nnz_in(0))
        self.args = [np.zeros(f.nnz_in(i)) for i in range(1, f.n_in())]  # p (and e), one per sample
        self.X, self.Y = np.zeros(f.nnz_out(0)), np.zeros(f.nnz_out(1))
        self.nx, self.ny = f.size1_out(0), f.size1_out(1)
        self.sizes = [f.size1_in(i) for i in range(1, f.n_in())]
        for i, a in enumerate((self.x, *self.args)):
            self.buf.set_arg(i, memoryview(a))
        for i, a in enumerate((self.X, self.Y)):
            self.buf.set_res(i, memoryview(a))

    def __call__(self, x: np.ndarray, *args: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.x[:] = x
        for buf, a, n in zip(self.args, args, self.sizes):
            buf[:] = np.tile(a, buf.size // n)  # the chunk maps p (and e) over its samples
        self.trigger()
        return self.X.reshape(-1, self.nx).copy(), self.Y.reshape(-1, self.ny).copy()


_CHUNK_CALLS: dict[int, tuple] = {}


def _chunk_call(f) -> _ChunkCall:
    """The buffered call of compiled chunk ``f``, made once per function and process."""
    if not hasattr(f, "buffer"):  # any other callable returning (X, Y) with samples as columns
        return lambda x, *args: tuple(np.array(a).T for a in f(x, *args))
    key = id(f)
    if key not in _CHUNK_CALLS or _CHUNK_CALLS[key][0] is not f:
        _CHUNK_CALLS[key] = (f, _ChunkCall(f))
    return _CHUNK_CALLS[key][1]


def start_state(p: np.ndarray, cfg: SimConfig) -> tuple[np.ndarray | None, str | None]:
    """:func:`initial_state` checked by :func:`neuromech.outcome.check_initial_state`:
    ``(x0, None)``, or ``(x0 or None, cause)`` when no feasible start exists."""
    try:
        with np.errstate(all="ignore"):
            x = initial_state(p, cfg)
    except (ArithmeticError, ValueError, RuntimeError, IndexError) as e:
        return None, f"initial state could not be built: {type(e).__name__}: {e}"
    return x, check_initial_state(x, p, cfg, equilibrium=True)


def _check_x0(x0, n: int) -> np.ndarray:
    try:
        a = np.asarray(x0)
    except Exception as e:  # noqa: BLE001 - ragged or odd containers
        raise ValueError(f"x0 must be an array of {n} real numbers, got {type(x0).__name__}: {e}") from None
    if a.dtype == bool or a.dtype.kind not in "fiu":
        raise ValueError(f"x0 must be an array of {n} real numbers, got dtype {a.dtype} ({type(x0).__name__})")
    if a.shape != (n,):
        raise ValueError(f"x0 must have shape ({n},), got {a.shape}")
    return a.astype(float)


def simulate(p: np.ndarray, duration: float = 20.0, cfg: SimConfig | None = None,
             x0: np.ndarray | None = None, backend: str = "auto", timeout: float | None = None,
             perturbations: Perturbations | Push | list[Push] | Ground | None = None,
             sink: Sink | None = None, keep: int | None = None) -> SimResult:
    """Simulate ``duration`` seconds (or until the run falls or blows up) with parameters ``p``.

    ``x0``: initial state (default :func:`initial_state`, checked for isometric muscle
    equilibrium; a given ``x0`` is checked for finite, physical values only, and its ``check``
    block, the step's failure flag, is cleared); ``timeout``:
    wall-clock limit in seconds (checked between chunks; ``None`` = none); ``perturbations``:
    pushes on the trunk, a ground profile, a slope (:class:`neuromech.environment.Perturbations`,
    or a ``Push``, a list of them, a ``Ground``), run by the walker compiled with the
    environment input (``cfg`` then gets the push slots and ground knots they need; the result's
    ``cfg`` says which).  ``sink(t, X, Y)`` receives every recorded piece in time order as it is
    simulated (e.g. a CSV written chunk by chunk, :class:`neuromech.writers.TimeseriesWriter`);
    ``keep``: at most this many of the latest samples stay in the result (``None``: all; see
    :mod:`neuromech.recording`), so a long run needs bounded memory (``res.t[0]`` says where its
    records start).  Wrong types or values of the arguments raise ValueError naming the
    argument; every accepted run returns a :class:`SimResult` with its :class:`Status`.
    """
    p = validate(p)
    duration = real_number("duration", duration, 0.0, MAX_DURATION, lo_open=True, unit="s")
    cfg = SimConfig() if cfg is None else cfg
    check_config(cfg)
    if duration < cfg.dt * (1 - 1e-9):
        raise ValueError(f"duration = {duration!r} s is shorter than one step (dt = {cfg.dt:g} s); "
                         f"allowed: [{cfg.dt:g}, {MAX_DURATION:g}] s")
    if not isinstance(backend, str) or backend not in ("auto", "c", "vm"):
        raise ValueError(f"backend must be 'auto', 'c' or 'vm', got {backend!r}")
    if timeout is not None:
        timeout = real_number("timeout", timeout, 0.0, math.inf, lo_open=True, unit="s")
    cfg, env = _environment(perturbations, duration, cfg)
    records = Records(keep, sink)
    L = state_layout(cfg)
    if x0 is not None:
        x0 = _check_x0(x0, L.size)
    fns = load_walker(cfg, backend)
    names = dict(x_names=L.element_names, y_names=output_layout().element_names)
    ny = output_layout().size
    if x0 is None:
        x, why = start_state(p, cfg)
    else:
        x, why = x0, check_initial_state(x0, p, cfg, equilibrium=False)
    if x is None:
        x = np.full(L.size, np.nan)
    with np.errstate(all="ignore"):
        try:
            y = np.array(fns["outputs"](x, p, *env), float).ravel()
        except RuntimeError as e:
            y, why = np.full(ny, np.nan), why or f"outputs of the initial state failed: {e}"
    checker = SampleChecker(p, cfg)
    if why is None:
        v = checker.first(np.zeros(1), x[None], y[None])
        if v is not None:
            why = v.cause
    if why is not None:
        records.append(np.zeros(1), x[None].copy(), y[None].copy())
        return SimResult(t=np.zeros(1), X=x[None].copy(), Y=y[None].copy(), status=Status.INFEASIBLE_START,
                         cause=why, t_end=0.0, cfg=cfg, p=p, **names)

    t_start = _time.monotonic()  # the wall-clock limit counts the simulation, not the build
    rec = cfg.record_dt
    n_total = int(math.floor(duration / rec + 1e-9))  # samples on the grid inside the duration
    check = L["check"]
    x = x.copy()
    x[check] = 0.0  # the step's check flag (walker.step_check) starts clear, also for a given x0
    records.append(np.zeros(1), x[None], y[None])
    status, cause, done = Status.COMPLETED, "completed", 0
    t_prev = 0.0
    with np.errstate(all="ignore"):
        while done < n_total:
            if timeout is not None and _time.monotonic() - t_start > timeout:
                status, cause = Status.TIMED_OUT, (f"wall-clock limit of {timeout:g} s reached after "
                                                   f"{t_prev:.3f} s of simulated time")
                break
            Xc, Yc = _chunk_call(fns["chunk"])(x, p, *env)
            m = min(cfg.n_record, n_total - done)
            Xc, Yc = Xc[:m], Yc[:m]
            tc = (done + 1 + np.arange(m)) * rec
            # the first sample that fails a check, and the first whose flag says a step before it
            # (after the previous sample) failed one: the run fails in the interval ending there
            v = checker.first(tc, Xc, Yc, t_prev=t_prev, x_prev=x)
            flagged = np.flatnonzero(Xc[:, check.start] != 0)
            at = [k for k in (None if v is None else v.index, int(flagged[0]) if flagged.size else None)
                  if k is not None]
            if at:
                i = min(at)
                x_before, t_before = (Xc[i - 1], tc[i - 1]) if i > 0 else (x, t_prev)
                ref = _refine(fns, p, checker, x_before, t_before, cfg.substeps, cfg.dt, env=env)
                if ref is not None or (v is not None and v.index == i):
                    records.append(tc[:i], Xc[:i], Yc[:i])
                    tv, xv, yv, v = ref if ref is not None else (tc[i], Xc[i], Yc[i], v)
                    records.append(np.array([tv]), xv[None], yv[None])
                    status, cause = v.status, v.cause
                    break
                # the step flagged what the checker, step by step, does not confirm (its checks are
                # a superset): clear the flag and go on from that sample
                Xc[i, check] = 0.0
                Xc, Yc, tc, m = Xc[:i + 1], Yc[:i + 1], tc[:i + 1], i + 1
            records.append(tc, Xc, Yc)
            x, t_prev, done = Xc[-1], tc[-1], done + m
        else:
            # steps between the last sample on the grid and the duration
            k = int(math.floor((duration - t_prev) / cfg.dt + 1e-6))
            if k > 0:
                ref = _refine(fns, p, checker, x, t_prev, k, cfg.dt, keep_last=True, env=env)
                tv, xv, yv, v = ref
                records.append(np.array([tv]), xv[None], yv[None])
                if v is not None:
                    status, cause = v.status, v.cause
    t, X, Y = records.arrays()
    t_end = float(t[-1])
    if status == Status.COMPLETED and abs(t_end - duration) <= 1e-9 * max(1.0, duration):
        t_end = duration
    return SimResult(t=t, X=X, Y=Y, status=status, cause=cause, t_end=t_end, cfg=cfg, p=p, **names)


def _environment(perturbations, duration: float, cfg: SimConfig) -> tuple[SimConfig, tuple]:
    """The configuration and the extra chunk arguments (``()`` or ``(e,)``) of a run with
    ``perturbations`` (ValueError naming a bad one)."""
    try:
        pert = as_perturbations(perturbations)
        if pert is not None:
            pert.check(duration)
    except ValueError as e:
        raise ValueError(f"perturbations: {e}") from None
    if pert is None and cfg.perturbable:
        pert = Perturbations()
    if pert is None or (pert.empty and not cfg.perturbable):
        return cfg, ()
    n_push, n_knots = pert.slots()
    if cfg.push_slots < len(pert.pushes) or (pert.ground is not None and cfg.ground_knots < len(pert.ground.x)) \
            or not cfg.perturbable:
        cfg = replace(cfg, push_slots=max(cfg.push_slots, n_push), ground_knots=max(cfg.ground_knots, n_knots))
    return cfg, (pert.vector(cfg.push_slots, cfg.ground_knots, cfg.dt),)


def _refine(fns, p, checker: SampleChecker, x, t0: float, n_steps: int, dt: float, keep_last: bool = False,
            env: tuple = ()):
    """Step from state ``x`` at ``t0`` one integration step at a time (at most ``n_steps``),
    checking each: ``(t, x, y, Violation)`` of the first failing step; with ``keep_last``
    the last step's ``(t, x, y, None)`` if none fails; else None.  Every step is checked on its
    own, the accumulators' rates over that step included, and its time is its step index x ``dt``
    (``t0`` is on a step), so what it finds does not depend on where the recorded samples lie."""
    step, outputs = fns["step"], fns["outputs"]
    n0 = round(t0 / dt)  # the step index of t0: a step's time is its index x dt, whatever the records
    xp, tp = x, t0
    for k in range(1, n_steps + 1):
        xn = np.array(step(xp, p, *env), float).ravel()
        yn = np.array(outputs(xn, p, *env), float).ravel()
        tk = (n0 + k) * dt
        v = checker.first(np.array([tk]), xn[None], yn[None], t_prev=tp, x_prev=xp)
        if v is not None:
            return tk, xn, yn, v
        if k == n_steps and keep_last:
            return tk, xn, yn, None
        xp, tp = xn, tk
    return None
