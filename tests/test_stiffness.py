"""Table IV stiffness re-optimisation (optim.stiffness): closed-form and oracle cases on
synthetic units, smoothing error, failure reporting, input errors, extraction from a
simulation record."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from optim.stiffness import (
    CLUTCH_UNITS,
    MAX_ITER,
    SMOOTH_EPS,
    UnitCycle,
    cycles_from_simulation,
    fv_smooth,
    isometric_energy,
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
    n = N - 1
    f = cy.force[:-1]
    inter = (f + np.roll(f, 1)) > 0  # loaded intervals, incl. those of engagement and release
    assert np.max(np.abs(r.fibre_velocity[inter])) / (VMAX * LOPT) < 1e-9
    assert r.max_speed_norm < 1e-9
    assert np.allclose(r.fibre_length[f > 0], LOPT, rtol=1e-4)  # f_L is flat to third order at l_opt
    fmid = 0.5 * (f + np.roll(f, 1))
    assert np.allclose(r.activation[inter], fmid[inter] / FMAX / (1 + 6.7 * SMOOTH_EPS), rtol=1e-4)
    assert r.energy_exact_J == pytest.approx(r.energy_iso_J, rel=1e-9)
    # smoothing raises f_V(0) by (19.4 - 6) eps / 2, so the smoothed energy is that much lower
    assert r.smoothing_change == pytest.approx((19.4 - 6.0) * SMOOTH_EPS / 2, rel=0.02)
    assert r.energy_iso_J == pytest.approx(0.07 * VMAX * LOPT * T / n * f.sum(), rel=1e-12)


def test_spring_force_free_stiffness_is_not_isometric_but_matches_reduced_oracle():
    """Stiffness free: the isometric point is feasible but is a ridge of the cost (lengthening is
    cheaper than shortening; module doc), so the optimum is another k at lower cost.  With the
    force never zero, the fibre is determined by (k, offset): the NLP must agree with a direct
    two-variable minimisation of the same discretised energy (activation eliminated)."""
    scipy_opt = pytest.importorskip("scipy.optimize")
    cy = always_loaded_cycle()
    r = reoptimise_unit(cy)
    assert r.success, r.status
    n = N - 1
    h = T / n
    dl, f = cy.length_change[:-1] / LOPT, cy.force[:-1] / FMAX
    kref = K0 * LOPT / FMAX
    kap, c = ca.SX.sym("kap"), ca.SX.sym("c")
    lam = dl + c - f / (kap * kref)
    lam_p = ca.vertcat(lam[n - 1], lam[: n - 1])
    u = (lam - lam_p) / (h * VMAX)
    fmid = 0.5 * (f + np.roll(f, 1))
    from neuromech.muscle import force_length

    a = fmid / (force_length(0.5 * (lam + lam_p)) * fv_smooth(u))
    cost = ca.Function("J", [kap, c], [ca.sum1(power_smooth(a, u)) / (0.07 * fmid.sum())])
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


def test_starts_on_both_sides_keep_the_best():
    r = reoptimise_unit(spring_cycle())
    assert [s["kappa0"] for s in r.starts] == [1.0, 0.9, 1.1]
    solved = [s for s in r.starts if s["success"]]
    assert r.cot_ratio == pytest.approx(min(s["cot_ratio"] for s in solved), rel=1e-12)
    sides = {s["stiffness_ratio"] > 1 for s in solved}
    assert sides == {True, False}  # symmetric bump: a minimum on each side of k0, nearly equal
    assert r.iterations == sum(s["iterations"] for s in r.starts)
    assert reoptimise_unit(spring_cycle(), starts=(1.2,)).success
    with pytest.raises(ValueError, match="starts"):
        reoptimise_unit(spring_cycle(), starts=(100.0,))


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
    """A loop in the force-length plane absorbing energy: the optimum is another stiffness than
    the given one and costs less than the isometric clutch's estimate (the fibre lengthens under
    load, which Krishnaswamy's cost makes cheaper than isometric force)."""
    cy = hysteresis_cycle(1.1)
    work = float(np.sum(0.5 * (cy.force[1:] + cy.force[:-1]) * np.diff(cy.length_change)))
    assert work > 0  # done on the unit
    r = reoptimise_unit(cy)
    assert r.success, r.status
    assert abs(r.stiffness_ratio - 1.0) > 0.02
    assert r.energy_opt_J <= r.energy_iso_J
    assert r.cot_ratio == pytest.approx(r.energy_opt_J / r.energy_iso_J)
    assert np.max(np.abs(r.fibre_velocity)) > 1e-3  # not isometric


def test_net_positive_work_costs_more_than_the_isometric_estimate():
    """The reverse loop (the unit does net positive work): no fibre trajectory is isometric, the
    fibre must shorten under load, and the optimum costs more than the isometric estimate -- the
    solver reports it as it is (the isometric energy is not attainable for such data)."""
    r = reoptimise_unit(hysteresis_cycle(0.9))
    assert r.success, r.status
    assert r.cot_ratio > 1.0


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
    assert r.solve_time_s >= 0.0 and all(st["iterations"] <= MAX_ITER for st in r.starts)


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
    reoptimise_unit(spring_cycle(), verbose=True, starts=(1.0,))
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
    assert len(doc["rows"][0]["starts"]) == 3
    assert paths[0].read_text().count("\n") == 3
    assert main(["--participant", "1", "--n", "2"]) == 2
    assert "--n" in capsys.readouterr().err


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


