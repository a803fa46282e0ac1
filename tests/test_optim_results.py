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
    from neuromech.simulate import load_params
    from optim.evaluate import evaluate

    participant = path.parent.name
    p = load_params(path, body_params(load_participant(participant_file(participant))))
    m = evaluate(p, 20.0)
    assert m.status == "completed", f"{participant}: {m.status} at {m.time_walked:.2f} s ({m.cause})"
    assert SPEED_BAND[0] <= m.speed <= SPEED_BAND[1], f"{participant}: {m.speed:.3f} m/s"
