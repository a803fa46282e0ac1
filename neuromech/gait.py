"""Gait signal processing of recorded time series (pure NumPy): gait events, strides,
0-100 % cycle normalisation and statistics, work per cycle, the maximum cross-correlation R of
eq. (14) and the spatio-temporal gait summary.

The paper's measures built on these (energy transfer, recovery, efficiencies, feedback shares)
are in :mod:`neuromech.measures`; the measures of a simulated run in :mod:`neuromech.metrics`.

Conventions
-----------
* Time ``t`` in s, increasing, normally at a fixed step ``dt``; all signals are NumPy arrays
  sampled on ``t`` (first axis = time).
* SI units throughout: m, m/s, rad, N, W, J, kg.
* Powers are in W with the sign "positive = work done *by* the element on the rest of the
  system".
* Strides (gait cycles) are given either as a 1-D array of event times (consecutive heel
  strikes of one leg; each consecutive pair is one cycle) or as an array of shape (k, 2)
  of ``(start, end)`` times.  Per-cycle quantities are **means over the given cycles**.
* Integrals over a cycle use the trapezoidal rule on the samples inside the cycle plus the
  linearly interpolated values at its two ends; positive/negative parts are integrated
  exactly for the piecewise-linear interpolant (zero crossings are located).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "GaitEvents",
    "detect_events",
    "segment_strides",
    "normalize_cycle",
    "CycleStats",
    "cycle_mean_sd",
    "cycle_integrals",
    "cycle_work",
    "cyclic_correlation",
    "max_cross_correlation",
    "GaitSummary",
    "gait_summary",
    "as_signal",
    "as_time",
    "as_cycles",
]

# ----------------------------------------------------------------------------- input checks


def as_signal(x, name: str) -> np.ndarray:
    """``x`` as a 1-D float array, else ValueError naming ``name``."""
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {a.shape}")
    return a


def as_time(t) -> np.ndarray:
    """``t`` as a 1-D float array of at least two strictly increasing times, else ValueError."""
    t = as_signal(t, "t")
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("t must have at least two strictly increasing samples")
    return t


def as_cycles(strides) -> np.ndarray:
    """(k, 2) array of (start, end) times from event times or explicit pairs."""
    s = np.asarray(strides, dtype=float)
    if s.ndim == 1:
        s = np.sort(s)
        s = np.column_stack([s[:-1], s[1:]]) if s.size >= 2 else np.empty((0, 2))
    if s.ndim != 2 or s.shape[1] != 2:
        raise ValueError("strides must be 1-D event times or a (k, 2) array of (start, end)")
    if s.shape[0] == 0:
        raise ValueError("need at least one complete cycle (two events)")
    if np.any(s[:, 1] <= s[:, 0]):
        raise ValueError("each cycle must have end > start")
    return s


def _window(t: np.ndarray, y: np.ndarray, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Samples of ``y`` in [a, b] with interpolated end values (y 1-D)."""
    if a < t[0] - 1e-12 or b > t[-1] + 1e-12:
        raise ValueError(f"interval [{a}, {b}] outside the recorded time [{t[0]}, {t[-1]}]")
    inside = (t > a) & (t < b)
    tt = np.concatenate([[a], t[inside], [b]])
    yy = np.concatenate([[np.interp(a, t, y)], y[inside], [np.interp(b, t, y)]])
    return tt, yy


