"""studies/perturbations.py on one participant with a reduced grid: every file is written, each
tried condition is counted once, and a recovered push is drawn beside the unperturbed run."""

from __future__ import annotations

import csv
import json

import numpy as np

from studies import perturbations as study


def test_the_study_on_one_participant_writes_its_tables_and_figures(tmp_path):
    out = tmp_path / "out"
    argv = ["--results", "results", "--participants", "WBDS01", "--out", str(out), "--duration", "6",
            "--phases", "25", "--push-forces", "60", "--steps", "1", "--placements", "0.5", "--slopes", "1",
            "--noise-n", "2", "--settle", "1.5"]
    assert study.main(argv) == 0
    runs = list(csv.DictReader((out / "perturbations_runs.csv").open()))
    assert [r["kind"] for r in runs] == ["push", "step", "slope", "noise", "noise"]
    assert all(r["participant"] == "WBDS01" for r in runs)
    survival = json.loads((out / "perturbations_survival.json").read_text())
    row = survival["rows"][0]
    n_ok = sum(r["status"] == "completed" for r in runs)
    assert row["label"] == "WBDS01" and row["values"]["all"] == f"{n_ok}/5"
    for name in ("perturbations_survival.png", "perturbations_summary.md"):
        assert (out / name).stat().st_size > 0
    if runs[0]["status"] == "completed":  # the push was recovered: its figure exists
        assert (out / "perturbations_push.png").stat().st_size > 0


def test_parameter_noise_moves_only_the_optimised_parameters_and_is_reproducible():
    from neuromech.params import OPTIMISED, PARAM_INDEX, nominal_params

    p = nominal_params()
    a, b = study.noisy_parameters(p, 3, 0.01), study.noisy_parameters(p, 3, 0.01)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    other = np.setdiff1d(np.arange(len(p)), [PARAM_INDEX[k] for k in OPTIMISED])
    assert all(np.array_equal(x[other], p[other]) for x in a)
    assert not np.array_equal(a[0], p)
