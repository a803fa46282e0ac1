"""Your own reference data: a CSV of per-cycle mean +- SD, read by summarize, the command line
and the optimiser's eq. 14; Winter's data written in that format give today's R."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _winter_csv(path: Path) -> Path:
    from neuromech.reference_data import load_reference, write_reference_csv

    w = load_reference("winter1991")
    return write_reference_csv(path, w.gait_cycle_pct, dict(w.mean), dict(w.sd))


@pytest.fixture(scope="module")
def walk():
    from neuromech.inputs import committed_walker, load_params, load_participant
    from neuromech.runner import simulate

    return simulate(load_params(committed_walker("WBDS01"), load_participant("WBDS01")), 6.0)


def test_winter_written_as_a_user_csv_reads_back_exactly(tmp_path):
    from neuromech.reference_data import load_reference, read_reference_csv

    w, u = load_reference("winter1991"), read_reference_csv(_winter_csv(tmp_path / "w.csv"))
    assert np.array_equal(w.gait_cycle_pct, u.gait_cycle_pct)
    for q in w.mean:
        assert np.array_equal(w.mean[q], u.mean[q]) and np.array_equal(w.sd[q], u.sd[q])
        assert u.model_sign[q] == w.model_sign[q]


def test_winter_as_a_user_csv_reproduces_todays_R_to_1e_12(walk, tmp_path):
    from neuromech.metrics import summarize
    from neuromech.reference_data import read_reference_csv

    today = summarize(walk)["R"]
    mine = summarize(walk, read_reference_csv(_winter_csv(tmp_path / "w.csv")))
    for k in ("angle_hip", "angle_knee", "angle_ankle", "grf_x", "grf_y"):
        assert mine["R"][k] == pytest.approx(today[k], abs=1e-12), k
    assert all(mine["R"][f"torque_{j}"] is None for j in ("hip", "knee", "ankle"))  # not in Winter's file
    assert mine["R_reference"].endswith("w.csv")


def test_a_different_reference_gives_a_different_R(walk, tmp_path):
    from neuromech.metrics import summarize
    from neuromech.reference_data import load_reference, read_reference_csv, write_reference_csv

    w = load_reference("winter1991")
    shifted = {q: np.roll(v, 12) for q, v in w.mean.items()}
    ref = read_reference_csv(write_reference_csv(tmp_path / "s.csv", w.gait_cycle_pct, shifted))
    assert summarize(walk, ref)["R"]["angle_knee"] != pytest.approx(summarize(walk)["R"]["angle_knee"], abs=1e-3)


@pytest.mark.parametrize("text, word", [
    ("gait_cycle_pct,hip_flexion_deg_mean\n0,1\n", "knee_flexion_deg_mean"),
    ("gait_cycle_pct,hip_flexion_deg_mean,knee_flexion_deg_mean,ankle_dorsiflexion_deg_mean,spine_mean\n", "spine"),
    ("gait_cycle_pct,hip_flexion_deg_mean,knee_flexion_deg_mean,ankle_dorsiflexion_deg_mean\n"
     "0,1,2,3\n50,1,x,3\n", "knee_flexion_deg_mean"),
    ("gait_cycle_pct,hip_flexion_deg_mean,knee_flexion_deg_mean,ankle_dorsiflexion_deg_mean\n"
     "0,1,2,3\n50,1,2,3\n40,1,2,3\n60,1,2,3\n", "gait_cycle_pct"),
])
def test_a_bad_reference_file_is_refused_naming_the_problem(tmp_path, text, word):
    from neuromech.reference_data import read_reference_csv

    (tmp_path / "bad.csv").write_text(text)
    with pytest.raises(ValueError, match=word):
        read_reference_csv(tmp_path / "bad.csv")


def test_the_command_line_reports_R_against_the_users_file(tmp_path, capsys):
    from neuromech.simulate import main

    ref = _winter_csv(tmp_path / "mine.csv")
    assert main(["--participant", "WBDS01", "--duration", "3", "--reference", str(ref),
                 "--out", str(tmp_path / "run")]) == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["R_reference"] == str(ref) and summary["R"]["angle_hip"] is not None
    capsys.readouterr()
    (tmp_path / "bad.csv").write_text("nope\n")
    assert main(["--reference", str(tmp_path / "bad.csv"), "--out", str(tmp_path / "r2")]) == 2
    assert "--reference" in capsys.readouterr().err


def test_the_optimisers_eq14_uses_the_scenario_reference(walk, tmp_path):
    from neuromech.metrics import gait_events
    from optim.evaluate import r_after
    from optim.scenario import parse_stage

    ref = _winter_csv(tmp_path / "mine.csv")
    stage = parse_stage({"name": "s", "algorithm": "cma", "objectives": ["eq14"], "reference": "mine.csv"}, tmp_path, 0)
    assert stage.cost.reference == str(ref.resolve())
    assert stage.cost.as_json()["reference"] == str(ref.resolve())
    today = r_after(walk, 0.0)
    assert r_after(walk, 0.0, stage.cost.reference) == pytest.approx(today, abs=1e-12)
    assert gait_events(walk)["r"].heel_strike.size >= 2
    from neuromech.reference_data import load_reference, write_reference_csv

    w = load_reference("winter1991")
    other = write_reference_csv(tmp_path / "o.csv", w.gait_cycle_pct, {q: np.roll(v, 10) for q, v in w.mean.items()})
    assert r_after(walk, 0.0, str(other)) != pytest.approx(today, abs=1e-3)
