"""The paper's figures as plotting functions (Endo & Herr 2014, Figs. 3-6).

Each ``fig*`` function takes arrays (gait-cycle statistics or COT/R values) and an output path
and writes a PNG (returning its path); none runs a simulation.  :func:`cycle_data` turns a
:class:`~neuromech.runner.SimResult` into the cycle statistics the figures take, with the
gait events of :func:`neuromech.metrics.gait_events` and the cycle maths of
:mod:`neuromech.gait` (``cycle_mean_sd``, ``max_cross_correlation``).

Cycle statistics are :class:`neuromech.gait.CycleStats` (``pct``, ``mean``, ``sd``,
``cycles``), keyed by

======================  ==========  ===================================================
key                     unit        quantity (model convention, right leg)
======================  ==========  ===================================================
``angle_hip`` ...       deg         hip flexion, knee flexion, ankle dorsiflexion +
``torque_hip`` ...      N m/kg      joint torque ``tau`` / body mass (+ in the + angle
                                    direction, i.e. minus the data's extensor moment)
``grf_x``, ``grf_y``    BW          horizontal (forward +) and vertical ground force
``E_potential`` ...     J           potential, kinetic, elastic energy (whole body)
======================  ==========  ===================================================

Human references: Winter (1991) for angles and GRF, Dorschky et al. (2019) P01 for the joint
moments (per kg), as :func:`neuromech.metrics.correlations` uses them; R is eq. (14),
:func:`neuromech.gait.max_cross_correlation` of the model's mean cycle against the
reference mean.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from neuromech import gait
from neuromech.metrics import gait_events
from neuromech.reference_data import load_reference

JOINTS = ("hip", "knee", "ankle")
#: key -> (reference data set, quantity)
REFERENCE = {
    "angle_hip": ("winter1991", "hip_flexion_deg"),
    "angle_knee": ("winter1991", "knee_flexion_deg"),
    "angle_ankle": ("winter1991", "ankle_dorsiflexion_deg"),
    "torque_hip": ("dorschky2019", "hip_extensor_moment_Nm_per_kg"),
    "torque_knee": ("dorschky2019", "knee_extensor_moment_Nm_per_kg"),
    "torque_ankle": ("dorschky2019", "ankle_plantarflexor_moment_Nm_per_kg"),
    "grf_x": ("winter1991", "grf_anterior_bw"),
    "grf_y": ("winter1991", "grf_vertical_bw"),
}
#: commonly quoted human net COT of level walking near 1.25-1.3 m/s, J/(N m): about
#: 2.0-2.3 J/(kg m); recalled, not verified against a source (as :data:`optim.results.HUMAN_NET_COT`)
HUMAN_COT_BAND = (0.20, 0.24)
MODEL_COLOUR, HUMAN_COLOUR = "tab:blue", "0.45"


def pyplot():
    """``matplotlib.pyplot`` on the file-only Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def cycle_data(res, strides=None, leg: str = "r", n: int = 101) -> dict[str, gait.CycleStats]:
    """Cycle statistics (module table) of a simulation over ``strides`` (heel-strike times of
    ``leg``, or (k, 2) start/end pairs; default: that leg's heel strikes from
    :func:`neuromech.metrics.gait_events`, at least two needed)."""
    from eom.params import total_mass
    from neuromech.params import PARAM_NAMES

    if strides is None:
        strides = gait_events(res)[leg].heel_strike
    strides = np.asarray(strides, float)
    if strides.ndim == 1 and strides.size < 2:
        raise ValueError(f"{strides.size} heel strike(s) of leg {leg}: a cycle needs two")
    P = dict(zip(PARAM_NAMES, np.asarray(res.p, float)))
    mass = float(total_mass(P))
    weight = mass * P["g"]
    sig = {}
    for j in JOINTS:
        sig[f"angle_{j}"] = np.degrees(res.x(f"{j}_{leg}"))
        sig[f"torque_{j}"] = res.y(f"tau_{j}_{leg}") / mass
    for ax in ("x", "y"):
        sig[f"grf_{ax}"] = (res.y(f"grf_heel_{ax}_{leg}") + res.y(f"grf_ball_{ax}_{leg}")) / weight
    for e in ("E_potential", "E_kinetic", "E_elastic"):
        sig[e] = res.y(e)
    return {k: gait.cycle_mean_sd(res.t, v, strides, n=n) for k, v in sig.items()}


