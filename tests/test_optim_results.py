"""Every committed optimum (``results/<participant>/optimum.json``) walks 20 s without falling at
1.2-1.35 m/s for its participant (one 20-s simulation each; none committed yet: skipped)."""

from pathlib import Path

import pytest

from optim.problem import SPEED_BAND

ROOT = Path(__file__).resolve().parent.parent
OPTIMA = sorted((ROOT / "results").glob("*/optimum.json"))


@pytest.mark.parametrize("path", OPTIMA, ids=[p.parent.name for p in OPTIMA])
def test_committed_optimum_walks_in_the_band(path: Path) -> None:
    from eom.participant import body_params, load_participant, participant_file
    from neuromech.inputs import load_params
    from optim.evaluate import evaluate

    participant = path.parent.name
    p = load_params(path, body_params(load_participant(participant_file(participant))))
    m = evaluate(p, 20.0)
    assert m.status == "completed", f"{participant}: {m.status} at {m.time_walked:.2f} s ({m.cause})"
    assert SPEED_BAND[0] <= m.speed <= SPEED_BAND[1], f"{participant}: {m.speed:.3f} m/s"


def test_candidates_ranked_by_the_papers_rule_and_robustness_required() -> None:
    from optim.results import ranked_candidates, robust

    def row(gen, idx, cot, r):
        return {"generation": gen, "idx": idx, "cot_krishnaswamy2011": cot, "r_mean": r}

    rows = [row(1, 0, 0.90, 0.95), row(1, 1, 0.23, 0.80), row(1, 2, 0.21, 0.90), row(2, 0, 0.50, 0.99),
            row(2, 1, None, 0.9)]
    ranked = ranked_candidates(rows, (0.22, 0.02, "test"))
    # inside one SD by R, then the rest by distance of their COT from the human range
    assert [(r["generation"], r["idx"]) for r in ranked] == [(1, 2), (1, 1), (2, 0), (1, 0)]
    # no walker near the human COT: the same rule one SD around the nearest COT found (0.50)
    far = [row(1, 0, 0.90, 0.95), row(1, 1, 0.50, 0.60), row(1, 2, 0.515, 0.90), row(2, 0, 0.56, 0.99)]
    ranked = ranked_candidates(far, (0.22, 0.02, "test"))
    assert [(r["generation"], r["idx"]) for r in ranked] == [(1, 2), (1, 1), (2, 0), (1, 0)]
    ok = {"status": "completed", "speed": 1.25}
    assert robust({"half_step": ok, "double_duration": ok}, SPEED_BAND)
    assert not robust({"half_step": {**ok, "status": "fell"}, "double_duration": ok}, SPEED_BAND)
    assert not robust({"half_step": ok, "double_duration": {**ok, "speed": 1.0}}, SPEED_BAND)
