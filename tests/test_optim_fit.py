"""python -m optim.fit end to end on a tiny scenario (0.5-s trials, population 4): the files it
writes, one progress line per generation, a kill in the middle of a stage and the same command
resuming it, optimum.json walking with neuromech.simulate; bad bodies refused by name before
any search; the scenario format (the documented example parses; bad fields are named)."""

from __future__ import annotations

import json
import sqlite3
import sys
from pathlib import Path

import numpy as np
import pytest

from optim.fit import main
from tests._kill import kill_when
from tests._store_rows import stored_rows

ROOT = Path(__file__).resolve().parents[1]

TINY = """
participant = "me.toml"
backend = "serial"

[[stage]]
name = "walk"
algorithm = "cma"
pop_size = 4
sigma = 0.02
duration = 0.5
band = [0.8, 1.5]
trials = [{speed = 1.25}, {speed = 1.3, dt = 0.00025}]
[[stage.objectives]]
walk = {band = 5.0, cot = 0.1}
fall = {short = 2.0, fall_band = 1.0, one_minus_r_all = 0.5}
fall_base = 3.0
[stage.budget]
generations = GENERATIONS

[[stage]]
name = "nsga"
algorithm = "nsga2"
pop_size = 4
start_sigma = 0.03
duration = 0.5
band = [0.8, 1.5]
objectives = ["eq12", "eq14"]
constraints = ["staged_band"]
[stage.budget]
generations = 2
"""

#: WBDS01's body under another name: a user's file whose closest shipped walker is WBDS01's
ME = """[participant]
name = "me"
sex = "male"
body_mass_kg = 74.3
height_m = 1.725
table = "deleva_male"
"""


def _folder(tmp_path: Path, generations: int = 12) -> Path:
    (tmp_path / "me.toml").write_text(ME)
    (tmp_path / "fit.toml").write_text(TINY.replace("GENERATIONS", str(generations)))
    return tmp_path


def test_fit_writes_its_files_resumes_after_a_kill_and_its_optimum_walks(tmp_path: Path, capsys) -> None:
    folder = _folder(tmp_path)
    out = folder / "out"
    store = out / "walk" / "store.sqlite"

    def checkpointed(db):
        ck = db.execute("SELECT MAX(generation) FROM checkpoints").fetchone()[0]
        return ck if ck is not None and 2 <= ck <= 8 else None

    proc, killed_at = kill_when([sys.executable, "-m", "optim.fit", "--scenario", str(folder / "fit.toml"), "--out",
                                 str(out)], ROOT, store, checkpointed)
    printed = proc.stdout.read().decode()
    assert killed_at is not None, proc.stderr.read().decode()[-2000:]
    assert sum(ln.startswith("gen ") for ln in printed.splitlines()) >= killed_at - 1
    assert {p.name for p in out.iterdir()} >= {"scenario.json", "start.json", "walk"}
    assert not (out / "walk" / "done").exists()

    assert main(["--scenario", str(folder / "fit.toml"), "--out", str(out)]) in (0, 1)
    printed = capsys.readouterr().out
    assert "resume: replaying" in printed
    assert sum(ln.startswith("gen ") for ln in printed.splitlines()) == 12 - killed_at + 2
    files = {p.name for p in out.iterdir()}
    assert {"scenario.json", "start.json", "fit.json", "optimum.json", "walk", "nsga"} <= files
    for stage in ("walk", "nsga"):
        assert {"store.sqlite", "best.json", "summary.json", "done"} <= {p.name for p in (out / stage).iterdir()}
    # the NSGA-II stage's run.json records the settings that decided feasibility, as optim.nsga's does
    cfg = json.loads((out / "nsga" / "results" / "run.json").read_text())["config"]
    assert cfg["pop_size"] == 4 and cfg["band"] == [0.8, 1.5] and cfg["mechanism_max"] is None, cfg
    assert cfg["shape_weight"] == 0.0 and cfg["duration"] == 0.5 and cfg["budget"]["generations"] == 2, cfg
    db = sqlite3.connect(str(store))
    sessions = json.loads(db.execute("SELECT value FROM run WHERE key = 'sessions'").fetchone()[0])
    n = db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
    db.close()
    assert sessions == 2 and n == 1 + 11 * 4
    info = json.loads((out / "fit.json").read_text())
    assert [s["name"] for s in info["stages"]] == ["walk", "nsga"] and info["stages"][0]["generations"] == 12
    assert "WBDS01" in json.loads((out / "start.json").read_text())["source"]
    assert set(info["check"]) == {"20s", "20s_dt_0.25ms", "40s", "walks"}

    from neuromech.simulate import main as simulate
    assert simulate(["--participant", str(folder / "me.toml"), "--params", str(out / "optimum.json"), "--duration",
                     "0.5", "--out", str(tmp_path / "sim")]) in (None, 0)
    assert json.loads((tmp_path / "sim" / "summary.json").read_text())["status"] == "completed"

    # the same folder with another scenario is refused; the finished fit runs again without a search
    (folder / "fit.toml").write_text(TINY.replace("GENERATIONS", "12").replace("sigma = 0.02", "sigma = 0.03"))
    assert main(["--scenario", str(folder / "fit.toml"), "--out", str(out)]) == 2
    assert "another scenario" in capsys.readouterr().err