def reference_curve(key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Human ``(pct, mean, sd)`` for a figure key, in the model's sign convention, closed at
    100 % (= 0 %)."""
    name, q = REFERENCE[key]
    ref = load_reference(name)
    pct = np.append(ref.gait_cycle_pct, 100.0)
    mean = ref.model_mean(q)
    sd = ref.model_sd(q)
    return pct, np.append(mean, mean[0]), np.append(sd, sd[0])


def correlation(key: str, model: gait.CycleStats) -> float:
    """R (eq. 14) of the model's mean cycle against the human mean for ``key``."""
    name, q = REFERENCE[key]
    ref = load_reference(name)
    return float(gait.max_cross_correlation(model.mean, ref.model_mean(q), model_pct=model.pct,
                                                reference_pct=ref.gait_cycle_pct))


def strides_text(k: int, leg: str = "r") -> str:
    """``"14 right-leg strides"``: how many strides of which leg a cycle figure averages (the
    summary's ``strides_analysed`` for the right leg's analysed strides)."""
    return f"{k} {'right' if leg == 'r' else 'left'}-leg stride{'s' * (k != 1)}"


def _band(ax, pct, mean, sd, colour, label):
    ax.fill_between(pct, mean - sd, mean + sd, color=colour, alpha=0.25, lw=0)
    ax.plot(pct, mean, color=colour, lw=1.8, label=label)


def _cycle_panel(ax, key: str, model: gait.CycleStats, ylabel: str, title: str, leg: str = "r") -> float:
    pr, mr, sr = reference_curve(key)
    _band(ax, pr, mr, np.nan_to_num(sr), HUMAN_COLOUR, "human mean ± SD")
    k = model.cycles.shape[0]
    _band(ax, model.pct, model.mean, model.sd, MODEL_COLOUR, f"model mean ± SD ({strides_text(k, leg)})")
    r = correlation(key, model)
    ax.text(0.03, 0.95, f"R = {r:.2f}", transform=ax.transAxes, va="top", fontsize=9,
            bbox=dict(boxstyle="round", fc="white", ec="0.7"))
    ax.set_title(title, fontsize=10)
    ax.set_ylabel(ylabel)
    ax.set_xlim(0, 100)
    ax.axhline(0, color="0.8", lw=0.6, zorder=0)
    return r


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    pyplot().close(fig)
    return path


def fig4_joints(model: Mapping[str, gait.CycleStats], path, title: str | None = None, leg: str = "r") -> Path:
    """Fig. 4: hip, knee and ankle angles (top) and torques (bottom) over the gait cycle,
    model mean ± SD over strides (of ``leg``, as :func:`cycle_data`) against the human mean ± SD,
    with R in each panel."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(11, 6.2), sharex=True)
    names = {"hip": ("hip flexion", "hip torque (+ = flexion)"), "knee": ("knee flexion", "knee torque (+ = flexion)"),
             "ankle": ("ankle dorsiflexion", "ankle torque (+ = dorsiflexion)")}
    for c, j in enumerate(JOINTS):
        _cycle_panel(axes[0, c], f"angle_{j}", model[f"angle_{j}"], "angle (deg)", names[j][0], leg)
        _cycle_panel(axes[1, c], f"torque_{j}", model[f"torque_{j}"], "torque (N m/kg)", names[j][1], leg)
        axes[1, c].set_xlabel("gait cycle (%)")
    axes[0, 0].legend(loc="lower left", fontsize=7)
    fig.suptitle(title or "Joint angles and torques (human: Winter 1991 angles, Dorschky 2019 moments)", fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


def fig5_grf(model: Mapping[str, gait.CycleStats], path, title: str | None = None, leg: str = "r") -> Path:
    """Fig. 5: horizontal and vertical ground reaction force over the gait cycle, model mean ±
    SD against Winter's (1991) mean ± SD, with R in each panel."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharex=True)
    _cycle_panel(axes[0], "grf_x", model["grf_x"], "force (BW)", "horizontal GRF (+ = forward)", leg)
    _cycle_panel(axes[1], "grf_y", model["grf_y"], "force (BW)", "vertical GRF", leg)
    for ax in axes:
        ax.set_xlabel("gait cycle (%)")
    axes[1].legend(loc="lower center", fontsize=7)
    fig.suptitle(title or "Ground reaction force (human: Winter 1991)", fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


def fig6_energy(model: Mapping[str, gait.CycleStats], path, title: str | None = None, leg: str = "r") -> Path:
    """Fig. 6: potential + kinetic, elastic and total (their sum) energy over the gait cycle,
    mean ± SD over strides.  Each curve is drawn relative to the minimum of its mean (the
    absolute level, mostly m g h, would hide the exchange)."""
    plt = pyplot()
    ep, ek, eel = (model[k].cycles for k in ("E_potential", "E_kinetic", "E_elastic"))
    pct = model["E_potential"].pct
    curves = {"potential + kinetic": ep + ek, "elastic": eel, "total": ep + ek + eel}
    colours = {"potential + kinetic": "tab:blue", "elastic": "tab:green", "total": "black"}
    fig, ax = plt.subplots(figsize=(7, 4.2))
    k = ep.shape[0]
    for name, c in curves.items():
        mean = c.mean(axis=0)
        sd = c.std(axis=0, ddof=1) if k > 1 else np.zeros_like(mean)
        _band(ax, pct, mean - mean.min(), sd, colours[name], name)
    ax.set_xlim(0, 100)
    ax.set_xlabel("gait cycle (%)")
    ax.set_ylabel("energy above its minimum (J)")
    ax.legend(fontsize=8)
    ax.set_title(title or f"Mechanical energy over the gait cycle ({strides_text(k, leg)})", fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


def fig3_cot_r(panels: Sequence[tuple], path, human_cot: tuple[float, float] | None = HUMAN_COT_BAND,
               title: str | None = None) -> Path:
    """Fig. 3: COT against mean R for the walkers in the speed band, one panel per
    participant.  ``panels``: ``(participant, cot (n,), mean_R (n,), optimum_index[, (cot, R)])``
    each (index None: no optimum marked; the optional pair: the optimum re-simulated, drawn as an
    open circle); ``human_cot``: the human COT band shaded (J/(N m))."""
    plt = pyplot()
    n = len(panels)
    if n == 0:
        raise ValueError("no panels")
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.2 * rows), squeeze=False)
    for ax, (who, cot, r, opt, *more) in zip(axes.flat, panels):
        resim = more[0] if more else None
        cot, r = np.asarray(cot, float), np.asarray(r, float)
        if cot.shape != r.shape:
            raise ValueError(f"participant {who}: {cot.shape} COT values for {r.shape} R values")
        if human_cot is not None:
            ax.axhspan(*human_cot, color="0.85", label=f"human COT {human_cot[0]:g}-{human_cot[1]:g}", zorder=0)
        ax.scatter(r, cot, s=9, color=MODEL_COLOUR, alpha=0.6, lw=0, label="walkers in speed band")
        if opt is not None:
            ax.scatter([r[opt]], [cot[opt]], s=90, marker="*", color="tab:red", zorder=3,
                       label=f"optimum (COT {cot[opt]:.3f}, R {r[opt]:.2f})")
        if resim is not None:
            ax.scatter([resim[1]], [resim[0]], s=70, marker="o", facecolors="none", edgecolors="tab:red", zorder=3,
                       label=f"re-simulated (COT {resim[0]:.3f}, R {resim[1]:.2f})")
        ax.set_title(f"participant {who}", fontsize=10)
        ax.set_xlabel("mean R")
        ax.set_ylabel("COT (J/(N m))")
        ax.legend(fontsize=6, loc="best")  # where it covers the fewest walkers
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(title or "Cost of transport against mean R", fontsize=11)
    fig.tight_layout()
    return _save(fig, path)
