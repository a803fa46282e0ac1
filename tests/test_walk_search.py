"""studies.walk_search: unit coordinates, the perturbation term of the cost, option errors."""

from __future__ import annotations

import numpy as np

from neuromech.params import OPTIMISED, TUNED
from studies.walk_search import LOG, evaluate, from_unit, main, perturbations, to_unit

TUNED_U = to_unit(np.array([TUNED[n] for n in OPTIMISED]))
WEIGHTS = {"w": 1.0, "shape": 1.0, "r": 2.0, "cot": 0.1, "stride": None}


def test_unit_coordinates_round_trip_and_are_log_scaled_for_stiffnesses() -> None:
    x = from_unit(TUNED_U)
    assert np.allclose(x, [TUNED[n] for n in OPTIMISED], rtol=1e-12)
    assert LOG[OPTIMISED.index("APF_k")] and not LOG[OPTIMISED.index("hat_ref")]


def test_perturbations_are_reproducible_per_candidate_and_differ_between_candidates() -> None:
    a = perturbations(TUNED_U, 0.01, 3)
    assert a.shape == (3, len(OPTIMISED)) and np.array_equal(a, perturbations(TUNED_U, 0.01, 3))
    other = TUNED_U.copy()
    other[0] += 1e-9
    assert not np.allclose(perturbations(other, 0.01, 3) - other, a - TUNED_U)
    d = perturbations(np.full(len(OPTIMISED), 0.5), 0.01, 200) - 0.5
    assert 0.008 < d.std() < 0.012
    assert perturbations(np.zeros(len(OPTIMISED)), 0.1, 5).min() >= 0.0


def test_perturbation_term_only_adds_cost_and_records_its_runs() -> None:
    base, runs = evaluate((TUNED_U, ["nominal"], 1.0, 0.0, [1.3], WEIGHTS))
    cost, pruns = evaluate((TUNED_U, ["nominal"], 1.0, 0.0, [1.3], WEIGHTS, (0.2, 2, 0.5)))
    assert len(runs) == 1 and len(pruns) == 3 and all(r.get("perturbed") for r in pruns[1:])
    excess = np.mean([max(r["cost"] - base, 0.0) for r in pruns[1:]])
    assert cost == base + 0.5 * excess and cost >= base


def test_a_negative_perturbation_option_is_refused_by_name(tmp_path, capsys) -> None:
    assert main(["--out", str(tmp_path / "run"), "--perturb", "-0.1"]) == 2
    assert "--perturb" in capsys.readouterr().err


def test_resume_refuses_a_checkpoint_started_on_other_bounds(tmp_path, capsys) -> None:
    import pickle

    from studies.walk_search import HI, LO, changed_bounds

    assert changed_bounds(LO.tolist(), HI.tolist()) == []
    lo = LO.tolist()
    lo[OPTIMISED.index("KF_k")] *= 10
    assert changed_bounds(lo, HI.tolist()) == ["KF_k"]
    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoint.pkl").write_bytes(pickle.dumps((None, {"cost": 1.0}, lo, HI.tolist())))
    assert main(["--out", str(run), "--resume"]) == 2
    assert "KF_k" in capsys.readouterr().err
