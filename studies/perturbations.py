"""Robustness of the committed optima (issue 18): pushes, steps, slopes and parameter noise.

For every participant whose optimum walks its 20-s re-simulation, the study runs it again with:

* **pushes** on the trunk's centre of mass (:class:`neuromech.environment.Push`), each force of
  ``--push-forces`` (N; + forward) for ``--push-duration`` s, at ``--phases`` (% of the gait
  cycle) of the first right stride starting after 3 s (heel strike to heel strike);
* **steps** of the ground (:meth:`neuromech.environment.Ground.step`, a 1-cm ramp) of each of
  ``--steps`` (cm; < 0 down), the edge at ``--placements`` positions spread over one step length
  ahead of the hip at that heel strike;
* **slopes** of ``--slopes`` degrees (tilted gravity, from the start, for the study's duration);
* **parameter noise**: ``--noise-n`` random perturbations of SD ``--noise-sd`` of the optimum's
  28 parameters in the search's unit coordinates (:class:`optim.space.Scaling`,
  :func:`optim.space.perturbations`), each walked for the study's duration.

A pushed or stepped run lasts until ``--settle`` s after its perturbation; a run *survives* when it
completes (neither falls nor blows up).  Writes ``perturbations_survival`` (per participant:
survived / tried of each kind), ``perturbations_summary`` (per condition: survivors over the
participants), ``perturbations_runs.csv`` (every run's status, time and cause),
``perturbations_survival.png`` (every run, green survived, red fell) and ``perturbations_push.png``
(one recovered push: trunk pitch, GRF and hip torque beside the unperturbed stride).

    python -m studies.perturbations --results results --out OUT
    python -m studies.perturbations --participants WBDS01 --phases 25 --steps 2 --placements 0 --noise-n 2 --out OUT
"""

from __future__ import annotations

import csv
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from studies.common import Col, Study, Table, parser, study_from_args

NAME = "perturbations"
TITLE = "Survival of pushes, steps, slopes and parameter noise"
#: the first analysed stride starts at the first right heel strike after this time (s)
T_STEADY = 3.0


@dataclass(frozen=True)
class Grid:
    """The conditions of the study (units as the options: N, s, %, cm, degrees, -)."""

    push_forces: tuple[float, ...] = (100.0, -100.0)
    push_duration: float = 0.1
    phases: tuple[float, ...] = (0.0, 25.0, 50.0, 75.0)
    steps_cm: tuple[float, ...] = (1.0, -1.0, 2.0, -2.0)
    placements: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.8)
    slopes_deg: tuple[float, ...] = (2.0, -2.0)
    noise_n: int = 24
    noise_sd: float = 0.01
    settle: float = 8.0


@dataclass
class Trial:
    """One perturbed run of a participant's optimum."""

    participant: str
    kind: str          #: push, step, slope, noise
    condition: str     #: e.g. "+100 N x 0.1 s at 25 %"
    status: str
    t_end: float
    cause: str

    @property
    def survived(self) -> bool:
        return self.status == "completed"


def reference_stride(res) -> tuple[float, float, float, float]:
    """``(t_hs, stride_time, x_hip, step_length)`` of the first right stride starting after
    :data:`T_STEADY` s of the unperturbed run ``res`` (ValueError if it has none)."""
    from neuromech.metrics import gait_events

    hs = gait_events(res)["r"].heel_strike
    hs = hs[hs >= T_STEADY]
    if len(hs) < 2:
        raise ValueError(f"fewer than two right heel strikes after {T_STEADY:g} s")
    x = np.interp(hs[:2], res.t, res.x("x"))
    return float(hs[0]), float(hs[1] - hs[0]), float(x[0]), float(x[1] - x[0]) / 2.0


def noisy_parameters(p: np.ndarray, n: int, sd: float) -> list[np.ndarray]:
    """``n`` copies of the full parameter vector ``p`` with the 28 optimised parameters perturbed
    by SD ``sd`` in the search's unit coordinates (reproducible per ``p``)."""
    from neuromech.params import OPTIMISED, PARAM_INDEX
    from optim.space import Scaling, perturbations

    sc = Scaling()
    idx = [PARAM_INDEX[k] for k in OPTIMISED]
    u = sc.encode(np.asarray(p, float)[idx])
    out = []
    for up in perturbations(u, sd, n):
        q = np.array(p, float)
        q[idx] = sc.decode(up)
        out.append(q)
    return out


def _run(p, duration, cfg, pert, timeout):
    from neuromech.runner import simulate

    return simulate(p, duration, cfg, timeout=timeout, perturbations=pert)