def _fake_walk(n_strides=3, stride=1.1, dt=0.005):
    """Three strides of a 'walker' with a 60 % stance, smooth joint angles and a KE-like clutch
    force in early stance (the other units: scaled copies), for both legs."""
    from neuromech import mtu
    from neuromech.params import PARAM_NAMES, nominal_params, with_values

    # the clutch tendons at 20 kN/m (a spring of that order stretches a few cm under these
    # forces), so the test does not depend on the shipped walker's tuned stiffnesses
    p = with_values(nominal_params(), {f"{u.name}_k": 2e4 for u in mtu.CLUTCH})
    P = dict(zip(PARAM_NAMES, p))
    t = np.arange(0.0, n_strides * stride + 0.3, dt)
    ph = ((t - 0.1) / stride) % 1.0  # heel strikes at 0.1 + k stride
    stance = ph < 0.6
    xs, ys = {}, {}
    for leg in ("r", "l"):
        xs[f"hip_{leg}"] = 0.4 * np.cos(2 * np.pi * ph)
        xs[f"knee_{leg}"] = 0.3 + 0.5 * np.sin(2 * np.pi * ph) ** 2
        xs[f"ankle_{leg}"] = 0.1 * np.sin(2 * np.pi * ph)
        ys[f"grf_heel_y_{leg}"] = np.where(stance & (ph < 0.4), 400.0, 0.0)
        ys[f"grf_ball_y_{leg}"] = np.where(stance & (ph > 0.1), 400.0, 0.0)
        for k, u in enumerate(mtu.CLUTCH):
            f = np.where(ph < 0.3, (200.0 + 50 * k) * np.sin(np.pi * ph / 0.3) ** 2, 0.0)
            ys[f"force_{u.name}_{leg}"] = f
            # the walker's accumulator: activation F/F_max, isometric, phi(0) = 0.07
            p_met = 0.07 * P["clutch_v_max"] * P[f"{u.name}_l_opt"] * f
            xs[f"E_met_kr_{u.name}_{leg}"] = np.r_[0.0, np.cumsum(0.5 * (p_met[1:] + p_met[:-1]) * dt)]
    xs["x"] = 1.3 * t
    return _FakeResult(t, p, xs, ys), P, stride


def test_cycles_from_simulation_and_table():
    from neuromech import mtu

    res, P, stride = _fake_walk()
    cycles = cycles_from_simulation(res, leg="r", n=N)
    assert tuple(cycles) == CLUTCH_UNITS
    ke = cycles["KE"]
    assert ke.duration == pytest.approx(stride, abs=0.005)  # one sample
    assert ke.k_given == P["KE_k"] and ke.f_max == P["KE_f_max"] and ke.l_opt == P["KE_l_opt"]
    assert ke.v_max == P["clutch_v_max"] and ke.meta["strides"] == 3
    ph = np.linspace(0, 1, N)
    knee = 0.3 + 0.5 * np.sin(2 * np.pi * ph) ** 2
    unit = {u.name: u for u in mtu.CLUTCH}["KE"]
    expect = mtu.length_change(unit, (0.4 * np.cos(2 * np.pi * ph), knee, 0.1 * np.sin(2 * np.pi * ph)), P)
    # heel strikes are found to within a sample (5 ms): <= 1 mm here; a wrong joint or arm would
    # be off by the whole 10 mm range of the signal
    assert np.allclose(ke.length_change, expect, atol=1e-3)
    assert ke.force.max() == pytest.approx(300.0, rel=5e-3)  # KE is the third clutch unit: 200 + 2 * 50 N
    assert ke.meta["distance"] == pytest.approx(1.3 * ke.duration, rel=1e-9)
    for c in cycles.values():  # our isometric energy is the walker's accumulated one
        assert isometric_energy(c) == pytest.approx(c.meta["energy_walker_J"], rel=2e-2)
    tab = stiffness_table(cycles, cot_total=0.35, body_mass=80.0, distance=1.3)
    rows = tab["rows"]
    assert [r.unit for r in rows] == list(CLUTCH_UNITS)
    for r in rows:
        assert r.success, (r.unit, r.status)
        assert r.cot_ratio > 0 and r.stiffness_ratio > 0  # forces not spring-like here
        assert r.iterations < MAX_ITER * len(r.starts) and r.solve_time_s >= 0.0
        assert set(r.row()) >= {"unit", "stiffness_ratio", "cot_ratio", "iterations", "status", "solve_time_s"}
    d_e = sum(r.energy_opt_J - r.energy_iso_J for r in rows)
    assert tab["cot_reestimated"] == pytest.approx(0.35 + 2 * d_e / (80.0 * 9.81 * 1.3))
    assert markdown(rows).count("\n") == len(rows) + 1


def test_table_from_simulation_reestimates_the_walker_cot():
    from eom.params import total_mass

    res, P, _ = _fake_walk()
    tab = table_from_simulation(res, n=N)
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
    assert cycles["KE"].meta["strides"] == 1
    few = _FakeResult(res.t[:100], res.p, {k: v[:100] for k, v in res._x.items()},
                      {k: v[:100] for k, v in res._y.items()})
    with pytest.raises(ValueError, match="no complete stride"):
        cycles_from_simulation(few)
    with pytest.raises(ValueError, match="leg"):
        cycles_from_simulation(res, leg="x")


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
    """Whatever strides the current walker takes: extraction and solve run end to end."""
    try:
        cycles = cycles_from_simulation(nominal_walk)
    except ValueError as e:
        pytest.skip(f"walker takes no complete stride: {e}")
    rows = stiffness_table(cycles)["rows"]
    assert len(rows) == 6
    for r in rows:
        assert r.success or (r.stiffness_ratio is None and r.cot_ratio is None)
