"""Table IV stiffness re-optimisation (optim.stiffness): closed-form and oracle cases on
synthetic units, the isometric point (feasible, never beaten from above), release between
samples, records of several strides against their mean, smoothing error, failure reporting,
input errors, extraction from a simulation record and from a real participant's walk."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from optim.stiffness import (
    CLUTCH_UNITS,
    DEFECT_TOL,
    FEAS_TOL,
    MAX_ITER,
    SMOOTH_EPS,
    UnitCycle,
    cycles_from_simulation,
    episodes,
    fv_smooth,
    isometric_energy,
    isometric_point,
    markdown,
    power_smooth,
    reoptimise_unit,
    stiffness_table,
    table_from_simulation,
    unit_cycle_from_params,
)

T, N = 1.1, 101  # cycle duration (s), samples 0..100 %
K0, FMAX, LOPT, VMAX = 60000.0, 6000.0, 0.08, 12.0  # KE-like unit (Geyer's VAS F_max, l_opt)
S = np.linspace(0.0, 1.0, N)
#: the smoothed f_V(0) (~1 + (19.4 - 6) eps / 2): an isometric fibre needs that much less activation
FV0 = float(ca.DM(fv_smooth(0.0)))
#: the smoothed cost of the isometric point over E_iso: phi_smooth(0) / (phi(0) f_V,smooth(0))
ISO_RATIO = float(ca.DM(power_smooth(1.0, 0.0))) / (0.07 * FV0)


def spring_cycle(peak=2500.0, engaged=0.35, k0=K0, name="KE"):
    """A force bump over the first ``engaged`` of the cycle that the spring k0 reproduces with a
    fibre locked at the engagement length; the unit, slack, lengthens and returns in swing."""
    bump = np.where(S < engaged, np.sin(np.pi * S / engaged) ** 2, 0.0)
    force = peak * bump
    swing = np.where(S > engaged, 0.03 * np.sin(np.pi * (S - engaged) / (1 - engaged)) ** 2, 0.0)
    return UnitCycle(name, force / k0 + swing, force, T, k0, FMAX, LOPT, VMAX)


def always_loaded_cycle(k0=K0):
    """A force that never drops to zero (asymmetric rise and fall), reproduced by spring k0."""
    force = 300.0 + 2000.0 * np.sin(np.pi * S) ** 2 * (1.0 + 0.5 * np.sin(2 * np.pi * S))
    return UnitCycle("KE", force / k0, force, T, k0, FMAX, LOPT, VMAX)


def release_cycle(speed, f_max=1500.0, l_opt=0.05, peak=0.25):
    """An AKP-like unit (v_max l_opt = 0.6 m/s) whose length is a sinusoid about its lock, two
    periods per cycle: the spring k0 max(0, dl) is engaged twice and released while the unit
    still shortens at ``speed`` m/s, with engagement and release between samples (0.37 of a
    sample before 0 %, 50 %, 100 %).  Peak force ``peak`` F_max."""
    amp = speed * T / (4 * np.pi)
    k0 = peak * f_max / amp
    dl = amp * np.sin(4 * np.pi * (S - 0.37 / (N - 1)))
    dl[-1] = dl[0]
    force = k0 * np.maximum(dl, 0.0)
    force[-1] = force[0]
    return UnitCycle("AKP", dl, force, T, k0, f_max, l_opt, VMAX)


def strides_record(jitter=(0.0, 0.012, -0.015, 0.006, -0.004), locks_mm=(0.0, 4.0, -3.0, 6.0, 1.0), dt=0.005):
    """A clutch over five strides of 1.1 s, as the walker records it: in stride j the unit,
    whose length is a sine about the lock ``locks_mm[j]``, engages at (0.2 + jitter[j]) of the
    stride and is released 0.3 of a stride later while still shortening at 0.34 m/s; force
    k0 max(0, dl - lock), the lock recorded.  Returns the record (periodic=False) and the mean of
    its strides taken as the old extraction did (force and length averaged separately)."""
    per = int(round(T / dt))
    tau = np.arange(per) * dt / T  # phase in each stride
    amp, width = 0.036, 0.3
    dls, fs, lks = [], [], []
    for jit, lock in zip(jitter, np.asarray(locks_mm) * 1e-3):
        z = (tau - 0.2 - jit) / width
        wave = np.where((z > -0.25) & (z < 1.25), np.sin(np.pi * z), -np.sin(np.pi / 4))
        dls.append(lock + amp * wave)
        fs.append(K0 * amp * np.where((z > 0) & (z < 1), np.sin(np.pi * z), 0.0))
        lks.append(np.full(per, lock))
    rec = UnitCycle("KE", np.concatenate(dls + [dls[0][:1]]), np.concatenate(fs + [fs[0][:1]]),
                    len(jitter) * T, K0, FMAX, LOPT, VMAX, lock=np.concatenate(lks + [lks[0][:1]]),
                    strides=len(jitter), periodic=False)
    mean_dl, mean_f = np.mean(dls, axis=0), np.mean(fs, axis=0)
    mean = UnitCycle("KE", np.r_[mean_dl, mean_dl[0]], np.r_[mean_f, mean_f[0]], T, K0, FMAX, LOPT, VMAX)
    return rec, mean


# ----------------------------------------------------------------------------- closed form


def test_spring_force_with_given_stiffness_is_isometric_at_l_opt():
    """Stiffness held at the spring that reproduces the force: the optimum is known in closed
    form -- fibre locked at l_opt (f_L = 1), zero fibre velocity while loaded, activation F/F_max,
    energy = the isometric clutch's."""
    cy = spring_cycle()
    r = reoptimise_unit(cy, fix_k=True)
    assert r.success, r.status
    assert r.status == "Solve_Succeeded"
    assert r.stiffness_ratio == pytest.approx(1.0, abs=1e-12)
    assert [s["side"] for s in r.sides] == ["k = k_given"] and r.ridge is None and r.defect is None
    n = N - 1
    f = cy.force[:-1]
    loaded = f >= 1e-6 * FMAX
    assert np.max(np.abs(r.fibre_velocity[loaded])) / (VMAX * LOPT) < 1e-9
    assert r.max_speed_norm < 1e-9
    assert np.all(np.isnan(r.fibre_length[~loaded]))  # the slack fibre is free: no value
    assert np.allclose(r.fibre_length[loaded], LOPT, rtol=1e-4)  # f_L is flat to third order at l_opt
    assert np.allclose(r.activation[loaded], f[loaded] / FMAX / FV0, rtol=1e-4)
    assert np.all(r.activation[~loaded] == 0.0)
    assert r.energy_exact_J == pytest.approx(r.energy_iso_J, rel=1e-9)
    # smoothing raises f_V(0) by (19.4 - 6) eps / 2, so the smoothed energy is that much lower
    assert r.smoothing_change == pytest.approx((19.4 - 6.0) * SMOOTH_EPS / 2, rel=0.02)
    assert r.cot_ratio == pytest.approx(ISO_RATIO, rel=1e-9)
    assert r.iso_cot_ratio == pytest.approx(ISO_RATIO, rel=1e-12)
    assert r.energy_iso_J == pytest.approx(0.07 * VMAX * LOPT * T / n * f.sum(), rel=1e-12)


