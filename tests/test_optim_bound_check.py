"""optim.bound_check: which bound parameters bind, which are flat; perturbation counts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from neuromech.params import OPTIMISED, TUNED
from optim.bound_check import main, near_bounds, side, verdict


def test_near_bounds_finds_both_ends_with_their_inward_direction() -> None:
    u = np.array([0.0, 0.5, 0.99, 0.02, 0.97])
    assert near_bounds(u, 0.02) == [(0, 1), (2, -1), (3, 1)]


def test_side_tells_rising_flat_and_falling_apart() -> None:
    assert side(1.0, [1.01, 1.3], tol=0.02) == "rises"
    assert side(1.0, [1.01, 0.99], tol=0.02) == "flat"
    assert side(1.0, [1.2, 0.9], tol=0.02) == "falls"


def test_verdict_tells_binding_flat_and_interior_apart() -> None:
    assert verdict(1.0, [1.01, 0.995], tol=0.02) == "flat"
    assert verdict(1.0, [1.1, 1.5], tol=0.02) == "binds"
    assert verdict(1.0, [0.9, 1.2], tol=0.02) == "interior"


def _run(tmp_path: Path, values: dict, *options: str) -> dict:
    """The table bound_check writes for ``values`` (0.3-s walks)."""
    src, out = tmp_path / "set.json", tmp_path / "table.json"
    src.write_text(json.dumps(values))
    assert main(["--values", str(src), "--duration", "0.3", *options, "--out", str(out)]) == 0
    return json.loads(out.read_text())


def test_cli_reports_each_bound_parameter_of_a_set(tmp_path: Path) -> None:
    table = _run(tmp_path, {**TUNED, "KF_k": 0.0})  # KF_k clipped to its lower bound by the encoding: u = 0
    names = [r["name"] for r in table["rows"]]
    assert "KF_k" in names and "APF_F_thr" in names
    row = table["rows"][names.index("KF_k")]
    assert row["direction"] == "up" and row["values"][0] > 0 and len(row["costs"]) == 2
    assert row["verdict"] in ("binds", "flat", "interior")


def test_cli_probes_named_parameters_on_both_sides(tmp_path: Path) -> None:
    rows = _run(tmp_path, TUNED, "--names", "hat_Kp", "--steps", "0.01")["rows"]
    assert [(r["name"], r["direction"]) for r in rows] == [("hat_Kp", "up"), ("hat_Kp", "down")]
    assert rows[0]["values"][0] > TUNED["hat_Kp"] > rows[1]["values"][0]
    assert all(r["verdict"] in ("rises", "flat", "falls") for r in rows)


def test_cli_names_the_missing_parameters(tmp_path: Path, capsys) -> None:
    src = tmp_path / "set.json"
    src.write_text(json.dumps({k: v for k, v in TUNED.items() if k != "hat_Kp"}))
    assert main(["--values", str(src)]) == 2
    assert "hat_Kp" in capsys.readouterr().err
    assert "hat_Kp" in OPTIMISED


def test_cli_counts_falls_of_random_perturbations(tmp_path: Path) -> None:
    rnd = _run(tmp_path, TUNED, "--random", "3", "--sigma", "0.01")["random"]
    assert rnd["n"] == 3 and len(rnd["costs"]) == 3 and 0 <= rnd["fell"] <= 3
    assert rnd["fell"] == sum(c >= 3.0 for c in rnd["costs"])


def test_a_negative_perturbation_option_is_refused_by_name(tmp_path: Path, capsys) -> None:
    src = tmp_path / "set.json"
    src.write_text(json.dumps(TUNED))
    assert main(["--values", str(src), "--perturb", "-0.1"]) == 2
    assert "--perturb" in capsys.readouterr().err