def participant_trials(e, grid: Grid, study: Study, keep: dict) -> list[Trial]:
    """Every trial of ``grid`` for a walking study entry ``e``; ``keep`` receives the first
    recovered push's result (``{"push": (entry, push, res)}``) for the figure."""
    from neuromech.environment import Ground, Perturbations, Push

    cfg, timeout, duration = study.sim_config(e), study.timeout, study.duration
    trials = []

    def add(kind, cond, res):
        trials.append(Trial(e.name, kind, cond, res.status, float(res.t_end), "" if res.completed else res.cause))

    t_hs, stride, x_hip, step = reference_stride(e.res)
    for f in grid.push_forces:
        for ph in grid.phases:
            push = Push(t_hs + ph / 100.0 * stride, grid.push_duration, f)
            res = _run(e.params, push.at + push.duration + grid.settle, cfg, [push], timeout)
            add("push", f"{f:+g} N x {grid.push_duration:g} s at {ph:g} %", res)
            if res.completed and "push" not in keep:
                keep["push"] = (e, push, res)
    for h in grid.steps_cm:
        for k in grid.placements:
            edge = x_hip + k * step
            res = _run(e.params, t_hs + grid.settle, cfg, Ground.step(edge, h / 100.0), timeout)
            add("step", f"{h:+g} cm at {k:g} step", res)
    for a in grid.slopes_deg:
        add("slope", f"{a:+g} deg", _run(e.params, duration, cfg, Perturbations(slope_deg=a), timeout))
    for i, q in enumerate(noisy_parameters(e.params, grid.noise_n, grid.noise_sd)):
        add("noise", f"SD {grid.noise_sd:g} #{i + 1}", _run(q, duration, cfg, None, timeout))
    return trials


KINDS = ("push", "step", "slope", "noise")


def survival_table(trials: list[Trial], walkers: list, others: list) -> Table:
    cols = [Col(k, f"{k} survived", "s", aggregate=False) for k in KINDS] + [Col("all", "all", "s", aggregate=False)]
    t = Table(f"{NAME}_survival", TITLE + ": per participant", cols, aggregate=False)
    for e in walkers:
        mine = [r for r in trials if r.participant == e.name]
        vals = {}
        for k in (*KINDS, "all"):
            sel = [r for r in mine if k == "all" or r.kind == k]
            vals[k] = f"{sum(r.survived for r in sel)}/{len(sel)}" if sel else None
        t.add(e.name, vals)
    for e in others:
        t.add(e.name, {}, e.reason)
    t.notes.append("survived: the run completed (did not fall or blow up) until its end; see the module "
                   "docstring of studies/perturbations.py for the conditions")
    return t


def summary_table(trials: list[Trial]) -> Table:
    cols = [Col("survived", "survived", "s", aggregate=False), Col("n", "participants", ".0f", aggregate=False)]
    t = Table(f"{NAME}_summary", TITLE + ": per condition", cols, label_header="perturbation", aggregate=False)
    conds: dict[tuple[str, str], list[Trial]] = {}
    for r in trials:  # each magnitude over its phases or placements first, then each condition
        key = (r.kind, r.condition.split(" at ")[0] + (" (all)" if " at " in r.condition else "")
               if r.kind != "noise" else "parameter noise")
        conds.setdefault(key, []).append(r)
    for r in trials:
        if " at " in r.condition:
            conds.setdefault((r.kind, r.condition), []).append(r)
    for (kind, cond), rs in conds.items():
        t.add(f"{kind}: {cond}", {"survived": f"{sum(r.survived for r in rs)}/{len(rs)}",
                                  "n": len({r.participant for r in rs})})
    return t


def write_runs(trials: list[Trial], path: Path) -> Path:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["participant", "kind", "condition", "status", "t_end_s", "cause"])
        for r in trials:
            w.writerow([r.participant, r.kind, r.condition, r.status, f"{r.t_end:.4f}", r.cause])
    return path