def test_spring_force_free_stiffness_is_not_isometric_but_matches_reduced_oracle():
    """Stiffness free: the isometric point is feasible but is a ridge of the cost (lengthening is
    cheaper than shortening; module doc), so the optimum is another k at lower cost.  With the
    force never zero, the fibre is determined by (k, offset): the NLP must agree with a direct
    two-variable minimisation of the same discretised energy (activation eliminated; fibre
    velocity the central difference on the closed ring of samples)."""
    scipy_opt = pytest.importorskip("scipy.optimize")
    cy = always_loaded_cycle()
    r = reoptimise_unit(cy)
    assert r.success, r.status
    assert r.episodes == 1 and r.iso_violation < FEAS_TOL
    n = N - 1
    h = T / n
    dl, f = cy.length_change[:-1] / LOPT, cy.force[:-1] / FMAX
    kref = K0 * LOPT / FMAX
    kap, c = ca.SX.sym("kap"), ca.SX.sym("c")
    lam = dl + c - f / (kap * kref)
    lam_p = ca.vertcat(lam[n - 1], lam[: n - 1])
    lam_n = ca.vertcat(lam[1:], lam[0])
    u = (lam_n - lam_p) / (2 * h * VMAX)
    from neuromech.muscle import force_length

    a = f / (force_length(lam) * fv_smooth(u))
    cost = ca.Function("J", [kap, c], [ca.sum1(power_smooth(a, u)) / (0.07 * f.sum())])
    grid = [(float(cost(kk, cc)), kk, cc) for kk in np.linspace(0.6, 1.8, 61) for cc in np.linspace(0.9, 1.1, 41)]
    _, kk, cc = min(grid)
    best = scipy_opt.minimize(lambda z: float(cost(z[0], z[1])), [kk, cc], method="Nelder-Mead",
                              options={"xatol": 1e-9, "fatol": 1e-13, "maxiter": 4000})
    assert r.stiffness_ratio == pytest.approx(best.x[0], rel=2e-3)
    assert r.cot_ratio == pytest.approx(best.fun, rel=1e-6)
    assert r.cot_ratio < 1.0  # cheaper than the isometric clutch
    assert abs(r.stiffness_ratio - 1.0) > 0.01  # ... at a different stiffness


def test_isometric_stiffness_is_a_ridge_with_the_closed_form_slope():
    """Holding k slightly off k0 on either side, the energy drops by the first-order amount of
    the module doc, (2.63 - 1.70) |1/k0 - 1/k| F_peak^2 / 2 (exact curves; lengthening under a
    rising force is cheaper than the shortening under the falling force costs)."""
    cy = spring_cycle()
    for kappa in (0.998, 1.002):
        r = reoptimise_unit(dataclasses.replace(cy, k_given=kappa * K0), fix_k=True)
        assert r.success, r.status
        predicted = -(2.63 - 1.70) * abs(1 / K0 - 1 / (kappa * K0)) * 2500.0**2 / 2
        assert r.energy_exact_J - r.energy_iso_J == pytest.approx(predicted, rel=0.15)


