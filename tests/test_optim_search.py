"""CMA-ES through the same search layer as NSGA-II (tiny runs: population 4, 0.5-s trials):
the store and its JSON checkpoints, the stop rules, a resume that replays the run and ends
where the uninterrupted one ends, the same run on local processes, and the refusals (another
problem, bounds changed under a CMA-ES stage, a store with pickled checkpoints)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from neuromech.params import OPTIMISED, TUNED
from optim.algorithms import Stage
from optim.cost import walk_search_cost
from optim.evaluate import Trial
from optim.problem import ProblemSpec
from optim.search import BackendConfig, SearchError, final_population, run_stage
from optim.stopping import Budget
from optim.store import Store
from tests._store_rows import stored_rows

COST = walk_search_cost(speeds=(1.3,), duration=0.5, extra_trials=(Trial(dt=2.5e-4),))
SPEC = ProblemSpec(participant="WBDS01", cost=COST)
SERIAL = BackendConfig(backend="serial")


def _stage(generations: int, **over) -> Stage:
    kw = {"name": "walk", "algorithm": "cma", "cost": COST, "seed": 3, "pop_size": 4, "sigma": 0.05, **over}
    return Stage(budget=Budget(stall_generations=None, generations=generations), **kw)


def _rows(folder: Path) -> list[tuple]:
    return stored_rows(folder, "generation, idx, x, objectives, status")


def _run(folder: Path, generations: int, resume: bool = False, backends: BackendConfig = SERIAL, **over):
    return run_stage(_stage(generations, **over), SPEC, folder, backends, starts=[TUNED], resume=resume,
                     out=open(os.devnull, "w"))


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("cma") / "run"
    summary = _run(folder, 4)
    assert summary.generations == 4 and summary.evaluations == 1 + 3 * 4  # the start alone, then 3 x 4
    return folder


def test_cma_stage_stores_every_design_and_checkpoints_json(reference: Path) -> None:
    rows = _rows(reference)
    assert len(rows) == 13 and [r[0] for r in rows[:2]] == [1, 2]
    store = Store(reference)
    try:
        g, state = store.last_checkpoint()
        assert g == 4 and json.dumps(state) and len(state["pop"]["X"]) == 4
        cols = {r[1] for r in store.db.execute("PRAGMA table_info(checkpoints)")}
        assert "algorithm" not in cols and not store.legacy_checkpoints
        first = store.evaluations()[0]
        assert json.loads(first["params"])["APF_k"] == pytest.approx(TUNED["APF_k"])  # the start, decoded once
        assert len(json.loads(first["trials"])["trials"]) in (1, 2)
        assert json.loads(first["objectives"])["G"] == []
    finally:
        store.close()


def test_a_resumed_cma_stage_replays_and_ends_where_the_uninterrupted_one_ends(reference: Path, tmp_path: Path) -> None:
    folder = tmp_path / "run"
    _run(folder, 2)
    summary = _run(folder, 4, resume=True)
    assert summary.generations == 4
    assert _rows(folder) == _rows(reference)
    for a, b in zip(final_population(folder), final_population(reference)):
        assert np.array_equal(a, b)


def test_cma_stage_on_local_processes_equals_serial(reference: Path, tmp_path: Path) -> None:
    _run(tmp_path / "run", 4, backends=BackendConfig(backend="processes", workers=2))
    assert _rows(tmp_path / "run") == _rows(reference)


def test_the_target_stops_a_cma_stage_once_a_walker_reaches_it(tmp_path: Path) -> None:
    from dataclasses import replace

    no_walkers = Stage(name="walk", algorithm="cma", cost=COST, pop_size=4,
                       budget=Budget(stall_generations=None, generations=3, target=10.0))  # costs below 10, no walker
    s = run_stage(no_walkers, SPEC, tmp_path / "none", SERIAL, starts=[TUNED], out=open(os.devnull, "w"))
    assert s.stop == "generation budget (3) reached" and s.walkers == 0 and s.best_f[0] < 10.0
    cost = replace(COST, band=(0.8, 1.5))  # the speeds of 0.5-s walks from a standing start: walkers
    seen = []
    s = run_stage(Stage(name="walk", algorithm="cma", cost=cost, pop_size=4,
                        budget=Budget(stall_generations=None, generations=50, target=10.0)),
                  replace(SPEC, cost=cost), tmp_path / "run", SERIAL, starts=[TUNED], out=open(os.devnull, "w"),
                  on_walker=seen.append)
    assert s.stop == "target (10) reached by a walker" and s.first_walker["generation"] == s.generations
    assert len(seen) == 1 and set(seen[0]) == set(OPTIMISED)  # the design's values


def test_resume_refuses_another_problem_and_a_second_run_into_a_used_folder(reference: Path, tmp_path: Path) -> None:
    import shutil

    shutil.copytree(reference, tmp_path / "run")
    with pytest.raises(SearchError, match=r"differs.*stage\.sigma"):
        _run(tmp_path / "run", 5, resume=True, sigma=0.1)
    with pytest.raises(SearchError, match="--resume"):
        _run(tmp_path / "run", 5)


def test_resume_refuses_bounds_changed_under_a_cma_stage(tmp_path: Path, monkeypatch) -> None:
    import neuromech.params as P
    from neuromech.params import OPTIMISED

    _run(tmp_path / "run", 2)
    real = P.optimised_bounds

    def wider():
        lo, hi = real()
        lo = lo.copy()
        lo[OPTIMISED.index("KF_k")] /= 10.0
        return lo, hi

    monkeypatch.setattr(P, "optimised_bounds", wider)
    with pytest.raises(SearchError, match=r"KF_k.*CMA-ES"):
        _run(tmp_path / "run", 3, resume=True)


def test_a_store_with_pickled_checkpoints_is_refused_for_a_resume(tmp_path: Path) -> None:
    store = Store(tmp_path / "old")
    try:  # the checkpoints table as it was: a pickled algorithm per generation
        store.db.execute("DROP TABLE checkpoints")
        store.db.execute("CREATE TABLE checkpoints (generation INTEGER PRIMARY KEY, algorithm BLOB NOT NULL, "
                         "rng_state TEXT, state TEXT, created REAL)")
        store.db.execute("INSERT INTO evaluations (generation, idx, x_hash, x, params, status) "
                         "VALUES (1, 0, 'h', x'00', '{}', 'fell')")
        store.set("spec", {"participant": None})
    finally:
        store.close()
    store = Store(tmp_path / "old")
    try:
        assert store.legacy_checkpoints
    finally:
        store.close()
    with pytest.raises(SearchError, match="pickled"):
        _run(tmp_path / "old", 2, resume=True)


def test_a_stage_stops_once_the_walkers_asked_for_are_found(tmp_path: Path) -> None:
    from dataclasses import replace

    cost = replace(COST, band=(0.8, 1.5))  # the speeds of 0.5-s walks from a standing start
    s = run_stage(Stage(name="walk", algorithm="cma", cost=cost, pop_size=4,
                        budget=Budget(stall_generations=None, generations=50, walkers=1)),
                  replace(SPEC, cost=cost), tmp_path / "run", SERIAL, starts=[TUNED], out=open(os.devnull, "w"))
    assert s.stop == "1 walker(s) found" and s.first_walker["generation"] == s.generations


def test_a_search_whose_costs_sit_at_the_walk_cap_says_so_once(tmp_path: Path) -> None:
    import io
    from dataclasses import replace

    capped = replace(COST, objectives=tuple(replace(o, walk_cap=1e-6) for o in COST.objectives))
    out = io.StringIO()
    run_stage(_stage(3, cost=capped), replace(SPEC, cost=capped), tmp_path / "run", SERIAL, starts=[TUNED], out=out)
    warnings = [line for line in out.getvalue().splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "walk_cap = 1e-06" in warnings[0] and "not ranked" in warnings[0]
    quiet = io.StringIO()  # the uncapped cost, from a start whose 0.5-s walks on WBDS01 cost < 2.9: no warning
    from tests._previous import previous_values

    previous = previous_values()
    run_stage(_stage(2), SPEC, tmp_path / "other", SERIAL, starts=[{n: previous[n] for n in OPTIMISED}], out=quiet)
    assert "warning:" not in quiet.getvalue()