def survival_figure(trials: list[Trial], names: list[str], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(KINDS), figsize=(16, 3.0 + 0.35 * max(1, len(names))),
                             gridspec_kw={"width_ratios": [max(1, len({r.condition for r in trials if r.kind == k}))
                                                           for k in KINDS]})
    for ax, kind in zip(axes, KINDS):
        conds = list(dict.fromkeys(r.condition for r in trials if r.kind == kind))
        grid = np.full((len(names), max(1, len(conds))), np.nan)
        for r in trials:
            if r.kind == kind:
                grid[names.index(r.participant), conds.index(r.condition)] = 1.0 if r.survived else 0.0
        ax.imshow(grid, cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
        ax.set_title(kind)
        ax.set_yticks(range(len(names)), names if ax is axes[0] else [""] * len(names))
        labels = [c.split(" #")[0] if kind == "noise" else c for c in conds]
        ax.set_xticks(range(len(conds)), labels if kind != "noise" else [""] * len(conds), rotation=90, fontsize=7)
    fig.suptitle("survival (green) and falls (red) of the committed optima")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def push_figure(keep: dict, path: Path) -> Path | None:
    """Trunk pitch, GRF and right hip torque of the first recovered push beside the unperturbed run."""
    if "push" not in keep:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    e, push, res = keep["push"]
    base = e.res
    a, b = push.at - 0.6, push.at + 2.4
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)

    def grf(r, ax_):
        return sum(r.y(f"grf_{pt}_{ax_}_{leg}") for pt in ("heel", "ball") for leg in ("r", "l"))

    series = [("trunk pitch [deg]", lambda r: np.degrees(r.x("pitch"))),
              ("GRF, both feet [N]", lambda r: grf(r, "y")),
              ("right hip torque [N m]", lambda r: r.y("tau_hip_r"))]
    for ax, (label, f) in zip(axes, series):
        for r, style, name in ((base, dict(color="0.6", lw=2), "unperturbed"), (res, dict(color="C3"), "pushed")):
            m = (r.t >= a) & (r.t <= b)
            ax.plot(r.t[m], f(r)[m], label=name, **style)
        if label.startswith("GRF"):
            for r, style in ((base, dict(color="0.6", ls="--")), (res, dict(color="C0", ls="--"))):
                m = (r.t >= a) & (r.t <= b)
                ax.plot(r.t[m], grf(r, "x")[m], **style)
            ax.text(0.01, 0.05, "dashed: horizontal", transform=ax.transAxes, fontsize=8)
        ax.axvspan(push.at, push.at + push.duration, color="C1", alpha=0.3)
        ax.set_ylabel(label)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{e.name}: push {push.fx:+g} N x {push.duration:g} s at {push.at:.2f} s (shaded), recovered")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def build(study: Study, out: Path, grid: Grid, log=print) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    entries = study.entries()
    walkers = [e for e in entries if e.walks]
    others = [e for e in entries if not e.walks]
    trials, keep = [], {}
    for e in walkers:
        t0 = time.perf_counter()
        try:
            mine = participant_trials(e, grid, study, keep)
        except ValueError as exc:
            e.reason = f"not studied: {exc}"
            others.append(e)
            continue
        trials += mine
        log(f"  {e.name}: {sum(r.survived for r in mine)}/{len(mine)} survived [{time.perf_counter() - t0:.1f} s]")
    walkers = [e for e in walkers if e not in others]
    paths = survival_table(trials, walkers, others).write(out) + summary_table(trials).write(out)
    paths.append(write_runs(trials, out / f"{NAME}_runs.csv"))
    if trials:
        paths.append(survival_figure(trials, [e.name for e in walkers], out / f"{NAME}_survival.png"))
    fig = push_figure(keep, out / f"{NAME}_push.png")
    if fig is not None:
        paths.append(fig)
    return paths


def _grid(args) -> Grid:
    from neuromech.cli import UsageError, integer, number, numbers

    try:
        return Grid(push_forces=tuple(numbers("--push-forces", args.push_forces, -2000, 2000)),
                    push_duration=number("--push-duration", args.push_duration, 0.0, 1.0, lo_open=True, unit="s"),
                    phases=tuple(numbers("--phases", args.phases, 0, 100)),
                    steps_cm=tuple(numbers("--steps", args.steps, -20, 20)),
                    placements=tuple(numbers("--placements", args.placements, 0, 1)),
                    slopes_deg=tuple(numbers("--slopes", args.slopes, -30, 30)),
                    noise_n=integer("--noise-n", args.noise_n, 0, 1000),
                    noise_sd=number("--noise-sd", args.noise_sd, 0.0, 1.0, lo_open=True),
                    settle=number("--settle", args.settle, 0.0, 100.0, lo_open=True, unit="s"))
    except UsageError:
        raise
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def main(argv: Sequence[str] | None = None) -> int:
    from neuromech.cli import run
    from studies.common import check_args

    ap = parser(f"python -m studies.{NAME}", __doc__)
    g = Grid()
    ap.add_argument("--push-forces", default=",".join(f"{v:g}" for v in g.push_forces),
                    help="push forces, N, + forward, comma-separated")
    ap.add_argument("--push-duration", default=f"{g.push_duration:g}", help="duration of every push, s")
    ap.add_argument("--phases", default=",".join(f"{v:g}" for v in g.phases),
                    help="push onsets, %% of the gait cycle from a right heel strike")
    ap.add_argument("--steps", default=",".join(f"{v:g}" for v in g.steps_cm), help="step heights, cm, < 0 down")
    ap.add_argument("--placements", default=",".join(f"{v:g}" for v in g.placements),
                    help="step edges ahead of the hip at the heel strike, in step lengths, in [0, 1]")
    ap.add_argument("--slopes", default=",".join(f"{v:g}" for v in g.slopes_deg), help="slopes, degrees, + uphill")
    ap.add_argument("--noise-n", default=str(g.noise_n), help="parameter perturbations per participant")
    ap.add_argument("--noise-sd", default=f"{g.noise_sd:g}", help="their SD in the search's unit coordinates")
    ap.add_argument("--settle", default=f"{g.settle:g}", help="time walked after a push or step, s")

    def body() -> int:
        args = check_args(ap.parse_args(argv))
        grid = _grid(args)
        study = study_from_args(args)
        t0 = time.perf_counter()
        paths = build(study, Path(args.out), grid)
        print(f"{ap.prog}: wrote {', '.join(str(p) for p in paths)} ({time.perf_counter() - t0:.1f} s)")
        return 0

    return run(ap.prog, body)


if __name__ == "__main__":
    sys.exit(main())