def test_both_sides_solved_from_the_isometric_point_and_a_symmetric_bump_is_a_ridge():
    """One solve with k <= k_given and one with k >= k_given, both from the isometric point: the
    cheaper is kept, neither is above the isometric point, and for a bump symmetric in time the
    two minima cost the same within 0.1 %: the result says it is a ridge."""
    r = reoptimise_unit(spring_cycle())
    assert [s["side"] for s in r.sides] == ["k <= k_given", "k >= k_given"]
    assert all(s["success"] for s in r.sides)
    lo, hi = r.sides
    assert lo["stiffness_ratio"] < 1.0 - 1e-3 and hi["stiffness_ratio"] > 1.0 + 1e-3  # a minimum on each side
    assert r.cot_ratio == pytest.approx(min(s["cot_ratio"] for s in r.sides), rel=1e-12)
    assert all(s["cot_ratio"] <= r.iso_cot_ratio + 1e-12 for s in r.sides)
    assert r.side_gap == pytest.approx(max(s["cot_ratio"] for s in r.sides) / r.cot_ratio - 1.0)
    assert r.side_gap < 1e-3 and r.ridge is True and r.defect is None
    assert r.iterations == sum(s["iterations"] for s in r.sides)
    assert "| yes |" in markdown([r])


def test_asymmetric_force_is_no_ridge():
    """The asymmetric always-loaded force: the two sides' minima differ by more than 0.1 %, so
    the side of the kept one is a finding."""
    r = reoptimise_unit(always_loaded_cycle())
    assert r.success and r.side_gap > 1e-3 and r.ridge is False
    assert "| no |" in markdown([r])


# ----------------------------------------------------------------------------- release and strides


@pytest.mark.parametrize("speed", [0.33, 0.49, 0.66, 0.9])
def test_release_between_samples_while_shortening_keeps_the_isometric_point(speed):
    """Spring data whose unit still shortens when its tendon goes slack, between samples (0.9 m/s
    is beyond the fibre's v_max l_opt = 0.6 m/s).  The slack sample after release has a negative
    stretch; the fibre need not follow the unit there, so the isometric point is feasible, the
    fixed-stiffness solve returns it (ratio 1 within 0.002; the exact energy is E_iso) and the
    free one is no dearer (the old formulation, stretch = 0 at that sample, gave 1.015 / 1.031 /
    1.066 for the first three with the stiffness fixed)."""
    cy = release_cycle(speed)
    assert speed * 0.999 < np.max(-np.diff(cy.length_change)) / (T / (N - 1)) < speed  # shortening at release
    iso = isometric_point(cy)
    assert iso["episodes"] == 2 and iso["violation"] < 1e-12
    assert iso["cot_ratio"] == pytest.approx(ISO_RATIO, rel=1e-9)
    fixed = reoptimise_unit(cy, fix_k=True)
    assert fixed.success, fixed.status
    assert fixed.cot_ratio == pytest.approx(1.0, abs=2e-3)
    assert fixed.energy_exact_J == pytest.approx(fixed.energy_iso_J, rel=1e-6)
    free = reoptimise_unit(cy)
    assert free.success, free.status
    assert free.cot_ratio <= 1.0 + DEFECT_TOL and free.defect is None


def test_record_of_strides_is_spring_consistent_where_their_mean_is_not():
    """Five strides of one clutch whose engagement times jitter by up to 1.5 % of the stride and
    whose locks differ by up to 9 mm.  Each episode, taken in its own lock-relative coordinate,
    lies on the spring line: the isometric point of the record is feasible and the solves stay at
    or below it.  The mean cycle of the same strides (force and length averaged separately) has
    low-force shoulders no fixed fibre produces: its isometric point violates the tendon."""
    rec, mean = strides_record()
    assert len(episodes(rec)) == 5
    iso = isometric_point(rec)
    assert iso["violation"] < 1e-12 and iso["cot_ratio"] == pytest.approx(ISO_RATIO, rel=1e-9)
    assert isometric_energy(rec) == pytest.approx(isometric_energy(mean), rel=1e-9)  # per stride, same force
    assert isometric_point(mean)["violation"] > 1e-3
    r = reoptimise_unit(rec)
    assert r.success, r.status
    assert r.iso_violation < 1e-12 and r.cot_ratio <= 1.0 + DEFECT_TOL and r.defect is None
    fixed = reoptimise_unit(rec, fix_k=True)
    assert fixed.cot_ratio == pytest.approx(1.0, abs=2e-3)
    # one common frame for all strides instead: the walker's own fibre is off l_opt where the
    # locks differ, so the isometric point is not feasible
    assert isometric_point(dataclasses.replace(rec, lock=None))["violation"] > 1e-3


def test_short_episode_velocity_uses_the_zero_force_instants():
    """An episode of two samples (force rising, 40 then 80 N): the fibre velocity at its samples is
    taken through the instants where the force vanishes (tendon at rest), not one-sided to the
    other sample -- which made the fibre lengthen at both and cost 0.33 of the isometric energy at
    the stiffness bound 20.  The isometric point is still exact."""
    force = np.zeros(N)
    force[30:32] = (40.0, 80.0)
    cy = UnitCycle("KE", force / K0, force, T, K0, FMAX, LOPT, VMAX)
    assert isometric_point(cy)["violation"] < 1e-12
    assert isometric_point(cy)["cot_ratio"] == pytest.approx(ISO_RATIO, rel=1e-9)
    r = reoptimise_unit(cy)
    assert r.success and r.episodes == 1
    assert r.k_at_bound is False and 0.9 < r.cot_ratio <= 1.0 + DEFECT_TOL


