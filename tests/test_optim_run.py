"""The NSGA-II runner end to end on tiny runs (population 6, 3 generations, 0.5-s simulations):
serial, local processes and a Dask LocalCluster give the same run bit for bit; kill -9 in the
middle of a generation, the store stays readable and --resume ends where the uninterrupted run
ends; bad configurations are rejected naming the field; hung and dying workers; results."""

import json
import os
import signal
import sqlite3
import sys
from pathlib import Path

import numpy as np
import pytest

from optim.config import ConfigError, load_config, parse_config
from optim.nsga import main, run
from optim.search import final_population
from optim.store import Store
from tests._kill import kill_when
from tests._store_rows import stored_rows

ROOT = Path(__file__).resolve().parent.parent
TINY = {"participant": "WBDS01", "seed": 7, "duration": 0.5, "pop_size": 6, "backend": "serial"}


def _toml(d: dict) -> str:
    lines, tables = [], []
    for k, v in d.items():
        if isinstance(v, dict):
            tables.append(f"[{k}]\n" + "".join(f"{kk} = {json.dumps(vv)}\n" for kk, vv in v.items()))
        else:
            lines.append(f"{k} = {json.dumps(v)}\n")
    return "".join(lines) + "".join(tables)


def _config(folder: Path, **over) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    d = {**TINY, "out": "run", "budget": {"generations": 3}, **over}
    path = folder / "run.toml"
    path.write_text(_toml(d))
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The uninterrupted serial run every other run is compared with."""
    folder = tmp_path_factory.mktemp("reference")
    cfg = load_config(_config(folder))
    summary = run(cfg, out=open(os.devnull, "w"))
    assert summary.generations == 3 and summary.evaluations == 18
    return cfg.out


def test_serial_run_store_and_progress(reference: Path, tmp_path: Path, capsys) -> None:
    rows = stored_rows(reference)
    assert len(rows) == 18 and {r[0] for r in rows} == {1, 2, 3}
    store = Store(reference)
    try:
        gens = store.generations()
        assert [g["generation"] for g in gens] == [1, 2, 3]
        row = store.evaluations()[0]
        for col in ("params", "f1", "f2", "g", "status", "cause", "time_walked", "distance", "speed",
                    "cot_krishnaswamy2011", "cot_umberger2003", "cot_bhargava2004", "wall_s"):
            assert row[col] is not None, col
        assert len(json.loads(row["params"])) == 28
        for r in store.evaluations():  # the mechanism measure: for completed walks only
            assert (r["mechanism"] is not None) == (r["status"] == "completed") == (r["shape_penalty"] is not None)
        assert store.last_checkpoint()[0] == 3
    finally:
        store.close()
    # the CLI: a second run into the same folder is refused; progress lines and a summary otherwise
    cfg = _config(tmp_path, budget={"generations": 2})
    assert main(["--config", str(cfg)]) == 0
    out = capsys.readouterr().out
    assert sum(ln.startswith("gen ") for ln in out.splitlines()) == 2
    assert "eval/s" in out and "in band" in out and "done:" in out
    assert main(["--config", str(cfg)]) == 2
    assert "--resume" in capsys.readouterr().err


def test_processes_backend_equals_serial(reference: Path, tmp_path: Path) -> None:
    cfg = load_config(_config(tmp_path, backend="processes", workers=2))
    run(cfg, out=open(os.devnull, "w"))
    assert stored_rows(cfg.out) == stored_rows(reference)


def test_dask_local_cluster_equals_serial(reference: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        cfg = load_config(_config(tmp_path, backend="dask", scheduler=cluster.scheduler_address))
        run(cfg, out=open(os.devnull, "w"))
    assert stored_rows(cfg.out) == stored_rows(reference)


def test_kill9_mid_generation_then_resume_equals_uninterrupted(reference: Path, tmp_path: Path) -> None:
    path = _config(tmp_path, eval_delay_s=0.05)
    db_file = tmp_path / "run" / "store.sqlite"

    def in_generation_2(db):
        ck = db.execute("SELECT MAX(generation) FROM checkpoints").fetchone()[0]
        n2 = db.execute("SELECT COUNT(*) FROM evaluations WHERE generation = 2").fetchone()[0]
        return n2 if ck == 1 and 1 <= n2 <= 4 else None

    proc, partial = kill_when([sys.executable, "-m", "optim.nsga", "--config", str(path)], ROOT, db_file,
                              in_generation_2, timeout_s=120)
    assert partial is not None, f"did not catch generation 2 in flight: {proc.stderr.read().decode()[-2000:]}"
    assert proc.returncode == -signal.SIGKILL
    # the store survived: intact, the checkpoint of generation 1, the partial generation 2
    db = sqlite3.connect(str(db_file))
    assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    db.close()
    store = Store(db_file)
    try:
        assert store.last_checkpoint()[0] == 1
        kept = {(r["generation"], r["idx"]): r["x_hash"] for r in store.evaluations()}
        assert sum(g == 2 for g, _ in kept) >= partial
    finally:
        store.close()
    assert main(["--config", str(path), "--resume"]) == 0
    assert stored_rows(tmp_path / "run") == stored_rows(reference)
    for a, b in zip(final_population(tmp_path / "run"), final_population(reference)):
        assert np.array_equal(a, b)
    store = Store(db_file)
    try:
        again = {(r["generation"], r["idx"]): r["x_hash"] for r in store.evaluations()}
        assert all(again[k] == v for k, v in kept.items())       # nothing evaluated before the kill was lost
        assert store.get("sessions") == 2
    finally:
        store.close()


BAD = [
    ({"backend": "gpu"}, "backend"),
    ({"backend": "dask"}, "scheduler"),
    ({"pop_size": 1}, "pop_size"),
    ({"pop_size": 6.5}, "pop_size"),
    ({"duration": -1.0}, "duration"),
    ({"participant": "WBDS99"}, "participant"),
    ({"seed": "one"}, "seed"),
    ({"start": "sobol"}, "start"),
    ({"params": "missing.json"}, "params"),
    ({"budget": {"generation": 3}}, "budget.generation"),
    ({"budget": {"time_s": 0}}, "budget.time_s"),
    ({"population": 10}, "population"),
    ({"start_sigma": 0.1}, "start_sigma"),
    ({"start_sigma": -0.1}, "start_sigma"),
    ({"mechanism_max": -0.1}, "mechanism_max"),
    ({"mechanism_max": "0.1"}, "mechanism_max"),
    ({"mechanism_max": float("inf")}, "mechanism_max"),
    ({"mechanism_max": True}, "mechanism_max"),
    ({"shape_weight": -1.0}, "shape_weight"),
    ({"shape_weight": float("nan")}, "shape_weight"),
]


@pytest.mark.parametrize("over, field", BAD)
def test_bad_config_rejected_naming_the_field(over: dict, field: str, tmp_path: Path) -> None:
    doc = {**TINY, "out": "run", **over}
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")) as e:
        parse_config(doc, tmp_path)
    assert "allowed" in str(e.value) or "must" in str(e.value) or "missing" in str(e.value) \
        or "no such" in str(e.value) or "not a shipped" in str(e.value)


def test_mechanism_fields_validated_naming_field_and_range_and_off_by_default(tmp_path: Path) -> None:
    from optim.nsga import spec_of

    for over in ({"mechanism_max": -0.5}, {"shape_weight": "heavy"}):
        (name, v), = over.items()
        with pytest.raises(ConfigError) as e:
            parse_config({"out": "o", **over}, tmp_path)
        assert str(e.value) == f"{name} = {v!r}: must be a finite number >= 0.0"
    off = parse_config({"out": "o"}, tmp_path)
    assert off.mechanism_max is None and off.shape_weight == 0.0
    assert spec_of(off).cost.mechanism_max is None and spec_of(off).cost.shape_weight == 0.0
    on = parse_config({"out": "o", "mechanism_max": 0, "shape_weight": 0.5}, tmp_path)
    assert on.mechanism_max == 0.0 and isinstance(on.mechanism_max, float) and on.shape_weight == 0.5
    assert (spec_of(on).cost.mechanism_max, spec_of(on).cost.shape_weight) == (0.0, 0.5)
    assert on.as_json()["shape_weight"] == 0.5


def test_bad_config_file_cli(tmp_path: Path, capsys) -> None:
    path = tmp_path / "run.toml"
    path.write_text('out = "x"\nbackend = "threads"\n')
    assert main(["--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert "backend" in err and "'serial', 'processes', 'dask'" in err
    path.write_text("out = \n")
    assert main(["--config", str(path)]) == 2
    assert "invalid TOML" in capsys.readouterr().err
    assert parse_config({"out": "o"}, tmp_path).budget.stall_generations == 10


def test_hung_simulation_timed_out_and_dead_worker_retried(tmp_path: Path) -> None:
    from optim.backends import ProcessBackend
    from optim.cost import paper_cost
    from optim.problem import ProblemSpec
    from optim.space import Scaling

    s = Scaling()
    mid = 0.5 * (s.xl[0] + s.xu[0])
    base = {"participant": None, "cost": paper_cost(duration=0.3)}
    hang = ProblemSpec(**base, fault=(("kind", "hang"), ("below", mid)))
    with ProcessBackend(hang, workers=2, timeout_s=3.0) as b:
        recs = b.map([s.xl, s.xu])
    assert recs[0]["metrics"]["status"] == "timed_out" and recs[1]["metrics"]["status"] != "timed_out"
    die_once = ProblemSpec(**base, fault=(("kind", "die"), ("below", mid), ("marker", str(tmp_path / "died"))))
    with ProcessBackend(die_once, workers=1, timeout_s=30.0, retries=2) as b:
        rec, = b.map([s.xl])
        assert b.restarts == 1
    assert rec["attempts"] == 2 and rec["metrics"]["status"] not in ("crashed", "error")


def test_a_worker_running_another_model_than_its_search_stops_it_by_name(monkeypatch) -> None:
    """A worker spawned after a model source was edited (its model digest differs from its
    parent's) must not evaluate: the backend raises a BackendError saying so, instead of storing
    every evaluation as failed (session 11: a parameter added during two participants' fits)."""
    import eom.compile
    from optim.backends import BackendError, ProcessBackend
    from optim.cost import paper_cost
    from optim.problem import ProblemSpec
    from optim.space import Scaling

    s = Scaling()
    monkeypatch.setattr(eom.compile, "model_digest", lambda: "a model edited since")
    with ProcessBackend(ProblemSpec(cost=paper_cost(duration=0.3)), workers=1, timeout_s=30.0) as b:
        with pytest.raises(BackendError, match="changed after this search started"):
            b.map([s.xl])


@pytest.mark.slow
def test_worker_dying_every_time_is_recorded_as_crashed() -> None:
    from optim.backends import ProcessBackend
    from optim.cost import paper_cost
    from optim.problem import ProblemSpec
    from optim.space import Scaling

    s = Scaling()
    spec = ProblemSpec(cost=paper_cost(duration=0.3), fault=(("kind", "die"), ("below", 0.5 * (s.xl[0] + s.xu[0]))))
    with ProcessBackend(spec, workers=1, timeout_s=30.0, retries=1) as b:
        rec, ok = b.map([s.xl, s.xu])
    assert rec["metrics"]["status"] == "crashed" and rec["attempts"] == 2
    assert ok["metrics"]["status"] != "crashed"


def test_results_pick_the_papers_optimum(reference: Path, tmp_path: Path) -> None:
    """Band walkers injected into a copy of the reference store: the paper's rule picks the
    highest R within one SD of the human COT, and optimum.json runs as it is."""
    import shutil

    from neuromech.simulate import main as simulate_main
    from optim.results import HUMAN_NET_COT, write_results
    from optim.space import Scaling

    run_dir = tmp_path / "run"
    shutil.copytree(reference, run_dir)
    s = Scaling()
    store = Store(run_dir)
    # the run's facts stay; its own 18 evaluations go (whether a 3-generation run finds a band
    # walker depends on the bounds and the seed), so the archive holds exactly the candidates below
    store.db.execute("DELETE FROM evaluations")
    store.db.execute("DELETE FROM digests")  # a synthetic store: its checksums go with the rows
    mean, sd, _ = HUMAN_NET_COT
    cands = [(mean + 0.5 * sd, 0.80), (mean - 0.9 * sd, 0.85), (mean + 3 * sd, 0.95), (mean, 0.70)]
    rng = np.random.default_rng(0)
    try:
        for k, (cot, r) in enumerate(cands):
            x = rng.uniform(s.xl, s.xu)
            m = {"status": "completed", "cause": "completed", "time_walked": 20.0, "duration": 20.0, "distance": 25.0,
                 "steps": 36, "speed": 1.25, "strides": 8, "cot": dict.fromkeys(
                     ("krishnaswamy2011", "umberger2003", "bhargava2004"), cot),
                 "r": dict.fromkeys(("ankle", "knee", "hip"), r), "r_mean": r}
            store.add_evaluation(99, k, x, {"F": [cot, 1 - r], "G": [0.0], "metrics": m, "values": s.values(x),
                                            "walker": True})
    finally:
        store.close()
    res = tmp_path / "results"
    info = write_results(run_dir, res, command="test", check=False)
    assert info["optimum_rule"] == "paper" and info["optimum"]["r_mean"] == 0.85
    assert info["human_net_cot"]["mean"] == mean and info["generations"] == 3 and info["seed"] == 7
    archive = (res / "archive.csv").read_text().splitlines()
    assert len(archive) == 1 + len(cands) and archive[0].startswith("generation,idx,speed,cot_krishnaswamy2011")
    front = (res / "front.csv").read_text().splitlines()
    assert len(front) == 1 + 2   # (mean - 0.9 sd, R .85) dominates the other two inside; (mean + 3 sd, R .95)
    opt = json.loads((res / "optimum.json").read_text())
    assert "APF_k" in opt and "m_hat" not in opt
    assert simulate_main(["--participant", "WBDS01", "--params", str(res / "optimum.json"), "--duration", "0.2",
                          "--out", str(tmp_path / "sim")]) in (None, 0)
    assert (tmp_path / "sim" / "summary.json").is_file()


def test_seeded_start_and_fixed_params(tmp_path: Path) -> None:
    """start = [files]: the first generation begins with those parameter sets (the rest random);
    params = file: fixed non-optimised values reach every evaluation."""
    from neuromech.params import PARAM_INDEX
    from optim.problem import Context, ProblemSpec

    seed_file = tmp_path / "seed.json"
    seed_file.write_text(json.dumps({"APF_k": 250000.0, "hat_Kp": 2.5, "knee_ref": 0.5}))
    fixed_file = tmp_path / "fixed.json"
    fixed_file.write_text(json.dumps({"ankle_Kd": 0.7}))
    cfg = load_config(_config(tmp_path, start=["seed.json"], params="fixed.json", budget={"generations": 1}))
    run(cfg, out=open(os.devnull, "w"))
    store = Store(cfg.out)
    try:
        rows = store.evaluations("generation = 1")
        first = json.loads(rows[0]["params"])
        assert first["APF_k"] == pytest.approx(250000.0) and first["hat_Kp"] == pytest.approx(2.5)
        assert first["knee_ref"] == pytest.approx(0.5)
        assert len({r["x_hash"] for r in rows}) == 6
        spec = store.get("spec")
        assert spec["fixed"] == [["ankle_Kd", 0.7]]
    finally:
        store.close()
    ctx = Context(ProblemSpec(participant="WBDS01", fixed=(("ankle_Kd", 0.7),)))
    assert ctx.base[PARAM_INDEX["ankle_Kd"]] == 0.7


def test_seeded_start_with_sigma_perturbs_the_seed(tmp_path: Path) -> None:
    """start_sigma > 0: the first generation is the seed and Gaussian perturbations of it (in the
    [0, 1] search scale), all inside the bounds and close to the seed, not uniformly random."""
    from optim.problem import ProblemSpec, WalkingProblem

    seed_file = tmp_path / "seed.json"
    seed_file.write_text(json.dumps({"APF_k": 250000.0, "hat_Kp": 2.5, "knee_ref": 0.5}))
    cfg = load_config(_config(tmp_path, start=["seed.json"], start_sigma=0.02, budget={"generations": 1}))
    from optim.algorithms import initial_population
    from optim.nsga import stage_of

    problem = WalkingProblem(ProblemSpec(participant="WBDS01"))
    X = initial_population(stage_of(cfg), problem, [problem.encode_params({"APF_k": 250000.0, "hat_Kp": 2.5,
                                                                             "knee_ref": 0.5})])
    x0 = problem.encode_params({"APF_k": 250000.0, "hat_Kp": 2.5, "knee_ref": 0.5})
    assert X.shape == (cfg.pop_size, problem.n_var)
    np.testing.assert_array_equal(X[0], x0)
    span = problem.xu - problem.xl
    dev = np.abs(X[1:] - x0) / span
    assert np.all(X >= problem.xl) and np.all(X <= problem.xu)
    assert 0.0 < np.median(dev) < 0.05 and np.all(np.any(X[1:] != x0, axis=1))


@pytest.mark.slow
def test_robustness_check_of_an_optimum(reference: Path) -> None:
    from optim.results import robustness

    store = Store(reference)
    try:
        out = robustness(store, store.evaluations()[0], duration=0.5)
    finally:
        store.close()
    assert out["half_step"]["dt"] == 2.5e-4 and out["double_duration"]["duration"] == 1.0
    assert {out[k]["status"] for k in out} <= {"completed", "fell", "blew_up", "error"}


@pytest.mark.slow
def test_dask_hung_task_timed_out_and_worker_restarted() -> None:
    distributed = pytest.importorskip("distributed")
    from optim.backends import DaskBackend
    from optim.cost import paper_cost
    from optim.problem import ProblemSpec
    from optim.space import Scaling

    s = Scaling()
    spec = ProblemSpec(cost=paper_cost(duration=0.3), fault=(("kind", "hang"), ("below", 0.5 * (s.xl[0] + s.xu[0]))))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        with DaskBackend(spec, cluster.scheduler_address, timeout_s=8.0) as b:
            hung, ok = b.map([s.xl, s.xu])
    assert hung["metrics"]["status"] == "timed_out"
    assert ok["metrics"]["status"] not in ("timed_out", "crashed", "error")


def test_resume_extends_a_finished_run_and_refuses_another_problem(reference: Path, tmp_path: Path, capsys) -> None:
    import shutil

    shutil.copytree(reference, tmp_path / "run")
    path = _config(tmp_path, budget={"generations": 4})
    assert main(["--config", str(path), "--resume"]) == 0
    rows = stored_rows(tmp_path / "run")
    assert rows[:18] == stored_rows(reference) and len(rows) == 24 and rows[-1][0] == 4
    assert "gen    4" in capsys.readouterr().out
    path = _config(tmp_path, seed=8, duration=0.6)
    assert main(["--config", str(path), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "differs" in err and "seed" in err and "duration" in err


def test_shipped_configs_are_valid() -> None:
    paths = sorted((ROOT / "optim" / "configs").glob("*.toml"))
    assert [p.stem for p in paths] == ["WBDS01", "WBDS04", "WBDS05", "WBDS06", "WBDS11", "WBDS18", "WBDS19",
                                       "WBDS20", "WBDS22"]
    for p in paths:
        cfg = load_config(p)
        assert cfg.participant == p.stem and cfg.out == (ROOT / "runs" / p.stem).resolve()
        assert cfg.pop_size == 100 and cfg.budget.stall_generations == 10 and cfg.start == ()


def _narrow_kf(monkeypatch) -> None:
    """Make the code's KF_k lower bound 10x higher (as before a widening)."""
    import neuromech.params as P
    from neuromech.params import OPTIMISED

    real = P.optimised_bounds

    def narrower():
        lo, hi = real()
        lo = lo.copy()
        lo[OPTIMISED.index("KF_k")] *= 10.0
        return lo, hi

    monkeypatch.setattr(P, "optimised_bounds", narrower)


def test_resume_continues_in_bounds_widened_since_the_run_started(tmp_path: Path, monkeypatch) -> None:
    """The paper's rule (a bound reached is expanded and the optimisation rerun): a resumed run
    adopts the widened bounds of the code, records them, and its new generations may use them."""
    from neuromech.params import OPTIMISED, optimised_bounds

    path = _config(tmp_path, budget={"generations": 1})
    with monkeypatch.context() as m:
        _narrow_kf(m)
        run(load_config(path), out=open(os.devnull, "w"))
    path = _config(tmp_path, budget={"generations": 2})
    log = tmp_path / "log.txt"
    with open(log, "w") as fh:
        run(load_config(path), resume=True, out=fh)
    assert "bounds widened since generation 1 (KF_k)" in log.read_text()
    store = Store(tmp_path / "run")
    try:
        rec = store.get("bounds_widened_2")
        history = store.get("bounds_history")
        new_kf = [json.loads(r["params"])["KF_k"] for r in store.evaluations("generation = 2")]
    finally:
        store.close()
    lo = optimised_bounds()[0][OPTIMISED.index("KF_k")]
    assert rec["generation"] == 1 and rec["bounds"]["KF_k"][0] == pytest.approx(10 * lo)
    assert rec["bounds"]["KF_k"][2] == pytest.approx(lo)
    assert [h["generation"] for h in history] == [0, 1] and history[1]["lower"][OPTIMISED.index("KF_k")] == lo
    assert min(new_kf) >= lo
    # a third session replays both: the widening is applied again at generation 1
    path = _config(tmp_path, budget={"generations": 3})
    assert run(load_config(path), resume=True, out=open(os.devnull, "w")).generations == 3


def test_resume_refuses_bounds_narrowed_since_the_run_started(tmp_path: Path, monkeypatch) -> None:
    run(load_config(_config(tmp_path, budget={"generations": 1})), out=open(os.devnull, "w"))
    _narrow_kf(monkeypatch)
    with pytest.raises(ConfigError, match=r"KF_k.*narrower"):
        run(load_config(_config(tmp_path, budget={"generations": 2})), resume=True, out=open(os.devnull, "w"))
