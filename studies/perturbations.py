"""Robustness of the committed optima (issue 18): pushes, steps, a bump, start speeds, slopes and
parameter noise.

For every participant whose optimum walks its re-simulation (``--duration``, 20 s), the study runs
it again with:

* **pushes** on the trunk's centre of mass (:class:`neuromech.environment.Push`), each
  ``FORCE:DURATION`` of ``--pushes`` (N, + forward; s), at ``--phases`` (% of the gait cycle) of
  the first right stride starting after 3 s (heel strike to heel strike);
* **steps** of the ground (:meth:`neuromech.environment.Ground.step`, a 1-cm ramp) of each of
  ``--steps`` (cm; < 0 down), the edge at ``--placements`` positions spread over one step length
  ahead of the hip at that heel strike;
* **bumps** (:meth:`neuromech.environment.Ground.bump`), each ``HEIGHT:LENGTH`` of ``--bumps``
  (cm, m), at the same placements;
* **start speeds**: the start state (:func:`neuromech.runner.initial_state`) at each of
  ``--speeds`` m/s instead of 1.3, walked for the study's duration;
* **slopes** of ``--slopes`` degrees (tilted gravity, from the start, for the study's duration);
* **parameter noise**: ``--noise-n`` random perturbations of SD ``--noise-sd`` of the optimum's
  28 parameters in the search's unit coordinates (:class:`optim.space.Scaling`,
  :func:`optim.space.perturbations`), each walked for the study's duration.

The default grid is the issue's: pushes of +-50 N and +-100 N for 0.1 s and +-100 N for 0.2 s
(20 N s) at 0, 25, 50, 75 %; steps of +-1 and +-2 cm and a bump of 2 cm x 0.3 m at 0, 0.2, 0.4,
0.6, 0.8 step lengths; starts at 1.0 and 1.5 m/s; +-2 degrees; 24 draws of SD 0.01.  ``--quick``
runs one condition of each kind (and 6-s walks unless ``--duration`` is given), for tests.

A pushed, stepped or bumped run lasts until ``--settle`` s after its perturbation; a run
*survives* when it completes (neither falls nor blows up).  Writes ``perturbations_survival``
(per participant: survived / tried of each kind, and whether the optimum meets the issue's bar),
``perturbations_summary`` (per condition: survivors over the participants, and by phase or
placement), both as CSV, Markdown and JSON; ``perturbations_runs.csv`` (every run's status, time
and cause); ``perturbations_grid.png`` (survivors over push impulse x gait phase and over step
height x placement), ``perturbations_survival.png`` (every run, green survived, red fell) and
``perturbations_push.png`` (one recovered push, the largest: trunk pitch, GRF and hip torque
beside the unperturbed stride).

    python -m studies.perturbations --results results --out OUT
    python -m studies.perturbations --results results --out OUT --quick --participants WBDS01
    python -m studies.perturbations --participants WBDS01 --pushes 100:0.1 --phases 25 --steps 2 --placements 0 \
        --bumps "" --speeds "" --noise-n 2 --out OUT
"""

from __future__ import annotations

import csv
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from studies.common import DURATION, Col, Study, Table, parser, study_from_args

NAME = "perturbations"
TITLE = "Survival of pushes, steps, bumps, start speeds, slopes and parameter noise"
#: the first analysed stride starts at the first right heel strike after this time (s)
T_STEADY = 3.0
#: the study's duration with ``--quick`` (s), unless ``--duration`` is given
QUICK_DURATION = 6.0


@dataclass(frozen=True)
class Grid:
    """The conditions of the study (units as the options: N, s, %, cm, m, m/s, degrees, -)."""

    pushes: tuple[tuple[float, float], ...] = ((50.0, 0.1), (-50.0, 0.1), (100.0, 0.1), (-100.0, 0.1),
                                               (100.0, 0.2), (-100.0, 0.2))  #: (force N, duration s)
    phases: tuple[float, ...] = (0.0, 25.0, 50.0, 75.0)
    steps_cm: tuple[float, ...] = (1.0, -1.0, 2.0, -2.0)
    placements: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.8)
    bumps: tuple[tuple[float, float], ...] = ((2.0, 0.3),)  #: (height cm, length m)
    speeds: tuple[float, ...] = (1.0, 1.5)
    slopes_deg: tuple[float, ...] = (2.0, -2.0)
    noise_n: int = 24
    noise_sd: float = 0.01
    settle: float = 8.0


