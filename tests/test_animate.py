"""Animation (neuromech.animate): stick geometry against eom, unit sides, a short GIF."""

from __future__ import annotations

import numpy as np
import pytest

from neuromech import animate


@pytest.fixture(scope="module")
def short_run():
    from eom.participant import body_params, load_participant, participant_file
    from neuromech.inputs import load_params
    from neuromech.runner import simulate

    return simulate(load_params(None, body_params(load_participant(participant_file(1)))), 0.4)


def test_stick_points_match_eom_contact_points(short_run):
    from eom.body import load_body

    q, qd = short_run.X[:, :9], short_run.X[:, 9:18]
    pts = animate.stick_points(q, short_run.p)
    cpos = np.array(load_body()["contact_points"].map(q.shape[0])(q.T, qd.T, short_run.p[:21])[0]).T
    ours = np.column_stack([pts[k] for k in ("heel_r", "ball_r", "heel_l", "ball_l")])
    np.testing.assert_allclose(ours, cpos, atol=1e-12)
    np.testing.assert_allclose(pts["hip"], q[:, :2])


def test_units_lie_on_the_side_they_act():
    from eom.params import nominal_body_params

    p = nominal_body_params()
    pts = animate.stick_points(np.zeros((1, 9)) + np.array([0, 1.0, 0, 0, 0, 0, 0, 0, 0]), p)
    paths = animate.unit_paths(pts, "r", p)
    hip_x = 0.0
    # the point beside the joint (second vertex): extensors of hip and ankle behind, knee extensor in front
    assert paths["HE"][0, 1, 0] < hip_x < paths["HF"][0, 1, 0]
    assert paths["KE"][0, 1, 0] > 0 > paths["KF"][0, 1, 0]
    assert paths["APF"][0, 1, 0] < 0 < paths["AD"][0, 1, 0]
    assert paths["KHP"][0, 1, 0] < 0 < paths["KHA"][0, 1, 0]
    assert all(p_.shape[1] == 2 + len(u.spans) for u, p_ in zip(animate.mtu.UNITS, paths.values()))
    for path in paths.values():                      # all above the floor at the standing pose
        assert np.all(path[0, :, 1] > -0.1)


def test_writes_a_gif_with_the_expected_frames(short_run, tmp_path):
    from PIL import Image

    out = animate.animate(short_run, tmp_path / "walk.gif", fps=20, speed=1.0)
    d = animate.frame_data(short_run, fps=20, speed=1.0)
    with Image.open(out) as im:
        assert im.n_frames == d["t"].size == int(np.ceil(short_run.t.size / 10))
        assert im.size[0] > 300 and im.size[1] > 200
        im.seek(0)
        first = np.asarray(im.convert("RGB"), float)
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"), float)
    assert np.abs(first - last).mean() > 0.1         # the figure moves
    np.testing.assert_allclose(np.diff(d["t"]), 0.05)


def test_output_formats(short_run, tmp_path):
    from matplotlib import animation

    with pytest.raises(ValueError):
        animate.animate(short_run, tmp_path / "walk.avi")
    if animation.writers.is_available("ffmpeg"):
        out = animate.animate(short_run, tmp_path / "walk.mp4", fps=10)
        assert out.stat().st_size > 1000
    else:
        with pytest.raises(RuntimeError, match="ffmpeg"):
            animate.animate(short_run, tmp_path / "walk.mp4")


def test_cli(tmp_path, capsys):
    out = tmp_path / "c.gif"
    assert animate.main(["--participant", "1", "--duration", "0.1", "--fps", "10", "--out", str(out)]) == 0
    assert out.exists() and "wrote" in capsys.readouterr().out


def test_a_walker_that_fell_is_reported_with_why_the_animation_is_shorter(tmp_path):
    from neuromech.inputs import load_body, load_params
    from neuromech.runner import simulate
    from tests._previous import PREVIOUS_NOMINAL

    # p01 with the session-7 nominal set falls at ~2.3 s
    fell = simulate(load_params(PREVIOUS_NOMINAL, load_body(1), warn=False), 3.0)
    assert fell.status == "fell"
    line = animate.outcome_line(tmp_path / "w.gif", fell, 3.0)
    assert line.startswith("the walker fell at t = 2.28 s (hip too low") and "of the 3 s asked for" in line
    assert "wrote" in line.split("asked for")[1]     # the fall first, then what was written
    assert animate.outcome_line(tmp_path / "w.gif", fell, 3.0, fps=25).endswith(
        f"wrote {tmp_path / 'w.gif'}: 58 frames at 25 fps, 2.32 s of video")
    ok = simulate(load_params(None, load_body(1)), 0.2)
    assert animate.outcome_line(tmp_path / "w.gif", ok, 0.2) == f"wrote {tmp_path / 'w.gif'} (0.20 s walked)"


def test_the_gif_says_which_leg_is_which(short_run, tmp_path, monkeypatch):
    import matplotlib.axes

    seen = []
    real = matplotlib.axes.Axes.legend
    monkeypatch.setattr(matplotlib.axes.Axes, "legend",
                        lambda self, *a, **k: seen.append([h.get_label() for h in k["handles"]]) or real(self, *a, **k))
    animate.animate(short_run, tmp_path / "l.gif", fps=5)
    assert seen == [["right leg", "left leg"]]


@pytest.mark.parametrize("fps, plays_at", [(25, 25), (30, 100 / 3), (60, 50)])
def test_the_gif_plays_as_long_as_the_walk(short_run, tmp_path, fps, plays_at):
    """A GIF's frame delays are whole centiseconds: the frames are chosen at the rate it can
    play, so its length is the simulated time (plus the last frame's delay), whatever the fps."""
    from PIL import Image

    assert animate.gif_fps(fps) == pytest.approx(plays_at)
    out = animate.animate(short_run, tmp_path / "walk.gif", fps=fps)
    with Image.open(out) as im:
        delays = []
        for i in range(im.n_frames):
            im.seek(i)
            delays.append(im.info["duration"])
    span = short_run.t[-1] - short_run.t[0]
    assert len(set(delays)) == 1 and delays[0] == pytest.approx(1000 / plays_at, abs=0.5)
    assert span <= sum(delays) / 1000 <= span + 1.01 / plays_at
    line = animate.outcome_line(out, short_run, 0.4, fps=fps)
    assert f"{len(delays)} frames at {plays_at:.3g} fps" in line
    assert ("whole centiseconds" in line) == (fps != plays_at)