def test_stiffness_at_a_side_bound_is_flagged(monkeypatch):
    """The spring bump's minima are at about 0.98 and 1.02; with the sides narrowed to 0.995-1.005
    they are cut off at the bounds, and the kept stiffness is flagged as the NLP's limit."""
    import optim.stiffness as st

    free = st.reoptimise_unit(spring_cycle())
    assert free.k_at_bound is False and abs(free.stiffness_ratio - 1.0) > 0.01
    monkeypatch.setattr(st, "SIDES", (("k <= k_given", 0.995, 1.0), ("k >= k_given", 1.0, 1.005)))
    r = st.reoptimise_unit(spring_cycle())
    assert r.success and r.k_at_bound is True
    assert min(abs(r.stiffness_ratio - 0.995), abs(r.stiffness_ratio - 1.005)) < 1e-6


# ----------------------------------------------------------------------------- data no spring produces


def hysteresis_cycle(unload_ratio):
    """A force bump that the MTU takes up with stiffness K0 and gives back with
    ``unload_ratio * K0``: its force-length curve is a loop, which no spring reproduces
    isometrically.  unload_ratio > 1: net negative work on the unit (it absorbs), < 1: positive."""
    base = spring_cycle()
    f = base.force
    ip = int(np.argmax(f))
    k1 = unload_ratio * K0
    d_end = f[ip] / K0 - f[ip] / k1  # net length change over the loaded phase
    dl = np.where(np.arange(N) <= ip, f / K0, f[ip] / K0 + (f - f[ip]) / k1)
    dl = np.where(S < 0.35, dl, base.length_change + d_end * (1 - (S - 0.35) / 0.65))
    return UnitCycle("KE", dl, f, T, K0, FMAX, LOPT, VMAX)


def test_non_spring_force_gives_different_k_and_no_higher_cost():
    """A loop in the force-length plane absorbing energy: the isometric point is infeasible (no
    spring reproduces it), the optimum is another stiffness than the given one and costs less
    than the isometric clutch's estimate (the fibre lengthens under load, which Krishnaswamy's
    cost makes cheaper than isometric force)."""
    cy = hysteresis_cycle(1.1)
    work = float(np.sum(0.5 * (cy.force[1:] + cy.force[:-1]) * np.diff(cy.length_change)))
    assert work > 0  # done on the unit
    r = reoptimise_unit(cy)
    assert r.success, r.status
    assert r.iso_violation > 1e-3
    assert abs(r.stiffness_ratio - 1.0) > 0.02
    assert r.energy_opt_J <= r.energy_iso_J and r.defect is None
    assert r.cot_ratio == pytest.approx(r.energy_opt_J / r.energy_iso_J)
    assert np.nanmax(np.abs(r.fibre_velocity)) > 1e-3  # not isometric


def test_net_positive_work_above_the_isometric_estimate_is_a_defect():
    """The reverse loop (the unit does net positive work): no fibre trajectory is isometric, the
    fibre must shorten under load, and the optimum costs more than the isometric estimate.  That
    is reported as a defect of the data, not as a result, and keeps the COT re-estimate out."""
    cy = hysteresis_cycle(0.9)
    r = reoptimise_unit(cy)
    assert r.success, r.status
    assert r.cot_ratio > 1.0 + DEFECT_TOL
    assert r.defect is not None and "not a spring's" in r.defect
    assert r.defect in markdown([r])
    tab = stiffness_table([cy, spring_cycle()], cot_total=0.3, body_mass=80.0, distance=1.3)
    assert tab["cot_reestimated"] is None


def test_smoothing_changes_the_cost_by_less_than_one_percent():
    """The solved energy with smoothed f_V/phi against the same solution evaluated with the
    library's exact (branching) curves, and against a solve with a 10x narrower smoothing."""
    for cy, kw in ((spring_cycle(), {"fix_k": True}), (spring_cycle(), {}), (always_loaded_cycle(), {})):
        r = reoptimise_unit(cy, **kw)
        assert r.success, r.status
        assert abs(r.smoothing_change) < 1e-2
        assert abs(r.energy_exact_J / r.energy_opt_J - 1.0) < 1e-2
        fine = reoptimise_unit(cy, eps=SMOOTH_EPS / 10, **kw)
        assert fine.success, fine.status
        assert fine.energy_opt_J == pytest.approx(r.energy_opt_J, rel=1e-2)


def test_smoothed_curves_match_library_away_from_zero_and_are_smooth_at_zero():
    from neuromech.metabolics import krishnaswamy_phi
    from neuromech.muscle import force_velocity

    u = ca.SX.sym("u")
    fv, dfv = ca.Function("fv", [u], [fv_smooth(u), ca.jacobian(fv_smooth(u), u)]).call([0.0])
    assert float(fv) == pytest.approx(1.0 + (19.4 - 6.0) * SMOOTH_EPS / 2, rel=1e-3)
    assert 6.0 < float(dfv) < 19.4  # between the two one-sided slopes
    for x in (-0.5, -0.05, 0.05, 0.5):
        assert float(ca.DM(fv_smooth(x))) == pytest.approx(force_velocity(x), rel=1e-5)
        assert float(ca.DM(power_smooth(0.3, x))) == pytest.approx(0.3 * krishnaswamy_phi(-x), rel=1e-5)


# ----------------------------------------------------------------------------- failures