#: one condition of each kind, for tests (``--quick``)
QUICK = Grid(pushes=((100.0, 0.1),), phases=(25.0,), steps_cm=(-2.0,), placements=(0.4,), bumps=((2.0, 0.3),),
             speeds=(1.0,), slopes_deg=(2.0,), noise_n=2, settle=1.5)


@dataclass
class Trial:
    """One perturbed run of a participant's optimum: ``level`` the magnitude (e.g. ``"+100 N x
    0.1 s"``), ``at`` where it acts (the push's phase, %, or the edge's placement, step lengths;
    None for the others), ``condition`` both (e.g. ``"+100 N x 0.1 s at 25 %"``)."""

    participant: str
    kind: str          #: push, step, bump, speed, slope, noise
    level: str
    at: float | None
    status: str
    t_end: float
    cause: str
    size: float | None = None  #: the push's impulse (N s), the step's or bump's height (cm)

    @property
    def condition(self) -> str:
        if self.at is None:
            return self.level
        return f"{self.level} at {self.at:g} " + ("%" if self.kind == "push" else "step")

    @property
    def survived(self) -> bool:
        return self.status == "completed"


def push_level(force: float, duration: float) -> str:
    return f"{force:+g} N x {duration:g} s"


def step_level(height_cm: float) -> str:
    return f"{height_cm:+g} cm"


def bump_level(height_cm: float, length: float) -> str:
    return f"{height_cm:g} cm x {length:g} m"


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


def _run(p, duration, cfg, pert, timeout, x0=None):
    from neuromech.runner import simulate

    return simulate(p, duration, cfg, x0=x0, timeout=timeout, perturbations=pert)


def participant_trials(e, grid: Grid, study: Study, keep: dict) -> list[Trial]:
    """Every trial of ``grid`` for a walking study entry ``e``; ``keep`` receives the recovered
    push of the largest impulse seen so far (``{"push": (entry, push, res)}``) for the figure."""
    from neuromech.environment import Ground, Perturbations, Push
    from neuromech.runner import initial_state

    cfg, timeout, duration = study.sim_config(e), study.timeout, study.duration
    trials = []

    def add(kind, level, at, res, size=None):
        trials.append(Trial(e.name, kind, level, at, res.status, float(res.t_end),
                            "" if res.completed else res.cause, size))

    t_hs, stride, x_hip, step = reference_stride(e.res)
    for f, d in grid.pushes:
        for ph in grid.phases:
            push = Push(t_hs + ph / 100.0 * stride, d, f)
            res = _run(e.params, push.at + push.duration + grid.settle, cfg, [push], timeout)
            add("push", push_level(f, d), ph, res, f * d)
            best = keep.get("push")
            if res.completed and (best is None or abs(f * d) > abs(best[1].fx * best[1].duration)):
                keep["push"] = (e, push, res)
    for h in grid.steps_cm:
        for k in grid.placements:
            res = _run(e.params, t_hs + grid.settle, cfg, Ground.step(x_hip + k * step, h / 100.0), timeout)
            add("step", step_level(h), k, res, h)
    for h, length in grid.bumps:
        for k in grid.placements:
            res = _run(e.params, t_hs + grid.settle, cfg, Ground.bump(x_hip + k * step, h / 100.0, length), timeout)
            add("bump", bump_level(h, length), k, res, h)
    for v in grid.speeds:
        res = _run(e.params, duration, cfg, None, timeout, x0=initial_state(e.params, cfg, speed=v))
        add("speed", f"start at {v:g} m/s", None, res)
    for a in grid.slopes_deg:
        add("slope", f"{a:+g} deg for {duration:g} s", None,
            _run(e.params, duration, cfg, Perturbations(slope_deg=a), timeout))
    for i, q in enumerate(noisy_parameters(e.params, grid.noise_n, grid.noise_sd)):
        add("noise", f"SD {grid.noise_sd:g} #{i + 1}", None, _run(q, duration, cfg, None, timeout))
    return trials


KINDS = ("push", "step", "bump", "speed", "slope", "noise")


