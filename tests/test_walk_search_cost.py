"""The walk search's cost, moved from studies/walk_search.py into optim's cost description, gives
the same cost: the shipped walkers (TUNED on the nominal body, participant 1's walker) under the
old search's settings, computed live by the frozen copy of the old cost (tests/_walk_search_v1.py)
and by the new layer (optim.cost.walk_search_cost through optim.problem.evaluate_point)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import tests._walk_search_v1 as old
from neuromech.params import OPTIMISED, TUNED
from optim.cost import Perturbation, walk_search_cost
from optim.problem import ProblemSpec, evaluate_point
from optim.space import Scaling

ROOT = Path(__file__).resolve().parents[1]
WALKERS = {"TUNED": TUNED, "p01": json.loads((ROOT / "results" / "p01" / "walker.json").read_text())}

#: (bodies, duration, robust dt, initial speeds, old weights, perturbation): the search's defaults,
#: participant 1's fit (studies/fit_participants.py's CMA stage) with perturbed runs, and the
#: nominal body with the stride term
SETTINGS = {
    "defaults": (["nominal", "p01"], 20.0, 0.0, [1.3], {"w": 0.5, "shape": 0.0, "r": 0.5, "cot": 0.1,
                                                        "stride": (1.0, 1.25)}, None),
    "fit": (["p01"], 20.0, 2.5e-4, [1.25, 1.4], {"w": 1.0, "shape": 1.0, "r": 2.0, "cot": 0.1, "stride": None},
            (0.01, 2, 0.5)),
    "stride": (["nominal"], 20.0, 2.5e-4, [1.25, 1.4], {"w": 1.0, "shape": 1.0, "r": 2.0, "cot": 0.1,
                                                        "stride": (1.0, 1.25)}, (0.01, 3, 0.5)),
}


def _new_cost(bodies, duration, robust_dt, speeds, w, perturb):
    return walk_search_cost(bodies=bodies, speeds=speeds, robust_dt=robust_dt, duration=duration,
                            weights={"mechanism": w["w"], "shape": w["shape"], "one_minus_r": w["r"], "cot": w["cot"]},
                            stride_s=w["stride"], perturb=None if perturb is None else Perturbation(*perturb))


def test_the_unit_cube_is_the_old_search_coordinates_bit_for_bit() -> None:
    s = Scaling()
    for values in WALKERS.values():
        v = np.array([values[n] for n in OPTIMISED])
        assert np.array_equal(s.encode(v), old.to_unit(v))
        assert np.array_equal(s.decode(s.encode(v)), old.from_unit(old.to_unit(v)))


@pytest.mark.parametrize("walker", list(WALKERS))
@pytest.mark.parametrize("setting", list(SETTINGS))
def test_new_layer_gives_the_old_walk_search_cost(walker: str, setting: str) -> None:
    values = WALKERS[walker]
    bodies, duration, robust_dt, speeds, w, perturb = SETTINGS[setting]
    u = old.to_unit(np.array([values[n] for n in OPTIMISED]))
    want, runs = old.evaluate((u, bodies, duration, robust_dt, speeds, w, perturb))
    rec = evaluate_point(ProblemSpec(cost=_new_cost(*SETTINGS[setting])), u)
    assert rec["F"][0] == pytest.approx(want, rel=1e-12, abs=1e-12)
    assert len(rec["trials"]) + len(rec["perturbed"]) == len(runs)
    assert [t["status"] == "completed" for t in rec["trials"]] == [r["cost"] < 3.0 for r in runs if not
                                                                   r.get("perturbed")]
