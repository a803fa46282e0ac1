"""Tests of neuromech.gait (gait signal processing), neuromech.measures (the paper's measures) and
neuromech.reference_data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from neuromech import gait, measures
from neuromech.reference_data import DATASETS, load_reference

DT = 0.001


def _grid(t_end: float) -> np.ndarray:
    return np.arange(int(round(t_end / DT)) + 1) * DT


# ----------------------------------------------------------------------------- events

# one stance of a foot, times relative to heel strike (s) and forces (N); piecewise linear
HEEL_KNOTS = ([0.0, 0.04, 0.35, 0.40], [0.0, 600.0, 600.0, 0.0])
BALL_KNOTS = ([0.06, 0.12, 0.62, 0.66], [0.0, 600.0, 600.0, 0.0])
THR = 30.0
# expected crossing offsets from the start of the contact, computed by hand:
HS_OFF = 0.04 * THR / 600.0                   # heel force reaches 30 N
FF_OFF = 0.06 + 0.06 * THR / 600.0            # ball force reaches 30 N (heel already loaded)
TO_OFF = 0.62 + 0.04 * (600.0 - THR) / 600.0  # ball force drops to 30 N (heel unloaded)


def _leg_force(t, contact_starts, knots):
    f = np.zeros_like(t)
    for c in contact_starts:
        f += np.interp(t - c, knots[0], knots[1], left=0.0, right=0.0)
    return f


def test_detect_events_two_legs_known_times():
    t = _grid(3.4)
    T = 1.1
    right = 0.1 + T * np.arange(4)                # contacts start at 0.1, 1.2, 2.3 (3.4 is the end)
    left = right - 0.55                           # left contact already under way at t = 0
    ev_r = gait.detect_events(t, _leg_force(t, right, HEEL_KNOTS), _leg_force(t, right, BALL_KNOTS), THR)
    ev_l = gait.detect_events(t, _leg_force(t, left, HEEL_KNOTS), _leg_force(t, left, BALL_KNOTS), THR)

    np.testing.assert_allclose(ev_r.heel_strike, right[:3] + HS_OFF, atol=1e-9)
    np.testing.assert_allclose(ev_r.foot_flat, right[:3] + FF_OFF, atol=1e-9)
    np.testing.assert_allclose(ev_r.toe_off, right[:3] + TO_OFF, atol=1e-9)

    # left: the contact running at t = 0 gives a toe-off but no heel strike
    np.testing.assert_allclose(ev_l.heel_strike, left[1:4] + HS_OFF, atol=1e-9)
    np.testing.assert_allclose(ev_l.foot_flat, left[1:4] + FF_OFF, atol=1e-9)
    np.testing.assert_allclose(ev_l.toe_off, left[:3] + TO_OFF, atol=1e-9)  # last one after t_end

    # stance ~ 60 % of the cycle, double support on both ends
    stance = ev_r.toe_off - ev_r.heel_strike
    np.testing.assert_allclose(stance / T, (TO_OFF - HS_OFF) / T)
    assert 0.55 < stance[0] / T < 0.65


def test_detect_events_flat_landing_and_no_flat():
    t = _grid(1.0)
    # both points land together: the total (2 x each) crosses 50 N first, both loaded later
    both = np.interp(t, [0.2, 0.3, 0.6, 0.7], [0, 500, 500, 0])
    ev = gait.detect_events(t, both, both, 50.0)
    np.testing.assert_allclose(ev.heel_strike, [0.2 + 0.1 * 25 / 500], atol=1e-9)
    np.testing.assert_allclose(ev.foot_flat, [0.2 + 0.1 * 50 / 500], atol=1e-9)
    np.testing.assert_allclose(ev.toe_off, [0.6 + 0.1 * (500 - 25) / 500], atol=1e-9)
    # heel only (ball never loaded): no foot-flat
    ev = gait.detect_events(t, both, np.zeros_like(t), 50.0)
    assert ev.heel_strike.size == 1 and np.isnan(ev.foot_flat[0])
    # a heel-only contact followed by a flat one: the later foot-flat is not borrowed
    heel = both + np.interp(t, [0.8, 0.85, 0.95, 0.99], [0, 400, 400, 0])
    ball = np.interp(t, [0.86, 0.9, 0.93, 0.97], [0, 400, 400, 0])
    ev = gait.detect_events(t, heel, ball, 50.0)
    assert ev.heel_strike.size == 2 and np.isnan(ev.foot_flat[0])
    np.testing.assert_allclose(ev.foot_flat[1], 0.86 + 0.04 * 50 / 400, atol=1e-9)


# ----------------------------------------------------------------------------- cycles


def test_segment_and_normalize_cycles():
    t = _grid(4.0)
    hs = np.array([0.3, 1.4, 2.5, 3.6])
    amp = np.interp(t, hs, [1.0, 2.0, 3.0, 3.0])  # amplitude ramps between strides
    phase = np.interp(t, hs, [0.0, 1.0, 2.0, 3.0])
    x = np.sin(2 * np.pi * phase)
    segs = gait.segment_strides(t, x, hs)
    assert len(segs) == 3
    assert segs[0][0][0] >= 0.3 and segs[0][0][-1] <= 1.4

    cyc = gait.normalize_cycle(t, x, 0.3, 1.4)
    assert cyc.shape == (101,)
    np.testing.assert_allclose(cyc, np.sin(2 * np.pi * np.linspace(0, 1, 101)), atol=1e-5)

    # 2-D signal and mean/sd over strides with per-stride constant amplitude
    amp_c = np.array([1.0, 2.0, 4.0])
    y = np.zeros_like(t)
    for k in range(3):
        m = (t >= hs[k]) & (t <= hs[k + 1])
        y[m] = amp_c[k] * np.sin(2 * np.pi * (phase[m] - k))
    st = gait.cycle_mean_sd(t, np.column_stack([y, amp]), hs)
    assert st.cycles.shape == (3, 101, 2)
    s = np.sin(2 * np.pi * st.pct / 100)
    np.testing.assert_allclose(st.mean[:, 0], amp_c.mean() * s, atol=1e-4)
    np.testing.assert_allclose(st.sd[:, 0], amp_c.std(ddof=1) * np.abs(s), atol=1e-4)


# ----------------------------------------------------------------------------- eq. (14)

PCT = np.linspace(0.0, 100.0, 101)


def _shape(p):
    """A non-symmetric cyclic test signal (p in %): -x is not a shifted copy of x."""
    w = 2 * np.pi * np.asarray(p) / 100.0
    return np.sin(w) + 0.6 * np.sin(2 * w + 0.7) + 0.3 * np.cos(3 * w)


def test_max_cross_correlation_shifted_copy_is_one():
    ref = _shape(PCT)
    model = _shape(PCT - 7.0)  # model pattern 7 % later than the reference
    r, lag = gait.max_cross_correlation(model, ref, max_lag_pct=10, return_lag=True)
    assert r == pytest.approx(1.0, abs=1e-12)
    assert lag == pytest.approx(7.0)
    # outside the lag window the shift cannot be recovered
    assert gait.max_cross_correlation(model, ref, max_lag_pct=3) < 0.99


def test_max_cross_correlation_negative_copy():
    x = _shape(PCT)
    assert gait.max_cross_correlation(-x, x, max_lag_pct=0) == pytest.approx(-1.0, abs=1e-12)
    # over all cyclic lags: analytic correlation of -x with x shifted by s (fraction of the
    # cycle) for harmonic amplitudes 1, 0.6, 0.3 is -(cos 2πs + .36 cos 4πs + .09 cos 6πs)/1.45
    s = np.arange(100) / 100.0
    w = 2 * np.pi * s
    expected = np.max(-(np.cos(w) + 0.36 * np.cos(2 * w) + 0.09 * np.cos(3 * w)) / 1.45)
    assert expected == pytest.approx(0.73 / 1.45)  # at half a cycle
    got = gait.max_cross_correlation(-x, x, max_lag_pct=None)
    assert got == pytest.approx(expected, abs=1e-12)
    assert got < 0.9


def test_max_cross_correlation_noise_below_one():
    rng = np.random.default_rng(0)
    x = _shape(PCT)
    noisy = x + 0.2 * rng.standard_normal(x.size)
    r = gait.max_cross_correlation(noisy, x)
    assert 0.8 < r < 0.999
    assert np.isnan(gait.max_cross_correlation(np.ones(101), x))


def _fourier_resample(x, n_out):
    """Trigonometric (FFT) interpolation of one period sampled without its end point."""
    X = np.fft.rfft(x)
    n = x.size
    Y = np.zeros(n_out // 2 + 1, dtype=complex)
    m = min(X.size, Y.size)
    Y[:m] = X[:m]
    if n % 2 == 0 and m == n // 2 + 1:
        Y[m - 1] *= 0.5  # split the Nyquist term of the shorter series
    return np.fft.irfft(Y, n_out) * n_out / n


@pytest.mark.parametrize("quantity", ["hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg",
                                      "grf_vertical_bw", "grf_anterior_bw"])
def test_winter_against_itself_on_other_grid(quantity):
    w = load_reference("winter1991_normal_cadence")
    x = w.mean[quantity]                       # 0-98 %, 2 % steps
    fine = _fourier_resample(x, 100)           # 0-99 %, 1 % steps (Dorschky grid)
    np.testing.assert_allclose(fine[::2], x, atol=1e-9)  # passes through the 2 % samples
    linear = np.interp(np.arange(100.0), w.gait_cycle_pct, x, period=100.0)
    assert np.max(np.abs(fine - linear)) > 1e-3 * np.ptp(x)  # but is not the linear resampling
    r1 = gait.max_cross_correlation(fine, x, model_pct=np.arange(100.0), reference_pct=w.gait_cycle_pct)
    r2 = gait.max_cross_correlation(x, fine, model_pct=w.gait_cycle_pct, reference_pct=np.arange(100.0))
    # onto the model's 0-100 % grid with the duplicated end point
    fine101 = np.append(fine, fine[0])
    r3 = gait.max_cross_correlation(fine101, x, reference_pct=w.gait_cycle_pct)
    for r in (r1, r2, r3):
        assert 0.999 < r <= 1.0 + 1e-12


def test_cross_correlation_rejects_bad_grid():
    with pytest.raises(ValueError):
        gait.max_cross_correlation(np.arange(5.0), np.arange(5.0), model_pct=[0, 1, 3, 7, 20])


# ----------------------------------------------------------------------------- gait summary


def test_gait_summary_synthetic():
    t = _grid(12.0)
    v, T = 1.3, 1.1
    x = 5.0 + v * t + 0.02 * np.sin(2 * np.pi * t / (T / 2))  # bob at step frequency
    hs_r = 0.2 + T * np.arange(10)
    hs_l = hs_r + T / 2
    gs = gait.gait_summary(t, x, hs_r, hs_l)
    assert gs.speed == pytest.approx(v, rel=1e-9)
    assert gs.stride_time == pytest.approx(T)
    assert gs.stride_time_sd == pytest.approx(0.0, abs=1e-9)
    assert gs.stride_length == pytest.approx(v * T, rel=1e-9)
    assert gs.step_length == pytest.approx(v * T / 2, rel=1e-9)
    assert gs.step_time == pytest.approx(T / 2)
    assert gs.cadence == pytest.approx(120 / T)
    assert gs.n_strides == 18
    assert gs.distance == pytest.approx(v * (hs_l[-1] - hs_r[0]), rel=1e-9)
    assert gs.distance_total == pytest.approx(v * 12.0 + 0.02 * np.sin(2 * np.pi * 12.0 / (T / 2)), abs=1e-9)


# ----------------------------------------------------------------------------- work


def test_energy_transfer_constant_power():
    t = _grid(3.5)
    M, g, L, P, T = 70.0, 9.81, 0.9, 5.0, 1.1
    hs = 0.1 + T * np.arange(3)
    res = measures.energy_transfer(t, {"khp": np.full_like(t, P), "akp": np.full_like(t, -2 * P)},
                             M * g, L, hs)
    assert res.normalized["khp"] == pytest.approx(P * T / (M * g * L), rel=1e-12)
    assert res.normalized["akp"] == pytest.approx(-2 * P * T / (M * g * L), rel=1e-12)
    assert res.work_J["khp"] == pytest.approx(P * T, rel=1e-12)
    assert res.per_cycle["khp"].shape == (2,)
    # explicit (start, end) pairs, a cycle not aligned with the samples
    res = measures.energy_transfer(t, {"u": np.full_like(t, P)}, M * g, L, [[0.1234, 0.1234 + T]])
    assert res.normalized["u"] == pytest.approx(P * T / (M * g * L), rel=1e-12)


def test_cycle_work_sinusoid():
    t = _grid(3.5)
    T, A = 1.1, 40.0
    hs = 0.1 + T * np.arange(3)
    ph = 2 * np.pi * (t - hs[0]) / T
    p_sol = A * np.sin(ph)                          # zero net work
    p_hip = 10.0 + A * np.sin(ph)                   # net 10 W
    pos, neg, net = gait.cycle_work(t, p_sol, hs)
    assert pos == pytest.approx(A * T / np.pi, rel=1e-5)
    assert neg == pytest.approx(-A * T / np.pi, rel=1e-5)
    assert net == pytest.approx(0.0, abs=1e-9)
    # positive part of 10 + A sin(ph): A sin > -10 on an arc; integrate on a fine grid
    s = np.linspace(0, 2 * np.pi, 2_000_001)
    pos_hip = np.trapezoid(np.clip(10.0 + A * np.sin(s), 0, None), s) * T / (2 * np.pi)
    pos, neg, net = gait.cycle_work(t, p_hip, hs)
    assert pos == pytest.approx(pos_hip, rel=1e-5)
    assert net == pytest.approx(10.0 * T, rel=1e-6)
    parts = gait.cycle_integrals(t, p_hip, hs)      # one (W+, W-) row per cycle
    assert parts.shape == (2, 2)
    np.testing.assert_allclose(parts.mean(axis=0), [pos, neg], rtol=1e-12)


def test_efficiencies():
    e = measures.efficiencies(1000.0, joint_work_pos=120.0, joint_work_neg=-80.0, ce_work_pos=50.0,
                        com_work_pos=30.0, com_work_neg=-25.0)
    assert e["eta19"] == pytest.approx(0.03)
    assert e["eta19_pos_neg"] == pytest.approx(0.055)
    assert e["eta_joint_pos"] == pytest.approx(0.12)
    assert e["eta20"] == pytest.approx(0.20)
    assert e["eta21"] == pytest.approx(0.05)
    assert set(measures.efficiencies(10.0, ce_work_pos=1.0)) == {"eta21"}


def test_feedback_contributions():
    t = _grid(1.0)
    stance = t < 0.6
    f = np.where(stance, 0.6, 5.0)      # large swing values must be ignored
    v = np.where(stance, -0.3, 0.0)     # sign does not matter
    ln = np.where(stance, 0.1, 0.0)
    c = measures.feedback_contributions(f, v, ln, t=t, stance=stance)
    assert c["force"] == pytest.approx(0.6)
    assert c["velocity"] == pytest.approx(0.3)
    assert c["length"] == pytest.approx(0.1)
    assert c["peak_force"] == pytest.approx(0.6)
    assert c["force"] + c["velocity"] + c["length"] == pytest.approx(1.0)


# ----------------------------------------------------------------------------- eqs. (16)-(18)


def test_percent_recovery_pendulum_and_in_phase():
    ph = np.linspace(0.0, 2 * np.pi, 201)
    A = 30.0
    e_p = 700.0 + A * np.cos(ph)
    e_k = 50.0 + A * (1.0 - np.cos(ph))       # exactly out of phase, equal amplitude
    assert measures.percent_recovery(e_p, e_k) == pytest.approx(100.0, abs=1e-9)
    assert measures.percent_recovery(e_p, 50.0 + 0.5 * A * np.cos(ph)) == pytest.approx(0.0, abs=1e-9)
    # partial: E_k amplitude A/2 out of phase -> W_p = 2A, W_k = A, W_tot = A -> 2/3
    assert measures.percent_recovery(e_p, 50.0 - 0.5 * A * np.cos(ph)) == pytest.approx(200.0 / 3.0, rel=1e-9)


def test_percent_recovery_with_elastic():
    ph = np.linspace(0.0, 2 * np.pi, 201)
    e_p, e_k = np.cos(ph), -np.cos(ph)      # constant potential + kinetic
    e_el = 1.0 + np.cos(ph)
    # eq. (18): curves E_p + E_k (flat) and E_el -> nothing recovered
    assert measures.percent_recovery(e_p, e_k, e_el) == pytest.approx(0.0, abs=1e-9)
    # three separate components: W_p = W_k = W_el = 2, W_tot = 2 -> 4/6
    assert measures.percent_recovery(e_p, e_k, e_el, mode="separate") == pytest.approx(400.0 / 6.0)
    # elastic energy exactly mirroring potential + kinetic -> 100 %
    e_pk = 2.0 * np.cos(ph)
    assert measures.percent_recovery(e_pk, np.zeros_like(ph), 3.0 - e_pk) == pytest.approx(100.0, abs=1e-9)


def test_whole_body_energies_koenig():
    rng = np.random.default_rng(1)
    n, s = 50, 7
    m = rng.uniform(1.0, 50.0, s)
    rg = rng.uniform(0.05, 0.4, s)
    pos = rng.normal(size=(n, s, 2)) + np.array([0.0, 1.0])
    vel = rng.normal(size=(n, s, 2))
    om = rng.normal(size=(n, s))
    k = np.array([1000.0, 20.0])
    d = rng.normal(scale=0.05, size=(n, 2))
    e = measures.whole_body_energies(m, pos, vel, om, radius_of_gyration=rg, spring_stiffness=k,
                               spring_deflection=d)
    expect_k = 0.5 * np.einsum("i,nij->n", m, vel**2) + 0.5 * np.einsum("i,ni->n", m * rg**2, om**2)
    np.testing.assert_allclose(e.kinetic, expect_k, rtol=1e-12)
    np.testing.assert_allclose(e.kinetic_com + e.kinetic_relative + e.kinetic_rotational, e.kinetic)
    np.testing.assert_allclose(e.potential, 9.81 * np.einsum("i,ni->n", m, pos[:, :, 1]), rtol=1e-12)
    np.testing.assert_allclose(e.elastic, 0.5 * (k * d**2).sum(axis=1), rtol=1e-12)
    np.testing.assert_allclose(e.total, e.potential + e.kinetic + e.elastic)
    np.testing.assert_allclose(e.com_speed, np.linalg.norm(np.einsum("i,nij->nj", m, vel) / m.sum(), axis=1))
    # inertia instead of radius of gyration gives the same result
    e2 = measures.whole_body_energies(m, pos, vel, om, inertia=m * rg**2)
    np.testing.assert_allclose(e2.kinetic, e.kinetic)
    with pytest.raises(ValueError):
        measures.whole_body_energies(m, pos, vel, om)


def test_whole_body_energies_differentiates_positions():
    t = np.linspace(0.0, 1.0, 1001)
    m = np.array([2.0, 3.0])
    pos = np.zeros((t.size, 2, 2))
    pos[:, 0, 0] = 1.5 * t            # 1.5 m/s
    pos[:, 1, 0] = 1.5 * t
    pos[:, :, 1] = 1.0
    e = measures.whole_body_energies(m, pos, None, np.zeros((t.size, 2)), inertia=[0.1, 0.1], t=t)
    np.testing.assert_allclose(e.kinetic, 0.5 * 5.0 * 1.5**2)
    np.testing.assert_allclose(e.kinetic_relative, 0.0, atol=1e-20)
    np.testing.assert_allclose(e.potential, 5.0 * 9.81 * 1.0)


# ----------------------------------------------------------------------------- reference data


def test_winter_reference():
    w = load_reference("winter1991_normal_cadence")
    assert w.gait_cycle_pct.size == 50
    np.testing.assert_allclose(w.gait_cycle_pct, np.arange(0, 100, 2))
    knee = w.mean["knee_flexion_deg"]
    i = int(np.argmax(knee))
    assert 60.0 <= w.gait_cycle_pct[i] <= 76.0      # swing-phase flexion peak (72 %)
    assert 55.0 < knee[i] < 70.0                    # ~65 deg, positive = flexion
    assert knee[(w.gait_cycle_pct > 5) & (w.gait_cycle_pct < 25)].max() > 10  # stance flexion
    assert w.model_sign["knee_flexion_deg"] == 1
    assert w.model_sign["grf_vertical_bw"] == 1
    assert w.units["knee_flexion_deg"] == "deg"
    np.testing.assert_allclose(w.model_mean("knee_flexion_deg", radians=True), np.deg2rad(knee))
    vert = w.mean["grf_vertical_bw"]
    assert 1.0 < vert.max() < 1.3 and vert[w.gait_cycle_pct > 66].max() < 0.05  # swing: no load
    assert w.summary["walking_speed_m_per_s"][0] == pytest.approx(1.325)
    assert w.summary["stride_time_s"][:2] == pytest.approx((1.1396, 0.05))
    assert all(v.size == 50 for v in (*w.mean.values(), *w.sd.values()))


def test_dorschky_reference_signs():
    d = load_reference("dorschky2019")
    assert d.name == "dorschky2019_p01_walking"
    assert d.gait_cycle_pct.size == 100
    np.testing.assert_allclose(d.gait_cycle_pct, np.arange(100.0))
    for q in ("hip_extensor_moment_Nm", "knee_extensor_moment_Nm_per_kg", "ankle_plantarflexor_moment_Nm"):
        assert d.model_sign[q] == -1
        np.testing.assert_allclose(d.model_mean(q), -d.mean[q])
    # push-off: large plantarflexor (extensor-positive) moment in late stance, i.e. negative model tau
    ank = d.mean["ankle_plantarflexor_moment_Nm_per_kg"]
    late = (d.gait_cycle_pct > 40) & (d.gait_cycle_pct < 55)
    assert ank[late].max() > 1.0
    assert d.model_mean("ankle_plantarflexor_moment_Nm_per_kg")[late].min() < -1.0
    assert d.model_sign["grf_anterior_bw"] == 1 and d.model_sign["hip_flexion_deg"] == 1
    assert np.all(np.isnan(d.sd["grf_vertical_N_per_kg"]))
    np.testing.assert_allclose(d.mean["grf_vertical_N_per_kg"], 9.81 * d.mean["grf_vertical_bw"], atol=1e-4)
    assert d.summary["body_mass_kg"][0] == pytest.approx(73.0)
    assert d.summary["sex"][0] == "male"
    # the two data sets agree in shape (different people and labs)
    w = load_reference("winter")
    for q in ("hip_flexion_deg", "knee_flexion_deg", "grf_vertical_bw"):
        r = gait.max_cross_correlation(d.mean[q], w.mean[q], model_pct=d.gait_cycle_pct,
                                     reference_pct=w.gait_cycle_pct)
        assert r > 0.95


def test_unknown_reference():
    with pytest.raises(KeyError):
        load_reference("nope")


SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"


@pytest.mark.skipif(not SHARED.is_dir(), reason="shared/data not present")
@pytest.mark.parametrize("name", sorted(DATASETS))
def test_package_data_matches_shared_copy(name):
    folder, *csvs = DATASETS[name]
    pkg = Path(__file__).resolve().parents[1] / "neuromech" / "data" / folder
    for f in csvs:
        assert (pkg / f).read_bytes() == (SHARED / folder / f).read_bytes()


def test_detect_events_min_swing_merges_bounces_into_one_contact():
    t = np.arange(0.0, 2.0, 0.001)
    load = ((t > 0.2) & (t < 0.8)) | ((t > 0.82) & (t < 0.9)) | (t > 1.4)  # a 20 ms bounce at 0.8 s
    fy = 500.0 * load.astype(float)
    raw = gait.detect_events(t, fy, fy, 10.0)
    merged = gait.detect_events(t, fy, fy, 10.0, min_swing=0.1)
    assert len(raw.heel_strike) == 3 and len(raw.toe_off) == 2
    np.testing.assert_allclose(merged.heel_strike, [0.2, 1.4], atol=2e-3)
    np.testing.assert_allclose(merged.toe_off, [0.9], atol=2e-3)


def test_analysed_strides_skip_the_first_two_heel_strikes_from_five_on():
    from neuromech.metrics import analysed_strides

    hs = np.arange(8) * 1.1
    for n in range(5):
        np.testing.assert_array_equal(analysed_strides(hs[:n]), hs[:n])
    for n in range(5, 9):
        np.testing.assert_array_equal(analysed_strides(hs[:n]), hs[2:n])


def test_speed_after_is_the_mean_speed_from_the_first_sample_after_the_time():
    from types import SimpleNamespace

    from neuromech.metrics import speed_after

    t = np.linspace(0.0, 10.0, 1001)
    x = 1.2 * t + np.where(t < 4.0, 0.0, 0.3 * (t - 4.0))       # 1.2 m/s, then 1.5 m/s from 4 s
    res = SimpleNamespace(t=t, x=lambda name: {"x": x}[name])
    assert speed_after(res, 4.0) == pytest.approx(1.5)
    assert speed_after(res, 0.0) == pytest.approx((1.2 * 10 + 0.3 * 6) / 10)
    with pytest.raises(ValueError, match="fewer than two samples"):
        speed_after(res, 10.0)