def meets_issue_bar(mine: list[Trial]) -> bool | None:
    """Issue 18's bar for one optimum: every push of 100 N x 0.1 s, forward and backward, at four
    or more phases, every step of +2 and -2 cm at five or more placements and the slopes of +2 and
    -2 degrees survived, and at least 22 of 24 noisy copies (11/12 of them when more were tried);
    None when the trials lack any of these (a reduced grid)."""
    def sel(kind, levels):
        return {lv: [r for r in mine if r.kind == kind and r.level == lv] for lv in levels}

    pushes = sel("push", (push_level(100, 0.1), push_level(-100, 0.1)))
    steps = sel("step", (step_level(2), step_level(-2)))
    slopes = [r for r in mine if r.kind == "slope" and r.level.split(" deg")[0] in ("+2", "-2")]
    noise = [r for r in mine if r.kind == "noise"]
    if (any(len(rs) < 4 for rs in pushes.values()) or any(len(rs) < 5 for rs in steps.values())
            or len({r.level for r in slopes}) < 2 or len(noise) < 24):
        return None
    must = [r for rs in (*pushes.values(), *steps.values(), slopes) for r in rs]
    return all(r.survived for r in must) and sum(r.survived for r in noise) >= math.ceil(22 / 24 * len(noise))


def survival_table(trials: list[Trial], walkers: list, others: list) -> Table:
    cols = ([Col(k, f"{k} survived", "s", aggregate=False) for k in KINDS] + [Col("all", "all", "s", aggregate=False)]
            + [Col("bar", "meets the issue's bar", "s", aggregate=False)])
    t = Table(f"{NAME}_survival", TITLE + ": per participant", cols, aggregate=False)
    for e in walkers:
        mine = [r for r in trials if r.participant == e.name]
        vals = {}
        for k in (*KINDS, "all"):
            sel = [r for r in mine if k == "all" or r.kind == k]
            vals[k] = f"{sum(r.survived for r in sel)}/{len(sel)}" if sel else None
        bar = meets_issue_bar(mine)
        vals["bar"] = None if bar is None else ("yes" if bar else "no")
        t.add(e.name, vals)
    for e in others:
        t.add(e.name, {}, e.reason)
    t.notes.append("survived: the run completed (did not fall or blow up) until its end; see the module "
                   "docstring of studies/perturbations.py for the conditions")
    t.notes.append("the issue's bar: every +-100 N x 0.1 s push, every +-2 cm step and every slope survived, "
                   "and >= 22 of 24 noisy copies")
    return t


def summary_table(trials: list[Trial]) -> Table:
    cols = [Col("survived", "survived", "s", aggregate=False), Col("by", "by phase or placement", "s", aggregate=False),
            Col("n", "participants", ".0f", aggregate=False)]
    t = Table(f"{NAME}_summary", TITLE + ": per condition", cols, label_header="perturbation", aggregate=False)
    levels: dict[tuple[str, str], list[Trial]] = {}
    for r in trials:  # each magnitude over its phases or placements, the noise over its copies
        levels.setdefault((r.kind, "parameter noise" if r.kind == "noise" else r.level), []).append(r)
    for (kind, level), rs in levels.items():
        n = len({r.participant for r in rs})
        by = ""
        ats = list(dict.fromkeys(r.at for r in rs if r.at is not None))
        if ats:
            counts = [sum(r.survived for r in rs if r.at == a) for a in ats]
            unit = "%" if kind == "push" else "step lengths"
            by = f"{', '.join(map(str, counts))} of {n} at {', '.join(f'{a:g}' for a in ats)} {unit}"
        t.add(f"{kind}: {level}", {"survived": f"{sum(r.survived for r in rs)}/{len(rs)}", "by": by, "n": n})
    t.notes.append("pushes at % of the first right stride after 3 s; steps' and bumps' edges in step lengths "
                   "ahead of the hip at that heel strike")
    return t


def write_runs(trials: list[Trial], path: Path) -> Path:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["participant", "kind", "condition", "level", "at", "status", "t_end_s", "cause"])
        for r in trials:
            w.writerow([r.participant, r.kind, r.condition, r.level, "" if r.at is None else f"{r.at:g}", r.status,
                        f"{r.t_end:.4f}", r.cause])
    return path