BAD_BODIES = {
    "3 m tall": ("body_mass_kg = 80.0\nheight_m = 3.0\n", "height_m"),
    "500 kg": ("body_mass_kg = 500.0\nheight_m = 1.8\n", "body_mass_kg"),
    "no height": ("body_mass_kg = 80.0\n", "height_m"),
}


@pytest.mark.parametrize("case", list(BAD_BODIES))
def test_a_bad_body_is_refused_by_name_before_any_search(case: str, tmp_path: Path, capsys) -> None:
    body, field = BAD_BODIES[case]
    (tmp_path / "bad.toml").write_text(f'[participant]\nname = "x"\n{body}')
    assert main(["--participant", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert field in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_unknown_participant_and_missing_participant_are_usage_errors(tmp_path: Path, capsys) -> None:
    assert main(["--participant", "WBDS99", "--out", str(tmp_path / "o")]) == 2
    assert "WBDS99" in capsys.readouterr().err
    assert main(["--out", str(tmp_path / "o")]) == 2
    assert "--participant" in capsys.readouterr().err


def test_the_documented_scenario_example_parses_into_its_stages(tmp_path: Path) -> None:
    import optim.scenario as sc

    text = sc.__doc__.split("relative to the file)::\n", 1)[1].split("\nOther stage keys", 1)[0]
    example = "\n".join(line[4:] for line in text.splitlines())
    (tmp_path / "my.toml").write_text(ME)
    (tmp_path / "fixed.json").write_text('{"ankle_Kd": 0.7}')
    (tmp_path / "fit.toml").write_text(example)
    s = sc.load_scenario(tmp_path / "fit.toml")
    names = [st.name for st in s.stages]
    assert names == ["walk", *(f"hf{k:02d}" for k in range(1, 13)), "nsga"] and s.start == "closest"
    walk, nsga = s.stages[0], s.stages[-1]
    first, last = (dict((n, (a, b)) for n, a, b in st.design)["HF_k"] for st in (s.stages[1], s.stages[12]))
    assert first == pytest.approx((7000.0, 1.35 * 7000.0)) and last == pytest.approx((200000.0, 270000.0))
    assert walk.algorithm == "cma" and len(walk.cost.trials) == 4 and walk.cost.perturb.n == 2
    assert walk.restarts == 0 and "restarts" not in walk.as_json()
    assert dict(walk.cost.objectives[0].walk)["one_minus_r"] == 2.0 and walk.budget.target == 0.4
    assert nsga.cost.mechanism_max == 0.2 and [dict(o.walk) for o in nsga.cost.objectives] == [{"eq12": 1.0},
                                                                                               {"eq14": 1.0}]
    assert s.backends.workers == 2


@pytest.mark.parametrize("change, field", [
    (("algorithm = \"cma\"", "algorithm = \"de\""), "stage[0].algorithm"),
    (("pop_size = 4", "pop_size = 1"), "stage[0].pop_size"),
    (("walk = {band = 5.0", "walk = {bandd = 5.0"), "bandd"),
    (("generations = GENERATIONS", "generation = 3"), "stage[0].budget.generation"),
    (("trials = [{speed = 1.25}", "trials = [{speed = 9.0}"), "stage[0].trials[0].speed"),
    (('name = "nsga"', 'name = "walk"'), "stage names"),
    (('objectives = ["eq12", "eq14"]', 'objectives = ["eq12", "cot_of_nothing"]'), "cot_of_nothing"),
    (("pop_size = 4", "pop_size = 4\nrestarts = 2"), "stage[1].restarts: only a cma stage"),
    (("pop_size = 4", "pop_size = 4\ncombine = \"best\""), ".combine = 'best'"),
])
def test_a_bad_scenario_field_is_refused_by_name(change: tuple[str, str], field: str, tmp_path: Path, capsys) -> None:
    folder = _folder(tmp_path)
    (folder / "fit.toml").write_text(TINY.replace(*change).replace("GENERATIONS", "2"))
    assert main(["--scenario", str(folder / "fit.toml"), "--out", str(tmp_path / "out")]) == 2
    assert field in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_fit_participants_recipe_is_one_scenario_per_participant(capsys) -> None:
    from studies.fit_participants import main as recipe
    from studies.fit_participants import scenario

    sc = scenario("WBDS04")
    assert sc.participant == "WBDS04" and sc.start == "nominal" and [s.name for s in sc.stages] == ["walk", "nsga"]
    walk, nsga = sc.stages
    assert walk.budget.evaluations == 1500 and walk.budget.target == 0.4 and len(walk.cost.trials) == 3
    assert nsga.cost.mechanism_max == 0.2 and nsga.budget.generations == 80 and nsga.start_sigma == 0.03
    assert recipe(["--participants", "WBDS99"]) == 2
    assert "WBDS99" in capsys.readouterr().err


def test_the_documented_scenario_example_parses(tmp_path: Path) -> None:
    text = (ROOT / "docs" / "optimisation.md").read_text().split("A scenario file (`--scenario fit.toml`", 1)[1]
    block = text.split("```toml\n", 1)[1].split("```", 1)[0]
    (tmp_path / "my.toml").write_text(ME)
    (tmp_path / "fit.toml").write_text(block)
    from optim.scenario import load_scenario

    s = load_scenario(tmp_path / "fit.toml")
    assert [(st.name, st.algorithm) for st in s.stages] == [("walk", "cma"), ("nsga", "nsga2")]
    assert s.stages[0].cost.trials[2].dt == 0.00025 and s.stages[1].budget.stall_generations == 10


def test_a_stage_budget_defaults_by_algorithm_and_none_switches_a_rule_off(tmp_path: Path) -> None:
    from optim.scenario import load_scenario

    folder = _folder(tmp_path)
    s = load_scenario(folder / "fit.toml")
    assert s.stages[0].budget.stall_generations == 50 and s.stages[1].budget.stall_generations == 10
    text = TINY.replace("generations = GENERATIONS", 'generations = 5\nstall_generations = "none"')
    (folder / "fit.toml").write_text(text)
    assert load_scenario(folder / "fit.toml").stages[0].budget.stall_generations is None


def test_a_cma_stage_with_restarts_builds_an_ipop_cma_es_that_restarts_from_the_best() -> None:
    from optim.algorithms import Stage, make_algorithm

    class _Problem:
        n_obj, n_var = 1, 3

    stage = Stage(name="w", algorithm="cma", pop_size=8, sigma=0.1, restarts=3)
    algo = make_algorithm(stage, _Problem(), [np.full(3, 0.5)])
    assert algo.restarts == 3 and algo.restart_from_best is True and algo.incpopsize == 2
    assert stage.as_json()["restarts"] == 3


@pytest.mark.slow
def test_a_fit_on_a_dask_scheduler_equals_the_serial_fit(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    (tmp_path / "serial").mkdir()
    (tmp_path / "dask").mkdir()
    serial = _folder(tmp_path / "serial", generations=2)
    dask = _folder(tmp_path / "dask", generations=2)
    assert main(["--scenario", str(serial / "fit.toml"), "--out", str(serial / "out")]) in (0, 1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        assert main(["--scenario", str(dask / "fit.toml"), "--out", str(dask / "out"), "--scheduler",
                     c.scheduler_address]) in (0, 1)
        assert "walk-eval" in c.scheduler.task_prefixes  # the evaluations went to the cluster's scheduler
    def rows(folder: Path) -> list:
        return stored_rows(folder / "out" / "walk", "generation, idx, x, objectives")

    assert rows(dask) == rows(serial) and len(rows(dask)) == 1 + 4
    assert "--scheduler" in json.loads((dask / "out" / "fit.json").read_text())["command"]


@pytest.mark.parametrize("path", sorted((ROOT / "optim" / "scenarios").glob("*.toml")), ids=lambda p: p.name)
def test_every_committed_scenario_parses_and_its_start_file_exists(path: Path) -> None:
    from optim.scenario import load_scenario

    s = load_scenario(path)
    assert s.stages and all(st.cost.trials for st in s.stages)
    if s.start not in ("closest", "nominal"):
        assert Path(s.start).is_file(), s.start


BODY_CONTINUATION = """
participant = "me.toml"
start = "nominal"
backend = "serial"

[[stage]]
name = "morph"
algorithm = "cma"
pop_size = 4
sigma = 0.02
duration = 0.3
band = [0.5, 2.0]
continuation = {param = "body", from = "nominal", stages = 3}
[[stage.objectives]]
walk = {band = 5.0}
[stage.budget]
generations = 1
"""


def test_a_body_continuation_walks_blended_bodies_and_writes_the_optimum_only_on_the_participants(
        tmp_path: Path, monkeypatch) -> None:
    import json

    import optim.fit as F
    from eom.params import BODY_PARAMS
    from optim.problem import base_params
    from optim.scenario import load_scenario

    (tmp_path / "me.toml").write_text(ME)
    (tmp_path / "fit.toml").write_text(BODY_CONTINUATION)
    s = load_scenario(tmp_path / "fit.toml")
    assert [st.name for st in s.stages] == ["morph01", "morph02", "morph03"]
    assert [st.body_blend for st in s.stages] == [("nominal", 1 / 3), ("nominal", 2 / 3), None]
    assert s.as_json()["stages"][0]["body_blend"] == ["nominal", 1 / 3] and "body_blend" not in s.as_json()["stages"][2]
    me, nom = base_params(str(tmp_path / "me.toml")), base_params(None)
    half = F.blended_body(("nominal", 0.5), str(tmp_path / "me.toml"))
    for i, spec in enumerate(BODY_PARAMS):
        assert half[spec.name] == pytest.approx(0.5 * (me[i] + nom[i]))
    assert F.blended_body(("nominal", 0.0), str(tmp_path / "me.toml")) == {b.name: float(nom[i])
                                                                            for i, b in enumerate(BODY_PARAMS)}
    bodies, writes = [], []
    real_stage, real_write = F._fit_stage, F._write_json

    def spy_stage(scenario, stage, spec, *a, **k):
        bodies.append(dict(spec.fixed).get("m_thigh"))
        return real_stage(scenario, stage, spec, *a, **k)

    def spy_write(path, data):
        if Path(path).name == "optimum.json":
            writes.append(len(bodies))
        return real_write(path, data)

    monkeypatch.setattr(F, "_fit_stage", spy_stage)
    monkeypatch.setattr(F, "_write_json", spy_write)
    F.fit(s, tmp_path / "out", log=open(tmp_path / "log.txt", "w"))
    thigh = [b.name for b in BODY_PARAMS].index("m_thigh")
    assert me[thigh] != nom[thigh]
    assert bodies[:2] == pytest.approx([nom[thigh] + (me[thigh] - nom[thigh]) * a for a in (1 / 3, 2 / 3)])
    assert bodies[2] is None
    assert writes and all(n == 3 for n in writes)   # optimum.json only from the participant's own body
    assert json.loads((tmp_path / "out" / "scenario.json").read_text())["stages"][1]["body_blend"][1] == 2 / 3


def test_an_nsga_stages_best_keeps_the_parameters_its_design_adds(tmp_path: Path, monkeypatch) -> None:
    """Session 9's bug: the NSGA-II stage's best kept only the 28, so optimum.json (and the next
    stage's start) took the added design parameters (hip_S0, swing_hf_GL, ...) from the table,
    not from the paper's optimum, and the fit's final check walked another walker."""
    import optim.results
    from neuromech.params import OPTIMISED, PARAM_NAMES, nominal_params
    from optim.fit import _stage_best
    from optim.scenario import parse_scenario

    doc = {"participant": "nominal", "stage": [{"name": "nsga", "algorithm": "nsga2", "pop_size": 4,
                                                 "objectives": ["eq12", "eq14"], "constraints": ["staged_band"],
                                                 "design": {"hip_S0": [0.01, 0.1], "APF_G_L": [0.3, 0.6]}}]}
    stage = parse_scenario(doc).stages[0]
    opt = {**dict(zip(PARAM_NAMES, map(float, nominal_params()))), "hip_S0": 0.0777, "APF_G_L": 0.42}
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "optimum.json").write_text(json.dumps(opt))
    monkeypatch.setattr(optim.results, "write_results", lambda folder, out: {"optimum": {"idx": 0}, "robustness": {}})
    monkeypatch.setattr(optim.results, "robust", lambda *a: True)
    best = _stage_best(stage, tmp_path)
    assert best["walker"] and best["values"]["hip_S0"] == 0.0777 and best["values"]["APF_G_L"] == 0.42
    assert set(best["values"]) == set(OPTIMISED) | {"hip_S0"}


def test_an_nsga_stage_whose_optimum_check_cannot_run_is_not_marked_done(tmp_path: Path, monkeypatch) -> None:
    """Session 11: a fit whose model changed under it could not re-simulate its optimum (status
    "error"); the stage was marked done with its first walker as the fit's optimum, and a resume
    never redid the check.  Now the stage's best raises FitError naming why, so ``done`` is not written
    and running the command again redoes the check."""
    import optim.results
    from optim.fit import FitError, _stage_best
    from optim.scenario import parse_scenario

    doc = {"participant": "nominal", "stage": [{"name": "nsga", "algorithm": "nsga2", "pop_size": 4,
                                                 "objectives": ["eq12", "eq14"], "constraints": ["staged_band"]}]}
    stage = parse_scenario(doc).stages[0]
    broken = {"half_step": {"status": "error", "cause": "KeyError: 'a parameter'"},
              "double_duration": {"status": "completed"}}
    monkeypatch.setattr(optim.results, "write_results", lambda folder, out: {"optimum": {"idx": 0},
                                                                             "robustness": broken})
    with pytest.raises(FitError, match="could not run.*KeyError"):
        _stage_best(stage, tmp_path)
    fell = {"half_step": {"status": "fell", "cause": "hip too low", "speed": None},
            "double_duration": {"status": "completed", "speed": 1.25, "mechanism": 0.0}}
    from neuromech.params import PARAM_NAMES, nominal_params

    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "optimum.json").write_text(json.dumps(dict(zip(PARAM_NAMES, map(float, nominal_params())))))
    monkeypatch.setattr(optim.results, "write_results", lambda folder, out: {"optimum": {"idx": 0}, "robustness": fell})
    assert _stage_best(stage, tmp_path)["walker"] is False  # a fall in the check is a result, not an error