def test_infeasible_force_is_reported_with_ipopt_status_and_no_numbers():
    """A peak force of 2 F_max exceeds what the CE can hold at any length and velocity (at most
    ~1.51 F_max, Aubert's plateau, at full activation)."""
    cy = spring_cycle(peak=2.0 * FMAX)
    r = reoptimise_unit(cy)
    assert not r.success
    assert r.status in ("Infeasible_Problem_Detected", "Restoration_Failed", "Local_Infeasibility")
    assert isinstance(r.iterations, int) and r.iterations > 0
    for name in ("k_opt", "stiffness_ratio", "energy_opt_J", "energy_exact_J", "cot_ratio", "smoothing_change",
                 "offset_m", "max_speed_norm", "fibre_length", "fibre_velocity", "activation"):
        assert getattr(r, name) is None, name
    assert "| - | - |" in markdown([r])
    tab = stiffness_table([cy, spring_cycle()], cot_total=0.3, body_mass=80.0, distance=1.3)
    assert [row.success for row in tab["rows"]] == [False, True]
    assert tab["cot_reestimated"] is None


def test_slipped_clutch_at_its_force_cap_is_infeasible_and_reported():
    """The walker's clutch holds at most F_max and slips beyond (neuromech.clutch): a spring force
    that would reach 1.3 F_max, cut at F_max.  A Hill CE with activation <= 1 cannot hold F_max
    once the slip has moved the fibre off l_opt: no numbers, Ipopt's status, within its iteration
    limit per start (wall time is measured by benchmarks, not asserted: it depends on the load)."""
    cy = spring_cycle(peak=1.3 * FMAX)
    r = reoptimise_unit(dataclasses.replace(cy, force=np.minimum(cy.force, FMAX)))
    assert not r.success and r.cot_ratio is None and r.stiffness_ratio is None
    assert r.status in ("Infeasible_Problem_Detected", "Maximum_Iterations_Exceeded", "Restoration_Failed")
    assert r.solve_time_s >= 0.0 and all(st["iterations"] <= MAX_ITER for st in r.sides)


def test_unloaded_unit_is_reported_without_numbers():
    cy = UnitCycle("KF", 0.01 * np.sin(np.pi * S) ** 2, np.zeros(N), T, 10000.0, 700.0, 0.11, VMAX)
    r = reoptimise_unit(cy)
    assert not r.success and r.status.startswith("No_Load")
    assert r.stiffness_ratio is None and r.cot_ratio is None


@pytest.mark.parametrize("change, field", [
    (dict(force=np.ones(N - 1)), "length_change and force"),
    (dict(force=np.r_[np.ones(N - 1), 5.0]), "force: not periodic"),
    (dict(length_change=np.linspace(0, 0.01, N)), "length_change: not periodic"),
    (dict(force=np.r_[np.nan, np.ones(N - 1)]), "force: contains NaN"),
    (dict(length_change=np.r_[0.0, np.nan, np.zeros(N - 2)]), "length_change: contains NaN"),
    (dict(force=np.r_[0.0, -1.0, np.zeros(N - 2)]), "force: negative"),
    (dict(duration=0.0), "duration"),
    (dict(k_given=-1.0), "k_given"),
    (dict(f_max=float("nan")), "f_max"),
    (dict(force=np.zeros((N, 2))), "force: expected a 1-D array"),
    (dict(strides=0), "strides"),
    (dict(strides=1.5), "strides"),
    (dict(lock=np.zeros(N - 1)), "lock: shape"),
    (dict(lock=np.full(N, np.nan)), "lock: NaN"),
    (dict(periodic=False), "must begin and end slack"),
])
def test_bad_inputs_raise_naming_the_field(change, field):
    kw = dict(name="KE", length_change=np.zeros(N), force=np.ones(N), duration=T, k_given=K0, f_max=FMAX,
              l_opt=LOPT, v_max=VMAX)
    kw.update(change)
    with pytest.raises(ValueError, match=field.replace("(", r"\(")):
        reoptimise_unit(UnitCycle(**kw))


def test_ipopt_quiet_by_default_verbose_on_request(capfd):
    reoptimise_unit(spring_cycle())
    out = capfd.readouterr().out
    assert "Ipopt" not in out and "iter" not in out
    reoptimise_unit(spring_cycle(), verbose=True, fix_k=True)
    assert "EXIT: Optimal Solution Found" in capfd.readouterr().out


def test_write_table_and_cli_usage_errors(tmp_path, capsys):
    import json

    from optim.stiffness import main, write_table

    tab = stiffness_table([spring_cycle(), spring_cycle(peak=2.0 * FMAX)], cot_total=0.3, body_mass=80.0,
                          distance=1.3)
    paths = write_table(tab, tmp_path)
    assert [p.name for p in paths] == ["stiffness_table.csv", "stiffness_table.md", "stiffness_table.json"]
    doc = json.loads(paths[2].read_text())
    assert doc["rows"][1]["success"] is False and doc["rows"][1]["stiffness_ratio"] is None
    assert [side["side"] for side in doc["rows"][0]["sides"]] == ["k <= k_given", "k >= k_given"]
    assert doc["rows"][0]["ridge"] is True and doc["rows"][0]["defect"] is None
    assert paths[0].read_text().count("\n") == 3
    assert main(["--participant", "1", "--duration", "-1"]) == 2
    assert "--duration" in capsys.readouterr().err