def grid_figure(trials: list[Trial], n_participants: int, path: Path) -> Path | None:
    """Survivors (of the participants) over push impulse x gait phase and over step (and bump)
    height x placement, one heat map each."""
    panels = [(k, [r for r in trials if r.kind in k]) for k in (("push",), ("step", "bump"))]
    panels = [(k, rs) for k, rs in panels if rs]
    if not panels:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 4.5), squeeze=False)
    for ax, (kinds, rs) in zip(axes[0], panels):
        size = {r.level: r.size for r in rs}
        if kinds == ("push",):
            rows = sorted(size, key=lambda lv: (-size[lv], lv))
            labels = [f"{size[lv]:+.3g} N s ({lv})" for lv in rows]
            xlabel, title = "push onset [% of the gait cycle]", "push impulse x gait phase"
        else:
            steps = sorted({r.level for r in rs if r.kind == "step"}, key=lambda lv: -size[lv])
            bumps = sorted({r.level for r in rs if r.kind == "bump"})
            rows = steps + bumps
            labels = [f"step {lv}" for lv in steps] + [f"bump {lv}" for lv in bumps]
            xlabel, title = "edge ahead of the hip [step lengths]", "step height x placement"
        cols = sorted({r.at for r in rs})
        grid = np.full((len(rows), len(cols)), np.nan)
        tried = np.zeros_like(grid)
        for r in rs:
            i, j = rows.index(r.level), cols.index(r.at)
            grid[i, j] = (0.0 if np.isnan(grid[i, j]) else grid[i, j]) + r.survived
            tried[i, j] += 1
        ax.imshow(grid / np.maximum(tried, 1), cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
        for i in range(len(rows)):
            for j in range(len(cols)):
                if tried[i, j]:
                    ax.text(j, i, f"{grid[i, j]:.0f}/{tried[i, j]:.0f}", ha="center", va="center", fontsize=9)
        ax.set_xticks(range(len(cols)), [f"{c:g}" for c in cols])
        ax.set_yticks(range(len(rows)), labels, fontsize=8)
        ax.set_xlabel(xlabel)
        ax.set_title(title)
    fig.suptitle(f"survivors of {n_participants} committed optima (green: all, red: none)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def survival_figure(trials: list[Trial], names: list[str], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kinds = [k for k in KINDS if any(r.kind == k for r in trials)]
    fig, axes = plt.subplots(1, len(kinds), figsize=(18, 3.0 + 0.35 * max(1, len(names))), squeeze=False,
                             gridspec_kw={"width_ratios": [len({r.condition for r in trials if r.kind == k})
                                                           for k in kinds]})
    axes = list(axes[0])
    for ax, kind in zip(axes, kinds):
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
    """Trunk pitch, GRF and right hip torque of the recovered push in ``keep`` beside the unperturbed
    run over the same time (the stride of the push and those after it)."""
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


def build(study: Study, out: Path, grid: Grid | None = None, log=print) -> list[Path]:
    """Run ``grid`` (default: the issue's, :class:`Grid`) on every walking optimum of ``study`` and
    write the tables and figures into ``out`` (see the module docstring); returns the paths."""
    grid = Grid() if grid is None else grid
    out = Path(out)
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
        fig = grid_figure(trials, len(walkers), out / f"{NAME}_grid.png")
        if fig is not None:
            paths.append(fig)
        paths.append(survival_figure(trials, [e.name for e in walkers], out / f"{NAME}_survival.png"))
    fig = push_figure(keep, out / f"{NAME}_push.png")
    if fig is not None:
        paths.append(fig)
    return paths


def _values(flag: str, text: str, lo: float, hi: float) -> tuple[float, ...]:
    """A comma-separated list of numbers in [lo, hi]; "" or "none": no conditions of the kind."""
    from neuromech.cli import numbers

    return () if str(text).strip().lower() in ("", "none") else tuple(numbers(flag, text, lo, hi))


def _pairs(flag: str, text: str, first: tuple[float, float], second: tuple[float, float],
           what: str) -> tuple[tuple[float, float], ...]:
    """``A:B,A:B,...`` with A in ``first`` and B in ``second`` (B > its lower bound); "" or "none": none."""
    from neuromech.cli import UsageError, number

    if str(text).strip().lower() in ("", "none"):
        return ()
    out = []
    for part in str(text).split(","):
        ab = part.split(":")
        if len(ab) != 2:
            raise UsageError(f"{flag}: expected comma-separated {what}, got {part.strip()!r}")
        out.append((number(flag, ab[0].strip(), *first), number(flag, ab[1].strip(), *second, lo_open=True)))
    return tuple(out)


def _grid(args) -> Grid:
    """The grid of the command line: ``--quick``'s or the issue's, with the options given."""
    from dataclasses import replace

    from neuromech.cli import UsageError, integer, number

    g = QUICK if args.quick else Grid()
    parse = {"pushes": lambda v: _pairs("--pushes", v, (-2000, 2000), (0.0, 1.0), "FORCE:DURATION (N:s)"),
             "phases": lambda v: _values("--phases", v, 0, 100),
             "steps_cm": lambda v: _values("--steps", v, -20, 20),
             "placements": lambda v: _values("--placements", v, 0, 1),
             "bumps": lambda v: _pairs("--bumps", v, (-20, 20), (0.0, 5.0), "HEIGHT:LENGTH (cm:m)"),
             "speeds": lambda v: _values("--speeds", v, 0.3, 3.0),
             "slopes_deg": lambda v: _values("--slopes", v, -30, 30),
             "noise_n": lambda v: integer("--noise-n", v, 0, 1000),
             "noise_sd": lambda v: number("--noise-sd", v, 0.0, 1.0, lo_open=True),
             "settle": lambda v: number("--settle", v, 0.0, 100.0, lo_open=True, unit="s")}
    try:
        return replace(g, **{k: fn(getattr(args, k)) for k, fn in parse.items() if getattr(args, k) is not None})
    except UsageError:
        raise
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _pair_text(pairs) -> str:
    return ",".join(f"{a:g}:{b:g}" for a, b in pairs)


def main(argv: Sequence[str] | None = None) -> int:
    from neuromech.cli import run
    from studies.common import check_args

    ap = parser(f"python -m studies.{NAME}", __doc__)
    g = Grid()
    ap.set_defaults(duration=None)  # --quick walks QUICK_DURATION s unless --duration is given

    def opt(flag, dest, default, help_):
        ap.add_argument(flag, dest=dest, default=None, help=f"{help_} (default {default or 'none'!r})")

    opt("--pushes", "pushes", _pair_text(g.pushes), "pushes FORCE:DURATION, N (+ forward) : s, comma-separated")
    opt("--phases", "phases", ",".join(f"{v:g}" for v in g.phases),
        "push onsets, %% of the gait cycle from a right heel strike")
    opt("--steps", "steps_cm", ",".join(f"{v:g}" for v in g.steps_cm), "step heights, cm, < 0 down")
    opt("--placements", "placements", ",".join(f"{v:g}" for v in g.placements),
        "step and bump edges ahead of the hip at the heel strike, in step lengths, in [0, 1]")
    opt("--bumps", "bumps", _pair_text(g.bumps), "bumps HEIGHT:LENGTH, cm : m, comma-separated")
    opt("--speeds", "speeds", ",".join(f"{v:g}" for v in g.speeds), "start speeds, m/s (the default start: 1.3)")
    opt("--slopes", "slopes_deg", ",".join(f"{v:g}" for v in g.slopes_deg), "slopes, degrees, + uphill")
    opt("--noise-n", "noise_n", str(g.noise_n), "parameter perturbations per participant")
    opt("--noise-sd", "noise_sd", f"{g.noise_sd:g}", "their SD in the search's unit coordinates")
    opt("--settle", "settle", f"{g.settle:g}", "time walked after a push, step or bump, s")
    ap.add_argument("--quick", action="store_true",
                    help=f"one condition of each kind and {QUICK_DURATION:g}-s walks (unless --duration is given), "
                         "for tests; the options above still apply")

    def body() -> int:
        args = ap.parse_args(argv)
        if args.duration is None:
            args.duration = str(QUICK_DURATION if args.quick else DURATION)
        args = check_args(args)
        grid = _grid(args)
        study = study_from_args(args)
        t0 = time.perf_counter()
        paths = build(study, Path(args.out), grid)
        print(f"{ap.prog}: wrote {', '.join(str(p) for p in paths)} ({time.perf_counter() - t0:.1f} s)")
        return 0

    return run(ap.prog, body)


if __name__ == "__main__":
    sys.exit(main())
