"""Plots of a simulated run: :func:`plot_run` draws ``run.png`` (joint angles, vertical GRF,
HAT pitch over time).  The paper's figures (Figs. 3-6 over gait cycles) are in
:mod:`neuromech.figures`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from neuromech.figures import pyplot
from neuromech.metrics import body_weight, valid_part
from neuromech.outcome import Status
from neuromech.reference_data import load_reference

if TYPE_CHECKING:
    from neuromech.runner import SimResult

__all__ = ["plot_run"]


def plot_run(res: SimResult, path: Path) -> Path:
    """Figure of a run: joint angles (deg, data convention), vertical GRF (BW) and HAT pitch
    over time, with Winter's (1991) range (mean +- SD over the cycle) as a band."""
    plt = pyplot()
    winter = load_reference("winter1991")
    status = res.status
    res = valid_part(res)
    fig, axes = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    for ax, joint, q in zip(axes, ("hip", "knee", "ankle"),
                            ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg")):
        lo = np.min(winter.mean[q] - winter.sd[q])
        hi = np.max(winter.mean[q] + winter.sd[q])
        ax.axhspan(lo, hi, color="0.9", label="Winter 1991 range")
        for leg, style in (("r", "-"), ("l", "--")):
            ax.plot(res.t, np.degrees(res.x(f"{joint}_{leg}")), style, label=f"{joint} {leg}")
        ax.set_ylabel(f"{joint} (deg)")
        ax.legend(loc="upper right", fontsize=7)
    weight = body_weight(res.p)
    for leg, style in (("r", "-"), ("l", "--")):
        axes[3].plot(res.t, (res.y(f"grf_heel_y_{leg}") + res.y(f"grf_ball_y_{leg}")) / weight, style, label=leg)
    axes[3].set_ylabel("vertical GRF (BW)")
    axes[3].legend(loc="upper right", fontsize=7)
    axes[4].plot(res.t, np.degrees(res.x("pitch")))
    axes[4].set_ylabel("HAT pitch (deg)")
    axes[4].set_xlabel("time (s)")
    title = f"walked {res.t_end:.2f} s" + ("" if status == Status.COMPLETED else f", {status}: {res.cause}")
    fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