# ----------------------------------------------------------------------------- table & extraction


class _FakeResult:
    """Stand-in for neuromech.runner.SimResult: recorded names, ``x(name)``, ``y(name)``."""

    def __init__(self, t, p, xs, ys):
        self.t, self.p, self._x, self._y = t, p, xs, ys
        self.x_names = list(xs)

    def x(self, name):
        return self._x[name]

    def y(self, name):
        return self._y[name]


#: engagement phase of each stride of the fake walk (the strides differ, as the walker's do)
FAKE_ENGAGE = (0.02, 0.035, 0.01, 0.03, 0.025)


def _fake_walk(n_strides=3, stride=1.1, dt=0.005, engage=FAKE_ENGAGE):
    """Strides of a 'walker' with a 60 % stance, smooth joint angles and a clutch force in early
    stance for every unit (engaged at phase ``engage[j]`` of stride j, cyclically, 0.3 of a stride
    long; a negative phase engages before heel strike), for both legs.  The recorded clutch lock
    is the walker's: force = k (length change - lock)."""
    from neuromech import mtu
    from neuromech.params import PARAM_NAMES, nominal_params, with_values

    # the clutch tendons at 20 kN/m (a spring of that order stretches a few cm under these
    # forces), so the test does not depend on the shipped walker's tuned stiffnesses
    p = with_values(nominal_params(), {f"{u.name}_k": 2e4 for u in mtu.CLUTCH})
    P = dict(zip(PARAM_NAMES, p))
    t = np.arange(0.0, n_strides * stride + 0.3, dt)
    ph = ((t - 0.1) / stride) % 1.0  # heel strikes at 0.1 + k stride
    engage = np.asarray(engage)[np.clip(np.floor((t - 0.1) / stride).astype(int), 0, None) % len(engage)]
    stance = ph < 0.6
    xs, ys = {}, {}
    for leg in ("r", "l"):
        xs[f"hip_{leg}"] = 0.4 * np.cos(2 * np.pi * ph)
        xs[f"knee_{leg}"] = 0.3 + 0.5 * np.sin(2 * np.pi * ph) ** 2
        xs[f"ankle_{leg}"] = 0.1 * np.sin(2 * np.pi * ph)
        ys[f"grf_heel_y_{leg}"] = np.where(stance & (ph < 0.4), 400.0, 0.0)
        ys[f"grf_ball_y_{leg}"] = np.where(stance & (ph > 0.1), 400.0, 0.0)
        angles = (xs[f"hip_{leg}"], xs[f"knee_{leg}"], xs[f"ankle_{leg}"])
        for k, u in enumerate(mtu.CLUTCH):
            z = ((ph - engage + 0.5) % 1.0 - 0.5) / 0.3
            f = np.where((z > 0) & (z < 1), (200.0 + 50 * k) * np.sin(np.pi * z) ** 2, 0.0)
            ys[f"force_{u.name}_{leg}"] = f
            dl = np.asarray(mtu.length_change(u, angles, P), float)
            xs[f"clutch_lock_{u.name}_{leg}"] = dl - f / P[f"{u.name}_k"]
            # the walker's accumulator: activation F/F_max, isometric, phi(0) = 0.07
            p_met = 0.07 * P["clutch_v_max"] * P[f"{u.name}_l_opt"] * f
            xs[f"E_met_kr_{u.name}_{leg}"] = np.r_[0.0, np.cumsum(0.5 * (p_met[1:] + p_met[:-1]) * dt)]
    xs["x"] = 1.3 * t
    return _FakeResult(t, p, xs, ys), P, stride


def test_cycles_from_simulation_takes_every_episode_unaveraged():
    from neuromech import mtu

    res, P, stride = _fake_walk()
    cycles = cycles_from_simulation(res, leg="r")
    assert tuple(cycles) == CLUTCH_UNITS
    ke = cycles["KE"]
    assert not ke.periodic and ke.strides == 3 and ke.meta["strides"] == 3
    assert ke.meta["episodes"] == 3 and len(episodes(ke)) == 3  # one per stride, each counted once
    assert ke.meta["stride_time"] == pytest.approx(stride, abs=0.005)  # one sample
    assert ke.k_given == P["KE_k"] and ke.f_max == P["KE_f_max"] and ke.l_opt == P["KE_l_opt"]
    assert ke.v_max == P["clutch_v_max"]
    # the record's own samples, nothing averaged or interpolated
    i0 = int(np.searchsorted(res.t, ke.meta["t0"]))
    win = slice(i0, i0 + ke.force.size)
    assert ke.duration == pytest.approx(res.t[win][-1] - res.t[win][0])
    assert np.array_equal(ke.force, res.y("force_KE_r")[win])
    unit = {u.name: u for u in mtu.CLUTCH}["KE"]
    angles = (res.x("hip_r")[win], res.x("knee_r")[win], res.x("ankle_r")[win])
    assert np.allclose(ke.length_change, mtu.length_change(unit, angles, P), atol=1e-15)
    loaded = ke.force > 0
    assert ke.force[0] == 0 and ke.force[-1] == 0 and loaded.sum() > 30
    assert np.allclose((ke.length_change - ke.lock)[loaded], ke.force[loaded] / ke.k_given, rtol=1e-12)
    assert ke.meta["distance"] == pytest.approx(1.3 * ke.meta["stride_time"], rel=1e-9)
    assert ke.meta["slipped_samples"] == 0
    for c in cycles.values():  # our isometric energy per stride is the walker's accumulated one
        assert isometric_energy(c) == pytest.approx(c.meta["energy_walker_J"], rel=2e-3)
        assert isometric_point(c)["violation"] < 1e-9


