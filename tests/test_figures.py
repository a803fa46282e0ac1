"""Figures 3-6 (neuromech.figures) from synthetic cycles and from a short simulation."""

from __future__ import annotations

import numpy as np
import pytest

from neuromech import figures, gait


def _png_ok(path, min_px=(300, 500)):
    import matplotlib.image as mpimg

    img = mpimg.imread(path)
    assert img.shape[0] >= min_px[0] and img.shape[1] >= min_px[1]
    assert np.ptp(img[..., :3]) > 0.5          # not blank


def _synthetic_cycles(k: int = 4) -> dict[str, gait.CycleStats]:
    """k strides of each figure quantity: the human mean (angles, torques, GRF) plus noise, and
    sine-shaped energies."""
    rng = np.random.default_rng(1)
    pct = np.linspace(0, 100, 101)
    out = {}
    for key in figures.REFERENCE:
        pr, mr, _ = figures.reference_curve(key)
        base = np.interp(pct, pr, mr)
        cyc = base + rng.normal(0, 0.05 * np.ptp(base), (k, pct.size))
        out[key] = gait.CycleStats(pct, cyc.mean(0), cyc.std(0, ddof=1), cyc)
    for key, amp, off in (("E_potential", 20, 700), ("E_kinetic", 15, 60), ("E_elastic", 8, 10)):
        cyc = off + amp * np.sin(2 * np.pi * (pct / 50.0 + rng.uniform(0, 0.1, (k, 1))))
        out[key] = gait.CycleStats(pct, cyc.mean(0), cyc.std(0, ddof=1), cyc)
    return out


def test_correlation_of_the_human_curve_is_one():
    pct = np.linspace(0, 100, 101)
    for key in figures.REFERENCE:
        pr, mr, _ = figures.reference_curve(key)
        base = np.interp(pct, pr, mr)
        st = gait.CycleStats(pct, base, np.zeros_like(base), base[None])
        assert figures.correlation(key, st) == pytest.approx(1.0, abs=2e-3)


def test_figures_from_synthetic_cycles(tmp_path):
    cd = _synthetic_cycles()
    for fn, name in ((figures.fig4_joints, "fig4.png"), (figures.fig5_grf, "fig5.png"),
                     (figures.fig6_energy, "fig6.png")):
        _png_ok(fn(cd, tmp_path / name))
    rng = np.random.default_rng(2)
    panels = []
    for who in range(1, 10):
        r = rng.uniform(0.5, 0.95, 40)
        cot = 0.15 + 0.3 * (1 - r) ** 2
        panels.append((who, cot, r, int(np.argmin(cot))))
    panels[-1] = (9, panels[-1][1], panels[-1][2], None)     # no optimum marked
    _png_ok(figures.fig3_cot_r(panels, tmp_path / "fig3.png"))
    with pytest.raises(ValueError):
        figures.fig3_cot_r([(1, [0.2, 0.3], [0.5], 0)], tmp_path / "bad.png")


def test_figures_from_a_short_simulation(tmp_path):
    from eom.participant import body_params, load_participant, participant_file
    from neuromech.inputs import load_params
    from neuromech.metrics import gait_events
    from neuromech.runner import simulate

    res = simulate(load_params(None, body_params(load_participant(participant_file(1)))), 1.5)
    hs = gait_events(res)["r"].heel_strike
    # a walker that falls before its second right heel strike still gives one "cycle"
    strides = hs if hs.size >= 2 else np.array([[res.t[0], res.t[-1]]])
    cd = figures.cycle_data(res, strides)
    assert set(cd) >= set(figures.REFERENCE) | {"E_potential", "E_kinetic", "E_elastic"}
    for fn, name in ((figures.fig4_joints, "fig4.png"), (figures.fig5_grf, "fig5.png"),
                     (figures.fig6_energy, "fig6.png")):
        _png_ok(fn(cd, tmp_path / name))
    with pytest.raises(ValueError):
        figures.cycle_data(res, np.array([0.3]))
    # the panels' R are the report's (eq. 14 on the same strides); the torques differ only by
    # Dorschky's rounding of the N m/kg columns (the report uses the N m ones)
    from neuromech.metrics import correlations

    rep = correlations(res, strides)
    for key in ("angle_hip", "angle_knee", "angle_ankle", "torque_hip", "torque_knee", "torque_ankle", "grf_x",
                "grf_y"):
        tol = 1e-3 if key.startswith("torque") else 1e-9
        assert figures.correlation(key, cd[key]) == pytest.approx(rep[key], abs=tol), key


def test_stride_counts_say_which_strides_they_count(tmp_path, monkeypatch):
    """The summary's strides_analysed is the number of right-leg strides the figures average
    (and say so); strides_both_legs adds the left leg's, over which stride time is averaged."""
    import neuromech as nm
    from neuromech.metrics import analysed_strides, gait_events

    res = nm.run(nm.load_params(nm.committed_walker("WBDS01"), nm.load_participant("WBDS01")), 8.0)
    s = nm.summarize(res)
    ev = gait_events(res)
    hs = analysed_strides(ev["r"].heel_strike)
    cd = figures.cycle_data(res, hs)
    k = cd["angle_hip"].cycles.shape[0]
    assert s["strides_analysed"] == k == len(hs) - 1 >= 3
    assert s["strides_both_legs"] == k + len(ev["l"].heel_strike) - 1 > k
    assert "strides_analysed: right-leg" in s["strides_note"] and "strides_both_legs" in s["strides_note"]
    labels = []
    real = figures._band
    monkeypatch.setattr(figures, "_band", lambda ax, *a: labels.append(a[-1]) or real(ax, *a))
    figures.fig4_joints(cd, tmp_path / "fig4.png")
    figures.fig6_energy(cd, tmp_path / "fig6.png")
    assert f"model mean ± SD ({k} right-leg strides)" in labels
    assert figures.strides_text(1, "l") == "1 left-leg stride"