def _integrate_parts(t: np.ndarray, y: np.ndarray, a: float, b: float) -> tuple[float, float]:
    """(positive part, negative part) of the integral of y over [a, b], piecewise linear."""
    tt, yy = _window(t, y, a, b)
    dt = np.diff(tt)
    y0, y1 = yy[:-1], yy[1:]
    pos = np.zeros_like(dt)
    neg = np.zeros_like(dt)
    same = (y0 * y1) >= 0
    area = 0.5 * (y0 + y1) * dt
    up = same & ((y0 + y1) >= 0)
    pos[up] = area[up]
    dn = same & ((y0 + y1) < 0)
    neg[dn] = area[dn]
    cross = ~same
    if np.any(cross):
        f = y0[cross] / (y0[cross] - y1[cross])  # fraction of the interval before the zero
        a1 = 0.5 * y0[cross] * f * dt[cross]
        a2 = 0.5 * y1[cross] * (1.0 - f) * dt[cross]
        pos[cross] = np.where(a1 > 0, a1, 0.0) + np.where(a2 > 0, a2, 0.0)
        neg[cross] = np.where(a1 < 0, a1, 0.0) + np.where(a2 < 0, a2, 0.0)
    return float(pos.sum()), float(neg.sum())


def _crossings(t: np.ndarray, s: np.ndarray, threshold: float, rising: bool) -> np.ndarray:
    """Times where s crosses threshold upwards (``s > thr`` starts) or downwards, interpolated."""
    above = s > threshold
    if rising:
        idx = np.flatnonzero(~above[:-1] & above[1:])
    else:
        idx = np.flatnonzero(above[:-1] & ~above[1:])
    s0, s1 = s[idx], s[idx + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(s1 != s0, (threshold - s0) / (s1 - s0), 0.0)
    return t[idx] + np.clip(frac, 0.0, 1.0) * (t[idx + 1] - t[idx])


# ----------------------------------------------------------------------------- events


@dataclass(frozen=True)
class GaitEvents:
    """Gait events of one leg, times in s.

    ``heel_strike[k]`` starts contact k; ``foot_flat[k]`` is the first time after
    ``heel_strike[k]`` (and before that contact's toe-off) when heel *and* ball are loaded,
    NaN if the contact never becomes flat.  ``toe_off`` holds every end of contact in the
    record (including that of a contact already running at ``t[0]``).
    """

    heel_strike: np.ndarray
    foot_flat: np.ndarray
    toe_off: np.ndarray


def detect_events(t, fy_heel, fy_ball, threshold: float, min_swing: float = 0.0) -> GaitEvents:
    """Heel strike, foot-flat and toe-off of **one leg** from its contact forces.

    Call once per leg.  ``fy_heel``, ``fy_ball``: vertical ground force on the heel and ball
    contact points of that foot (N, >= 0); ``threshold`` in N.

    * heel strike: total foot force ``F = fy_heel + fy_ball`` rises above ``threshold``
      (first contact of the foot, whichever point touches first);
    * foot-flat: ``min(fy_heel, fy_ball)`` rises above ``threshold`` (both points loaded),
      first occurrence within each contact;
    * toe-off: ``F`` falls to or below ``threshold``.

    Crossing times are linearly interpolated between samples.  A contact already under way
    at ``t[0]`` yields no heel strike (its toe-off is reported).  With ``min_swing`` > 0 (s),
    an unloading shorter than that (a bounce or chatter of the foot) does not count: the
    toe-off and heel strike around it are dropped and the contacts merge.  These are the events that
    drive the paper's state machines (Section II-D, Fig. 2).
    """
    t = as_time(t)
    fh = as_signal(fy_heel, "fy_heel")
    fb = as_signal(fy_ball, "fy_ball")
    if fh.shape != t.shape or fb.shape != t.shape:
        raise ValueError("fy_heel and fy_ball must have the shape of t")
    total = fh + fb
    hs = _crossings(t, total, threshold, rising=True)
    to = _crossings(t, total, threshold, rising=False)
    if min_swing > 0:  # a flight shorter than min_swing is a bounce: merge the two contacts
        keep_hs = np.array([not np.any((to < h) & (to > h - min_swing)) for h in hs], dtype=bool)
        keep_to = np.array([not np.any((hs > o) & (hs < o + min_swing)) for o in to], dtype=bool)
        hs, to = hs[keep_hs], to[keep_to]
    flat_up = _crossings(t, np.minimum(fh, fb), threshold, rising=True)
    # min(heel, ball) <= heel + ball, so its crossing never precedes the heel strike
    ff = np.full(hs.shape, np.nan)
    for k, t_hs in enumerate(hs):
        later_to = to[to > t_hs]
        t_end = later_to[0] if later_to.size else np.inf
        cand = flat_up[(flat_up >= t_hs) & (flat_up < t_end)]
        if cand.size:
            ff[k] = cand[0]
    return GaitEvents(heel_strike=hs, foot_flat=ff, toe_off=to)


# ----------------------------------------------------------------------------- cycles


def segment_strides(t, signal, heel_strikes) -> list[tuple[np.ndarray, np.ndarray]]:
    """Cut ``signal`` (shape (N,) or (N, ...)) into strides between consecutive heel strikes.

    Returns one ``(t_k, signal_k)`` pair per complete stride, holding the raw samples with
    ``heel_strikes[k] <= t <= heel_strikes[k+1]`` (no resampling; see :func:`normalize_cycle`).
    """
    t = as_time(t)
    x = np.asarray(signal, dtype=float)
    if x.shape[0] != t.size:
        raise ValueError("signal must have len(t) samples along its first axis")
    out = []
    for a, b in as_cycles(heel_strikes):
        m = (t >= a) & (t <= b)
        out.append((t[m], x[m]))
    return out


def normalize_cycle(t, signal, start: float, end: float, n: int = 101) -> np.ndarray:
    """Resample ``signal`` between ``start`` and ``end`` (s) onto ``n`` points = 0..100 %.

    Linear interpolation at ``start + (end - start) * p / 100`` for
    ``p = linspace(0, 100, n)`` (both ends included, so the default grid has 1 % steps).
    ``signal`` may be (N,) or (N, ...); the result is (n,) or (n, ...).
    """
    t = as_time(t)
    x = np.asarray(signal, dtype=float)
    if x.shape[0] != t.size:
        raise ValueError("signal must have len(t) samples along its first axis")
    if start < t[0] - 1e-12 or end > t[-1] + 1e-12 or end <= start:
        raise ValueError(f"cycle [{start}, {end}] not inside t = [{t[0]}, {t[-1]}]")
    tq = np.linspace(start, end, n)
    flat = x.reshape(t.size, -1)
    res = np.column_stack([np.interp(tq, t, flat[:, j]) for j in range(flat.shape[1])])
    return res.reshape((n,) + x.shape[1:])


@dataclass(frozen=True)
class CycleStats:
    """Cycle-normalised statistics: ``pct`` (n,), ``mean``/``sd`` (n, ...), ``cycles`` (k, n, ...)."""

    pct: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    cycles: np.ndarray


def cycle_mean_sd(t, signal, heel_strikes, n: int = 101, ddof: int = 1) -> CycleStats:
    """Mean and SD over strides of ``signal`` normalised to 0-100 % (``n`` points).

    Strides are the consecutive ``heel_strikes`` pairs (or explicit (k, 2) pairs).  SD uses
    ``ddof`` (sample SD by default; 0 when only one stride is given).
    """
    cycles = np.stack([normalize_cycle(t, signal, a, b, n) for a, b in as_cycles(heel_strikes)])
    k = cycles.shape[0]
    sd = cycles.std(axis=0, ddof=ddof) if k > ddof else np.zeros_like(cycles[0])
    return CycleStats(pct=np.linspace(0.0, 100.0, n), mean=cycles.mean(axis=0), sd=sd, cycles=cycles)


# ----------------------------------------------------------------------------- work per cycle


def cycle_integrals(t, signal, strides) -> np.ndarray:
    """(k, 2) array: the positive and negative part of the integral of ``signal`` over each of
    the k cycles of ``strides`` (piecewise linear, zero crossings located; for a power in W, the
    positive and negative work in J)."""
    t = as_time(t)
    y = as_signal(signal, "signal")
    if y.shape != t.shape:
        raise ValueError("signal must have the shape of t")
    return np.array([_integrate_parts(t, y, a, b) for a, b in as_cycles(strides)]).reshape(-1, 2)


def cycle_work(t, power, strides) -> tuple[float, float, float]:
    """Positive, negative and net work of ``power`` (W) per cycle, J (means over cycles).

    ``W+ = ∫ max(P, 0) dt``, ``W- = ∫ min(P, 0) dt`` (<= 0), ``W_net = W+ + W-`` over each
    cycle of ``strides`` (:func:`cycle_integrals`).
    """
    pos, neg = cycle_integrals(t, as_signal(power, "power"), strides).mean(axis=0)
    return float(pos), float(neg), float(pos + neg)


# ----------------------------------------------------------------------------- eq. (14) R


def _periodic_grid(x: np.ndarray, pct) -> tuple[np.ndarray, np.ndarray]:
    """Drop a duplicated 100 % end point so that the grid covers one period exactly once."""
    p = np.linspace(0.0, 100.0, x.size) if pct is None else as_signal(pct, "pct")
    if p.shape != x.shape:
        raise ValueError("cycle grid and signal lengths differ")
    if x.size > 2 and abs((p[-1] - p[0]) - 100.0) < 1e-9:
        p, x = p[:-1], x[:-1]
    return p, x


def cyclic_correlation(model, reference, model_pct=None, reference_pct=None,
                       max_lag_pct: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pearson correlation between ``model`` and the cyclically shifted ``reference``.

    Both are one gait cycle on a % grid.  ``model_pct``/``reference_pct``: their grids in %
    (default: ``linspace(0, 100, len)``, the :func:`normalize_cycle` grid).  A 100 % end point
    that repeats 0 % is dropped; the model grid (what is left of it) must be uniform.  The
    reference is interpolated periodically (period 100 %) onto the model grid, e.g. Winter's
    2 % grid 0-98 or Dorschky's 1 % grid 0-99 onto the model's 0-100 % grid.

    Returns ``(lags_pct, R)``: ``R[i] = corr(model(p), reference(p - lags_pct[i]))``, so a
    positive lag means the model's pattern occurs later in the cycle than the reference's.
    Lags cover ``|lag| <= max_lag_pct`` (all cyclic lags if None).
    """
    pm, xm = _periodic_grid(as_signal(model, "model"), model_pct)
    pr, xr = _periodic_grid(as_signal(reference, "reference"), reference_pct)
    step = np.diff(pm)
    if step.size == 0 or np.ptp(step) > 1e-9 * max(1.0, step.mean()):
        raise ValueError("model cycle grid must be uniform")
    step = float(step.mean())
    if abs(step * pm.size - 100.0) > 1e-6:
        raise ValueError("model cycle grid must cover one full cycle (0-100 %)")
    order = np.argsort(pr)
    ref = np.interp(pm, pr[order], xr[order], period=100.0)
    n = pm.size
    if max_lag_pct is None:
        lags = np.arange(-(n // 2), n - n // 2)
    else:
        kmax = min(int(np.floor(max_lag_pct / step + 1e-9)), n // 2)
        lags = np.arange(-kmax, kmax + 1)
    a = xm - xm.mean()
    na = np.linalg.norm(a)
    r = np.empty(lags.size)
    for i, k in enumerate(lags):
        b = np.roll(ref, k)
        b = b - b.mean()
        nb = np.linalg.norm(b)
        r[i] = np.nan if na == 0 or nb == 0 else float(a @ b) / (na * nb)
    return lags * step, r


def max_cross_correlation(model, reference, max_lag_pct: float | None = 10.0, model_pct=None,
                          reference_pct=None, return_lag: bool = False):
    """Maximum cross-correlation coefficient R of eq. (14).

    ``R = max_{|lag| <= max_lag_pct} corr(model(p), reference(p - lag))`` with ``corr`` the
    Pearson coefficient over one cycle and cyclic shifts of the reference (see
    :func:`cyclic_correlation` for grids and resampling).  R = 1: same shape; R = 0: no
    agreement.  The paper (Section II-E) uses R of the three joint angles, summed and divided
    by 3, as its second objective; it does not state a lag window, so ``max_lag_pct`` (default
    10 % of the cycle; None = all lags) is our choice.

    Returns R (dimensionless), or ``(R, lag_pct)`` with ``return_lag=True``.  NaN if either
    signal is constant.
    """
    lags, r = cyclic_correlation(model, reference, model_pct, reference_pct, max_lag_pct)
    if np.all(np.isnan(r)):
        return (np.nan, np.nan) if return_lag else np.nan
    i = int(np.nanargmax(r))
    return (float(r[i]), float(lags[i])) if return_lag else float(r[i])


# ----------------------------------------------------------------------------- gait summary


@dataclass(frozen=True)
class GaitSummary:
    """Spatio-temporal gait measures (m, s, m/s, steps/min); see :func:`gait_summary`."""

    speed: float
    stride_time: float
    stride_time_sd: float
    stride_length: float
    step_time: float
    step_length: float
    cadence: float
    distance: float
    duration: float
    n_strides: int
    distance_total: float
    duration_total: float


def gait_summary(t, x_hip, heel_strikes_r, heel_strikes_l) -> GaitSummary:
    """Walking speed, stride/step time and length, distance (Table II quantities).

    ``x_hip``: forward hip (or pelvis/COM) position, m; heel strikes of each leg in s.

    * strides: consecutive heel strikes of the same leg (both legs pooled);
      ``stride_time`` = mean duration (SD over strides), ``stride_length`` = mean forward
      hip displacement over a stride;
    * steps: consecutive heel strikes of alternating legs (both legs merged in time);
      ``step_time``, ``step_length`` = mean duration and hip displacement;
      ``cadence = 60 / step_time`` steps/min;
    * ``distance`` = hip displacement from the first to the last heel strike (either leg),
      ``duration`` the corresponding time, ``speed = distance / duration``;
    * ``distance_total``/``duration_total``: over the whole record.
    """
    t = as_time(t)
    x = as_signal(x_hip, "x_hip")
    hr = np.sort(as_signal(heel_strikes_r, "heel_strikes_r"))
    hl = np.sort(as_signal(heel_strikes_l, "heel_strikes_l"))
    xi = lambda tq: np.interp(tq, t, x)  # noqa: E731

    stride_t, stride_x = [], []
    for h in (hr, hl):
        if h.size >= 2:
            stride_t.append(np.diff(h))
            stride_x.append(np.diff(xi(h)))
    if not stride_t:
        raise ValueError("need two heel strikes of at least one leg")
    st = np.concatenate(stride_t)
    sx = np.concatenate(stride_x)

    ev = np.concatenate([hr, hl])
    leg = np.concatenate([np.zeros(hr.size), np.ones(hl.size)])
    o = np.argsort(ev)
    ev, leg = ev[o], leg[o]
    alt = leg[1:] != leg[:-1]
    step_t = np.diff(ev)[alt]
    step_x = np.diff(xi(ev))[alt]
    step_time = float(step_t.mean()) if step_t.size else np.nan
    step_length = float(step_x.mean()) if step_x.size else np.nan

    distance = float(xi(ev[-1]) - xi(ev[0]))
    duration = float(ev[-1] - ev[0])
    return GaitSummary(
        speed=distance / duration,
        stride_time=float(st.mean()),
        stride_time_sd=float(st.std(ddof=1)) if st.size > 1 else 0.0,
        stride_length=float(sx.mean()),
        step_time=step_time,
        step_length=step_length,
        cadence=60.0 / step_time if step_t.size else np.nan,
        distance=distance,
        duration=duration,
        n_strides=int(st.size),
        distance_total=float(x[-1] - x[0]),
        duration_total=float(t[-1] - t[0]),
    )