def test_stiffness_table_of_a_record():
    res, _, _ = _fake_walk()
    cycles = cycles_from_simulation(res, leg="r")
    tab = stiffness_table(cycles, cot_total=0.35, body_mass=80.0, distance=1.3)
    rows = tab["rows"]
    assert [r.unit for r in rows] == list(CLUTCH_UNITS)
    for r in rows:
        assert r.success, (r.unit, r.status)
        assert r.episodes == 3 and r.iso_violation < 1e-9
        assert r.cot_ratio <= 1.0 + DEFECT_TOL and r.defect is None
        assert r.iterations < MAX_ITER * len(r.sides) and r.solve_time_s >= 0.0
        assert set(r.row()) >= {"unit", "stiffness_ratio", "cot_ratio", "ridge", "side_gap", "defect", "iterations",
                                "status", "solve_time_s"}
    d_e = sum(r.energy_opt_J - r.energy_iso_J for r in rows)
    assert tab["cot_reestimated"] == pytest.approx(0.35 + 2 * d_e / (80.0 * 9.81 * 1.3))
    assert markdown(rows).count("\n") == len(rows) + 1


def test_table_from_simulation_reestimates_the_walker_cot():
    from eom.params import total_mass

    res, P, _ = _fake_walk()
    tab = table_from_simulation(res)
    assert tab["strides"] == 3 and len(tab["rows"]) == 6
    span = cycles_from_simulation(res)["KE"].meta["stride_span"]
    e = sum(np.interp(span[1], res.t, v) - np.interp(span[0], res.t, v) for k, v in res._x.items()
            if k.startswith("E_met_kr_"))
    mg = total_mass(P) * P["g"]
    assert tab["cot_total"] == pytest.approx(e / (mg * 1.3 * (span[1] - span[0])), rel=1e-6)
    d_e = sum(r.energy_opt_J - r.energy_iso_J for r in tab["rows"])
    assert tab["cot_reestimated"] == pytest.approx(tab["cot_total"] + 2 * d_e / (mg * tab["distance"]), rel=1e-9)


def test_extraction_uses_a_single_stride_and_rejects_none():
    res, _, _ = _fake_walk(n_strides=1)
    cycles = cycles_from_simulation(res, units=("KE",))
    assert cycles["KE"].meta["strides"] == 1 and cycles["KE"].meta["episodes"] == 1
    few = _FakeResult(res.t[:100], res.p, {k: v[:100] for k, v in res._x.items()},
                      {k: v[:100] for k, v in res._y.items()})
    with pytest.raises(ValueError, match="no complete stride"):
        cycles_from_simulation(few)
    with pytest.raises(ValueError, match="leg"):
        cycles_from_simulation(res, leg="x")
    no_lock = _FakeResult(res.t, res.p, {k: v for k, v in res._x.items() if not k.startswith("clutch_lock")},
                          res._y)
    with pytest.raises(ValueError, match="clutch_lock_KE_r"):
        cycles_from_simulation(no_lock, units=("KE",))


@pytest.mark.parametrize("after, strides", [(0.10, 2), (0.02, 1)])
def test_episodes_at_the_record_ends_are_not_counted(after, strides):
    """Episodes straddling heel strike (engaged 0.11 s before it, 0.33 s long); four strides,
    heel strikes at 0.1, 1.2, 2.3, 3.4 s, the record cut ``after`` s after the last.  The episode
    loaded at the record's start has its centroid at 0.155 s, so the strides begin at 1.2 s.  The
    one cut at the end began at 3.29 s: cut 0.10 s after 3.4 s, its recorded part's centroid is
    past 3.4 s and that heel strike ends the strides (two, each with its episode); cut 0.02 s
    after, the centroid is before it, so 3.4 s is dropped too (one stride)."""
    res, _, stride = _fake_walk(n_strides=4, engage=(-0.1,))
    m = int(np.searchsorted(res.t, 0.1 + 3 * stride + after))
    cut = _FakeResult(res.t[:m], res.p, {k: v[:m] for k, v in res._x.items()}, {k: v[:m] for k, v in res._y.items()})
    assert res.y("force_KE_r")[0] > 0 and res.y("force_KE_r")[m - 1] > 0
    ke = cycles_from_simulation(cut, units=("KE",))["KE"]
    assert ke.meta["strides"] == strides and ke.meta["episodes"] == strides
    assert ke.meta["stride_span"] == pytest.approx((0.1 + stride, 0.1 + (1 + strides) * stride), abs=0.006)
    assert ke.force[0] == 0 and ke.force[-1] == 0


def _wbds01_walk(duration=6.0):
    """WBDS01's committed optimum walked ``duration`` s by today's walker, and its cycles (skips
    if it takes no complete stride)."""
    from pathlib import Path

    from neuromech.inputs import load_params
    from neuromech.runner import simulate
    from studies.common import body_vector

    p = load_params(Path(__file__).resolve().parents[1] / "results" / "WBDS01" / "optimum.json",
                    body_vector("WBDS01"))
    res = simulate(p, duration)
    try:
        return res, cycles_from_simulation(res)
    except ValueError as e:
        pytest.skip(f"WBDS01's optimum takes no complete stride with this walker: {e}")


