"""Animation of a simulated walk: stick figure, muscles and clutch units, GRF arrows.

The seven segments are drawn as a stick figure (right leg dark blue, left leg light blue, as the
legend says); each leg's
nine muscle-tendon units (three Hill-type muscles, six clutch springs, :mod:`neuromech.mtu`)
as lines beside the joints they span -- behind or in front as their moment arms act (a unit
that a + rotation lengthens lies on the side that opens) -- coloured and thickened by their
force over F_max; the ground reaction force of each foot as an arrow at its centre of
pressure (the resultant of heel and ball forces, :func:`neuromech.opensim_export.foot_loads`;
1 body weight = ``GRF_SCALE`` m); a time label.  The view follows the hip.  A walker that
falls or blows up is animated up to that moment, and the command says so (``outcome_line``).

The units' lines are a picture, not geometry: the model's moment arms are constant and its
units have no paths.

Output: GIF through matplotlib's Pillow writer; ``.mp4`` through ffmpeg where it is installed.
A GIF plays at the nearest rate its whole-centisecond frame delays allow (:func:`gif_fps`: 30 fps
plays at 33.3, at most 50), and its frames are chosen at that rate, so it lasts as long as the
walk; the command prints the frames, rate and length.

Command line::

    python -m neuromech.animate --participant 1 --params FILE --duration D --out walk.gif
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from eom.params import BODY_PARAM_NAMES, N_BODY_PARAMS, total_mass
from neuromech import mtu
from neuromech.opensim_export import foot_loads

GRF_SCALE = 0.6          # m of arrow per body weight
UNIT_OFFSET = 0.045      # m beside the bone
LEG_COLOURS = {"r": "tab:blue", "l": "lightsteelblue"}
LEG_NAMES = {"r": "right", "l": "left"}
_JOINT_SEGMENTS = {"hip": ("hat", "thigh"), "knee": ("thigh", "shank"), "ankle": ("shank", "foot")}


def _axes(angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit x and y axes (n x 2) of frames turned counter-clockwise by ``angle`` (n,)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c, s], -1), np.stack([-s, c], -1)


def stick_points(q: np.ndarray, p) -> dict[str, np.ndarray]:
    """World positions (n x 2) of hip, shoulder and per leg knee, ankle, heel and ball, plus
    the segment axes ``ax_<segment>``/``ay_<segment>``, from coordinates ``q`` (n x 9, as
    :data:`eom.derive.COORDINATES`) and body parameters ``p`` (vector, first 21 entries)."""
    q = np.atleast_2d(np.asarray(q, float))
    P = dict(zip(BODY_PARAM_NAMES, np.asarray(p, float).ravel()[:N_BODY_PARAMS]))
    hip = q[:, 0:2]
    tx, ty = _axes(-q[:, 2])
    out = {"hip": hip, "shoulder": hip + P["l_hat"] * ty, "ax_hat": tx, "ay_hat": ty}
    for leg, i in (("r", 3), ("l", 6)):
        a_thigh = q[:, i] - q[:, 2]
        a_shank = a_thigh - q[:, i + 1]
        a_foot = a_shank + q[:, i + 2]
        (ax_t, ay_t), (ax_s, ay_s), (ax_f, ay_f) = _axes(a_thigh), _axes(a_shank), _axes(a_foot)
        knee = hip - P["l_thigh"] * ay_t
        ankle = knee - P["l_shank"] * ay_s
        out.update({f"knee_{leg}": knee, f"ankle_{leg}": ankle,
                    f"heel_{leg}": ankle + P["heel_x"] * ax_f + P["heel_y"] * ay_f,
                    f"ball_{leg}": ankle + P["ball_x"] * ax_f + P["ball_y"] * ay_f,
                    f"ax_thigh_{leg}": ax_t, f"ay_thigh_{leg}": ay_t, f"ax_shank_{leg}": ax_s,
                    f"ay_shank_{leg}": ay_s, f"ax_foot_{leg}": ax_f, f"ay_foot_{leg}": ay_f})
    return out


def _side(joint: str, s: int) -> int:
    """+1 = in front of the joint (segment x), -1 = behind, for a unit that a + rotation of
    ``joint`` lengthens (s = +1) or shortens: hip flexion and ankle dorsiflexion open the
    back, knee flexion the front."""
    return s if joint == "knee" else -s


def unit_paths(pts: dict[str, np.ndarray], leg: str, p) -> dict[str, np.ndarray]:
    """Polyline (n x k x 2) of each unit of ``leg``: from its origin on the segment above its
    upper joint, beside each joint it spans, to its insertion on the segment below."""
    P = dict(zip(BODY_PARAM_NAMES, np.asarray(p, float).ravel()[:N_BODY_PARAMS]))
    joint_pos = {"hip": pts["hip"], "knee": pts[f"knee_{leg}"], "ankle": pts[f"ankle_{leg}"]}
    seg_len = {"hat": P["c_hat"], "thigh": P["l_thigh"], "shank": P["l_shank"]}

    def axes(seg):
        return (pts["ax_hat"], pts["ay_hat"]) if seg == "hat" else (pts[f"ax_{seg}_{leg}"], pts[f"ay_{seg}_{leg}"])

    paths = {}
    order = ("hip", "knee", "ankle")
    for u in mtu.UNITS:
        spans = sorted(u.spans, key=lambda js: order.index(js[0]))
        d = UNIT_OFFSET * (1.0 + 0.25 * (len(spans) - 1))     # biarticulars a little further out
        top, bottom = spans[0], spans[-1]
        seg_above, seg_below = _JOINT_SEGMENTS[top[0]][0], _JOINT_SEGMENTS[bottom[0]][1]
        ax_a, ay_a = axes(seg_above)
        side = _side(*top)
        # segment y axes point from the distal joint towards the proximal end
        origin = joint_pos[top[0]] + 0.45 * seg_len[seg_above] * ay_a + side * d * ax_a
        line = [origin]
        for j, s in spans:
            ax_j, _ = axes(_JOINT_SEGMENTS[j][1])
            line.append(joint_pos[j] + _side(j, s) * d * ax_j)
        if seg_below == "foot":
            ax_f, ay_f = axes("foot")
            ankle = joint_pos["ankle"]
            if _side(*bottom) < 0:    # calf units: to the heel
                ins = ankle + P["heel_x"] * ax_f + 0.4 * P["heel_y"] * ay_f
            else:                     # dorsiflexors: onto the instep
                ins = ankle + 0.45 * P["ball_x"] * ax_f + 0.2 * P["ball_y"] * ay_f
        else:
            ax_b, ay_b = axes(seg_below)
            ins = joint_pos[bottom[0]] - 0.35 * seg_len[seg_below] * ay_b + _side(*bottom) * d * ax_b
        line.append(ins)
        paths[u.name] = np.stack(line, axis=1)
    return paths


def gif_fps(fps: float) -> float:
    """The frame rate a GIF can play: its frame delays are whole centiseconds, and viewers
    slow delays below 2 cs down to 10 cs, so ``fps`` becomes ``100 / round(100 / fps)``, at
    most 50 (25 stays 25, 30 becomes 33.3, 60 becomes 50)."""
    return 100.0 / max(2, round(100.0 / fps))


def frame_times(t0: float, t_end: float, fps: float, speed: float = 1.0) -> np.ndarray:
    """Simulated times of the frames of a video of ``t0``-``t_end`` played at ``fps`` and
    ``speed`` x real time: every ``speed / fps`` s from ``t0``, the last at or before ``t_end``
    (so the video lasts the simulated time / ``speed``, plus the last frame's own delay)."""
    h = speed / fps
    return t0 + h * np.arange(int(np.floor((t_end - t0) / h + 1e-9)) + 1)


def frame_data(res, fps: float = 25.0, speed: float = 1.0) -> dict:
    """What the frames show, sampled at ``fps`` frames per second of video played at ``speed``
    x real time (:func:`frame_times`, each frame the recorded sample nearest its time): times,
    stick points, unit paths and forces/F_max, GRF arrows (BW)."""
    from eom.body import load_body
    from neuromech.params import PARAM_NAMES
    from neuromech.walker import state_layout

    if fps <= 0 or speed <= 0:
        raise ValueError("fps and speed must be positive")
    t = np.asarray(res.t, float)
    times = frame_times(t[0], t[-1], fps, speed)
    right = np.clip(np.searchsorted(t, times), 0, t.size - 1)
    left = np.clip(right - 1, 0, t.size - 1)
    idx = np.where(np.abs(t[left] - times) <= np.abs(t[right] - times), left, right)
    L = state_layout(res.cfg)
    q, qd = res.X[:, L["q"]], res.X[:, L["qd"]]
    P = dict(zip(PARAM_NAMES, np.asarray(res.p, float)))
    weight = float(total_mass(P)) * P["g"]
    pb = np.asarray(res.p, float)[:N_BODY_PARAMS]
    grf = np.column_stack([res.y(f"grf_{pt}_{ax}_{leg}") for leg in ("r", "l") for pt in ("heel", "ball")
                           for ax in ("x", "y")])[idx]
    cpos = np.array(load_body()["contact_points"].map(idx.size)(q[idx].T, qd[idx].T, pb)[0]).T
    loads = foot_loads(grf, cpos)
    pts = stick_points(q[idx], res.p)
    units = {leg: unit_paths(pts, leg, res.p) for leg in ("r", "l")}
    act = {leg: {u.name: res.y(f"force_{u.name}_{leg}")[idx] / P[f"{u.name}_f_max"] for u in mtu.UNITS}
           for leg in ("r", "l")}
    return {"t": t[idx], "fps": fps, "points": pts, "units": units, "force_frac": act,
            "grf": {leg: (F / weight, pt) for leg, (F, pt) in loads.items()}, "samples": idx}


def animate(res, out: str | Path, fps: float = 25.0, speed: float = 1.0, title: str | None = None,
            dpi: int = 90) -> Path:
    """Write the animation of ``res`` to ``out`` (``.gif``: Pillow; ``.mp4``: ffmpeg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation, cm, colors

    out = Path(out)
    suffix = out.suffix.lower()
    if suffix == ".gif":
        fps = gif_fps(fps)
        writer = _gif_writer()(fps=fps)
    elif suffix == ".mp4":
        if not animation.writers.is_available("ffmpeg"):
            raise RuntimeError("writing .mp4 needs ffmpeg on the PATH; write a .gif instead")
        writer = animation.FFMpegWriter(fps=fps)
    else:
        raise ValueError(f"{out}: the output must be .gif or .mp4")
    d = frame_data(res, fps, speed)
    pts, n = d["points"], d["t"].size
    cmap, norm = matplotlib.colormaps["plasma_r"], colors.Normalize(0.0, 1.0)
    fig, ax = plt.subplots(figsize=(7.0, 5.6))
    ax.set_aspect("equal")
    ax.set_ylim(-0.1, 1.7)
    ax.set_yticks([])
    ax.axhline(0.0, color="0.3", lw=1.5)
    x_all = pts["hip"][:, 0]
    ticks = np.arange(np.floor(x_all.min()) - 2, np.ceil(x_all.max()) + 3, 0.5)
    ax.plot(ticks, np.zeros_like(ticks), "|", color="0.3", ms=8)
    ax.set_xlabel("x (m)")
    fig.colorbar(cm.ScalarMappable(norm, cmap), ax=ax, shrink=0.7, label="unit force / F_max")
    ax.set_title(title or "neuromech walker", fontsize=10)
    bones = {}
    for leg in ("l", "r"):       # left behind, right in front
        bones[leg] = ax.plot([], [], "-o", color=LEG_COLOURS[leg], lw=3, ms=3, zorder=3,
                             label=f"{LEG_NAMES[leg]} leg")[0]
    ax.legend(handles=[bones["r"], bones["l"]], loc="upper right", fontsize=8, framealpha=0.8)
    trunk = ax.plot([], [], "-o", color="0.15", lw=5, ms=4, zorder=3)[0]
    unit_lines = {(leg, u): ax.plot([], [], "-", lw=1.5, solid_capstyle="round", zorder=4)[0]
                  for leg in ("l", "r") for u in d["units"][leg]}
    arrows = {leg: ax.annotate("", xy=(0, 0), xytext=(0, 0), zorder=5,
                               arrowprops=dict(arrowstyle="-|>", color="tab:red", lw=2))
              for leg in ("l", "r")}
    label = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top", fontsize=10)

    def draw(k):
        x0 = pts["hip"][k, 0]
        ax.set_xlim(x0 - 0.9, x0 + 0.9)
        trunk.set_data(*np.stack([pts["hip"][k], pts["shoulder"][k]]).T)
        for leg in ("l", "r"):
            chain = np.stack([pts["hip"][k], pts[f"knee_{leg}"][k], pts[f"ankle_{leg}"][k], pts[f"heel_{leg}"][k],
                              pts[f"ball_{leg}"][k], pts[f"ankle_{leg}"][k]])
            bones[leg].set_data(*chain.T)
            for u, path in d["units"][leg].items():
                f = float(np.clip(d["force_frac"][leg][u][k], 0.0, 1.0))
                line = unit_lines[(leg, u)]
                line.set_data(*path[k].T)
                line.set_color(cmap(norm(f)) if f > 1e-3 else "0.85")
                line.set_linewidth(1.0 + 3.0 * f)
                line.set_alpha(1.0 if leg == "r" else 0.6)
            F, cop = d["grf"][leg]
            tip = cop[k] + GRF_SCALE * F[k]
            arrows[leg].set_position(tuple(cop[k]))
            arrows[leg].xy = tuple(tip)
            arrows[leg].set_visible(bool(np.hypot(*F[k]) > 0.01))
        label.set_text(f"t = {d['t'][k]:.2f} s")
        return [trunk, label, *bones.values(), *unit_lines.values(), *arrows.values()]

    anim = animation.FuncAnimation(fig, draw, frames=n, blit=False)
    out.parent.mkdir(parents=True, exist_ok=True)
    anim.save(str(out), writer=writer, dpi=dpi)
    plt.close(fig)
    return out


def _gif_writer():
    """The GIF writer class (made on first use: matplotlib is imported lazily)."""
    from matplotlib import animation

    class GifWriter(animation.PillowWriter):
        """Pillow's GIF writer with the frame delay in exact centiseconds (matplotlib's
        ``int(1000 / fps)`` ms is cut to whole centiseconds by Pillow: 30 fps played at 33)."""

        def finish(self):
            self._frames[0].save(self.outfile, save_all=True, append_images=self._frames[1:],
                                 duration=10 * round(100.0 / self.fps), loop=0)

    return GifWriter


def outcome_line(written: Path, res, duration: float, fps: float | None = None, speed: float = 1.0) -> str:
    """What the command prints after writing ``written``: a walk that did not complete
    ``duration`` s first (its status, time and cause, and that the animation ends there), then
    the file; with ``fps``, its frames and how long it plays (a GIF's rate as :func:`gif_fps`)."""
    video = ""
    if fps is not None:
        shown = fps if Path(written).suffix.lower() != ".gif" else gif_fps(fps)
        n = frame_times(float(res.t[0]), float(res.t[-1]), shown, speed).size
        video = f": {n} frames at {shown:.3g} fps, {n / shown:.2f} s of video"
        if shown != fps:
            video += f" (GIF frame delays are whole centiseconds: {fps:g} fps plays at {shown:.3g})"
    if res.completed:
        return f"wrote {written} ({res.t_end:.2f} s walked){video}"
    return (f"the walker {res.status} at t = {res.t_end:.2f} s ({res.cause}), so the animation ends there: "
            f"{res.t_end:.2f} s of the {duration:g} s asked for; wrote {written}{video}")


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring): every argument checked before the simulation."""
    from matplotlib import animation

    from neuromech.cli import UsageError, number, output_file, run
    from neuromech.inputs import sim_inputs, sim_parser
    from neuromech.runner import simulate

    ap = sim_parser("python -m neuromech.animate", __doc__, duration=5.0)
    ap.add_argument("--out", required=True, help="output file, .gif or .mp4 (needs ffmpeg)")
    ap.add_argument("--fps", default="25", help="frames per second of the video, in [1, 120]")
    ap.add_argument("--speed", default="1", help="playback speed, x real time, in [0.01, 100]")

    def body() -> int:
        args = ap.parse_args(argv)
        out = output_file("--out", args.out, (".gif", ".mp4"))
        if out.suffix.lower() == ".mp4" and not animation.writers.is_available("ffmpeg"):
            raise UsageError("--out: writing .mp4 needs ffmpeg on the PATH; write a .gif instead")
        fps = number("--fps", args.fps, 1.0, 120.0)
        speed = number("--speed", args.speed, 0.01, 100.0)
        p = sim_inputs(args)
        res = simulate(p, args.duration)
        written = animate(res, out, fps, speed,
                          title=f"participant {args.participant}: {res.t_end:.2f} s, {res.status}")
        print(outcome_line(written, res, args.duration, fps, speed))
        return 0

    return run(ap.prog, body)


if __name__ == "__main__":
    sys.exit(main())
