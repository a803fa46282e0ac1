"""studies/perturbations.py on one participant with a reduced grid: every file is written, each
tried condition is counted once, and a recovered push is drawn beside the unperturbed run."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from studies import perturbations as study

ROOT = Path(__file__).resolve().parents[1]


def test_the_study_on_one_participant_writes_its_tables_and_figures(tmp_path):
    out = tmp_path / "out"
    argv = ["--results", "results", "--participants", "WBDS01", "--out", str(out), "--duration", "6",
            "--phases", "25", "--pushes", "60:0.1", "--steps", "1", "--placements", "0.5", "--bumps", "1:0.2",
            "--speeds", "1.2", "--slopes", "1", "--noise-n", "2", "--settle", "1.5"]
    assert study.main(argv) == 0
    runs = list(csv.DictReader((out / "perturbations_runs.csv").open()))
    assert [r["kind"] for r in runs] == ["push", "step", "bump", "speed", "slope", "noise", "noise"]
    assert [r["condition"] for r in runs[:3]] == ["+60 N x 0.1 s at 25 %", "+1 cm at 0.5 step",
                                                  "1 cm x 0.2 m at 0.5 step"]
    assert all(r["participant"] == "WBDS01" for r in runs)
    survival = json.loads((out / "perturbations_survival.json").read_text())
    row = survival["rows"][0]
    n_ok = sum(r["status"] == "completed" for r in runs)
    assert row["label"] == "WBDS01" and row["values"]["all"] == f"{n_ok}/7"
    assert row["values"]["bar"] is None  # a reduced grid cannot meet the issue's bar
    for name in ("perturbations_survival.png", "perturbations_grid.png", "perturbations_summary.md"):
        assert (out / name).stat().st_size > 0
    if runs[0]["status"] == "completed":  # the push was recovered: its figure exists
        assert (out / "perturbations_push.png").stat().st_size > 0


def test_a_quick_subset_runs_through_the_command_line(tmp_path):
    """``python -m studies.perturbations --quick``: one condition of each kind, 6-s walks."""
    out = tmp_path / "quick"
    cmd = [sys.executable, "-m", "studies.perturbations", "--results", "results", "--out", str(out), "--quick",
           "--participants", "WBDS01,WBDS05"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    runs = list(csv.DictReader((out / "perturbations_runs.csv").open()))
    kinds = [r["kind"] for r in runs]
    assert kinds == 2 * ["push", "step", "bump", "speed", "slope", "noise", "noise"]
    assert {r["condition"] for r in runs if r["kind"] == "slope"} == {"+2 deg for 6 s"}
    summary = (out / "perturbations_summary.md").read_text()
    assert "| push: +100 N x 0.1 s |" in summary and "of 2 at 25 %" in summary
    for name in ("perturbations_survival.csv", "perturbations_survival.md", "perturbations_summary.csv",
                 "perturbations_grid.png", "perturbations_survival.png"):
        assert (out / name).stat().st_size > 0


def test_the_default_grid_is_the_issues():
    g = study.Grid()
    assert set(g.pushes) == {(50.0, 0.1), (-50.0, 0.1), (100.0, 0.1), (-100.0, 0.1), (100.0, 0.2), (-100.0, 0.2)}
    assert len(g.phases) == 4 and set(g.steps_cm) == {1.0, -1.0, 2.0, -2.0} and len(g.placements) == 5
    assert g.bumps == ((2.0, 0.3),) and g.speeds == (1.0, 1.5) and set(g.slopes_deg) == {2.0, -2.0}
    assert g.noise_n == 24 and g.noise_sd == 0.01


def test_bad_grid_options_are_refused_by_name(tmp_path, capsys):
    base = ["--results", "results", "--participants", "WBDS01", "--out", str(tmp_path / "o")]
    for flag, bad in (("--pushes", "100"), ("--pushes", "100:0"), ("--bumps", "2:x"), ("--speeds", "9")):
        assert study.main([*base, flag, bad]) == 2
        assert flag in capsys.readouterr().err


def _trial(kind, level, at=None, ok=True):
    return study.Trial("X", kind, level, at, "completed" if ok else "fell", 1.0, "")


def test_the_issues_bar_needs_every_push_step_slope_and_22_of_24_noisy_copies():
    full = ([_trial("push", study.push_level(f, 0.1), ph) for f in (100, -100) for ph in (0, 25, 50, 75)]
            + [_trial("step", study.step_level(h), k) for h in (2, -2) for k in (0, .2, .4, .6, .8)]
            + [_trial("slope", f"{a:+g} deg for 20 s") for a in (2, -2)]
            + [_trial("noise", f"SD 0.01 #{i}", ok=i >= 2) for i in range(24)])
    assert study.meets_issue_bar(full) is True       # 2 of 24 noisy copies fall: still 22
    assert study.meets_issue_bar([*full[:-1], _trial("noise", "SD 0.01 #24", ok=False)]) is False
    assert study.meets_issue_bar([_trial("push", full[0].level, 0, ok=False), *full[1:]]) is False
    assert study.meets_issue_bar(full[8:]) is None    # no pushes tried: n/a


def test_parameter_noise_moves_only_the_optimised_parameters_and_is_reproducible():
    from neuromech.params import OPTIMISED, PARAM_INDEX, nominal_params

    p = nominal_params()
    a, b = study.noisy_parameters(p, 3, 0.01), study.noisy_parameters(p, 3, 0.01)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    other = np.setdiff1d(np.arange(len(p)), [PARAM_INDEX[k] for k in OPTIMISED])
    assert all(np.array_equal(x[other], p[other]) for x in a)
    assert not np.array_equal(a[0], p)


@pytest.mark.parametrize("quick", [True, False])
def test_quick_is_one_condition_of_each_kind(quick):
    g = study.QUICK if quick else study.Grid()
    n = (len(g.pushes) * len(g.phases) + (len(g.steps_cm) + len(g.bumps)) * len(g.placements) + len(g.speeds)
         + len(g.slopes_deg) + g.noise_n)
    assert n == (7 if quick else 77)


def test_run_all_runs_the_study_only_when_asked(tmp_path, capsys):
    from studies import run_all

    base = ["--results", "results", "--participants", "WBDS01", "--duration", "6", "--only", "table2"]
    assert run_all.main([*base, "--out", str(tmp_path / "plain")]) == 0
    assert not list((tmp_path / "plain").glob("perturbations_*"))
    out = tmp_path / "with"
    assert run_all.main([*base, "--out", str(out), "--perturbations", "quick"]) == 0
    stdout = capsys.readouterr().out
    assert "[ 3/3] perturbations" in stdout and "FAILED" not in stdout
    runs = list(csv.DictReader((out / "perturbations_runs.csv").open()))
    assert len(runs) == 7
    assert "perturbations_summary.md" in (out / "README.md").read_text()