def _reduced_oracle(cy: UnitCycle, starts=(0.9, 0.97, 1.03, 1.1)) -> tuple[float, float]:
    """``(stiffness ratio, COT ratio)`` minimising the NLP's discretised energy directly over
    (k, offset): the fibre at the loaded samples from the tendon, the activation from the CE,
    the same velocity stencil (Nelder-Mead from several stiffnesses; constraints not imposed)."""
    scipy_opt = pytest.importorskip("scipy.optimize")
    from neuromech.muscle import force_length
    from optim.stiffness import _grid, _velocity_stencil, validate_cycle

    cy = validate_cycle(cy)
    gr = _grid(cy)
    st = _velocity_stencil(gr)
    hv = cy.duration / (cy.force.size - 1) * cy.v_max
    kref = cy.k_given * cy.l_opt / cy.f_max
    kap, c = ca.SX.sym("k"), ca.SX.sym("c")
    lam = ca.SX(gr.x) + c - ca.SX(gr.f) / (kap * kref)
    u = (ca.DM(st.wb / hv) * lam[st.ib.tolist()] + ca.DM(st.wl / hv) * lam[st.m.tolist()]
         + ca.DM(st.wa / hv) * lam[st.ia.tolist()] + ca.DM(st.wc / hv) * c)
    a = ca.DM(gr.f[st.m]) / (force_length(lam[st.m.tolist()]) * fv_smooth(u))
    cost = ca.Function("J", [kap, c], [ca.sum1(power_smooth(a, u)) / (0.07 * float(np.sum(gr.f)))])
    runs = [scipy_opt.minimize(lambda z: float(cost(z[0], z[1])), [k0, 1.0], method="Nelder-Mead",
                               options={"xatol": 1e-9, "fatol": 1e-13, "maxiter": 4000}) for k0 in starts]
    best = min(runs, key=lambda r: r.fun)
    return float(best.x[0]), float(best.fun)


def test_real_participant_isometric_point_is_feasible():
    """WBDS01's committed optimum walked 6 s by today's walker: in every unit's record the force
    is the recorded lock's spring force, the isometric point is feasible (violation at rounding
    level) and costs E_iso (smoothed: ISO_RATIO E_iso); AKP (the unit the old mean-cycle solve
    found infeasible) re-optimises at or below it."""
    _, cycles = _wbds01_walk()
    assert next(iter(cycles.values())).meta["strides"] >= 2
    for name, cy in cycles.items():
        loaded = cy.force >= 1e-6 * cy.f_max
        if not loaded.any():
            continue
        spring = cy.k_given * (cy.length_change - cy.lock)[loaded]
        assert np.allclose(np.minimum(spring, cy.f_max), cy.force[loaded], rtol=1e-9, atol=1e-9), name
        iso = isometric_point(cy)
        assert iso["violation"] < 1e-9, name
        assert iso["cot_ratio"] == pytest.approx(ISO_RATIO, rel=1e-9), name
    r = reoptimise_unit(cycles["AKP"])
    assert r.success, r.status
    assert r.iso_violation < 1e-9 and r.cot_ratio <= 1.0 + DEFECT_TOL and r.defect is None


@pytest.mark.parametrize("unit", ["AKP", "KE", "KHA"])
def test_real_participant_solve_finds_the_reduced_minimum(unit):
    """On WBDS01's 20-s record the kept solve is the minimum over (k, offset) of the same
    discretised energy, found directly (constraints inactive there).  Started at the isometric
    point itself, the k <= k_given side of KE stayed there (a KKT point at the top of the smoothed
    ridge) and the kept solve was the dearer side's."""
    _, cycles = _wbds01_walk(20.0)
    r = reoptimise_unit(cycles[unit])
    assert r.success, r.status
    k, cost = _reduced_oracle(cycles[unit])
    assert r.cot_ratio <= cost * (1 + 1e-6)
    if not r.ridge:
        assert r.stiffness_ratio == pytest.approx(k, rel=1e-3)


def test_unit_cycle_from_params_checks_unit():
    with pytest.raises(ValueError, match="unit"):
        unit_cycle_from_params("APF", np.zeros(N), np.zeros(N), T, {})


def test_isometric_energy_formula():
    cy = spring_cycle()
    e = isometric_energy(cy)
    assert e == pytest.approx(0.07 * VMAX * LOPT * np.trapezoid(cy.force, dx=T / (N - 1)), rel=1e-12)
    assert math.isfinite(e) and e > 0


@pytest.mark.slow
def test_on_a_real_simulation(nominal_walk):
    """Whatever strides the current walker takes: extraction and solve run end to end, and no
    solve ends above the isometric point."""
    try:
        cycles = cycles_from_simulation(nominal_walk)
    except ValueError as e:
        pytest.skip(f"walker takes no complete stride: {e}")
    rows = stiffness_table(cycles)["rows"]
    assert len(rows) == 6
    for r in rows:
        assert r.success or (r.stiffness_ratio is None and r.cot_ratio is None)
        assert r.defect is None, (r.unit, r.defect)
