"""A run folder can be trusted (issue 20): no code from a store, a damaged store refused by
name, one run per folder, ``--results`` replaced whole or not at all, names confined to ``--out``."""

from __future__ import annotations

import os
import pickle
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from optim.nsga import main
from optim.store import Store
from tests._store_rows import stored_rows

ROOT = Path(__file__).resolve().parent.parent
TINY = 'participant = "WBDS01"\nseed = 7\nduration = 0.5\npop_size = 6\nbackend = "serial"\nout = "run"\n' \
       "[budget]\ngenerations = 2\n"


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A folder holding ``run.toml`` and the finished 2-generation run it describes."""
    folder = tmp_path_factory.mktemp("finished")
    (folder / "run.toml").write_text(TINY)
    assert main(["--config", str(folder / "run.toml")]) == 0
    return folder


def _copy(finished: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "copy"
    shutil.copytree(finished, dst)
    (dst / "run" / "run.lock").unlink(missing_ok=True)
    return dst


def _refused(folder: Path, capsys, *words: str) -> None:
    capsys.readouterr()
    assert main(["--config", str(folder / "run.toml"), "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and all(w in err[0] for w in words), err


def _sql(folder: Path, *statements: str) -> None:
    db = sqlite3.connect(str(folder / "run" / "store.sqlite"))
    for s in statements:
        db.execute(s)
    db.commit()
    db.close()


@pytest.mark.parametrize(("damage", "words"), [
    ("DROP TABLE evaluations", ("damaged store", "evaluations")),
    ("UPDATE evaluations SET objectives = '{\"F\": [0.0, 0.0], \"G\": [0.0]}', f1 = 0.0 "
     "WHERE generation = 1 AND idx = 0", ("damaged store", "generation 1")),
    ("DELETE FROM evaluations WHERE generation = 2 AND idx = 3", ("damaged store", "generation 2")),
    ("DELETE FROM run WHERE key = 'spec'", ("damaged store", "spec")),
])
def test_a_damaged_store_is_refused_by_name(finished, tmp_path, capsys, damage, words):
    folder = _copy(finished, tmp_path)
    _sql(folder, damage)
    _refused(folder, capsys, *words)


def test_a_truncated_store_is_refused_by_name(finished, tmp_path, capsys):
    folder = _copy(finished, tmp_path)
    path = folder / "run" / "store.sqlite"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    _refused(folder, capsys, "damaged store")


def test_an_intact_store_passes_the_check_on_opening(finished, tmp_path):
    Store(_copy(finished, tmp_path) / "run").close()


class _Marker:
    """Unpickling this creates the marker file: what a crafted checkpoint would run."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_a_crafted_pickled_checkpoint_runs_no_code_on_resume(finished, tmp_path, capsys):
    folder = _copy(finished, tmp_path)
    marker = tmp_path / "pwned"
    _sql(folder, "DROP TABLE checkpoints",
         "CREATE TABLE checkpoints (generation INTEGER PRIMARY KEY, algorithm BLOB NOT NULL, rng_state TEXT, "
         "state TEXT, created REAL)")
    db = sqlite3.connect(str(folder / "run" / "store.sqlite"))
    db.execute("INSERT INTO checkpoints (generation, algorithm) VALUES (2, ?)", (pickle.dumps(_Marker(str(marker))),))
    db.commit()
    db.close()
    _refused(folder, capsys, "pickled")
    assert not marker.exists()


def test_a_checkpoint_that_is_not_a_json_object_is_refused_by_name(finished, tmp_path, capsys):
    folder = _copy(finished, tmp_path)
    _sql(folder, "UPDATE checkpoints SET state = '[1, 2]'")
    _refused(folder, capsys, "checkpoint", "not a JSON object")


def test_a_second_run_on_a_folder_in_use_is_refused_by_name(tmp_path, capsys):
    (tmp_path / "run.toml").write_text(TINY)
    holder = Store(tmp_path / "run")
    holder.lock()  # another run holds the folder
    try:
        assert main(["--config", str(tmp_path / "run.toml")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "in use by another run" in err[0] and f"pid {os.getpid()}" in err[0], err
        assert holder.count() == 0
    finally:
        holder.close()


_KILL_HALF_WAY = """
import os, signal, sys
import optim.results as r
def kill(*a, **k):  # after archive.csv and front.csv are written: kill -9
    os.kill(os.getpid(), signal.SIGKILL)
r.pick_optimum = kill
r.write_results(sys.argv[1], sys.argv[2], check=False)
"""


def test_results_killed_half_way_leave_the_previous_results_intact(finished, tmp_path):
    from optim.results import write_results

    results = tmp_path / "results"
    write_results(finished / "run", results, check=False)
    (results / "run.json").write_text('{"previous": 1}\n')  # whatever the previous run wrote
    before = {p.name: p.read_bytes() for p in results.iterdir()}
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-c", _KILL_HALF_WAY, str(finished / "run"), str(results)], env=env,
                       cwd=ROOT, capture_output=True)
    assert p.returncode == -9, p.stderr
    assert {q.name: q.read_bytes() for q in results.iterdir()} == before
    write_results(finished / "run", results, check=False)  # the next complete write replaces them whole
    assert (results / "run.json").read_bytes() != before["run.json"]


def test_export_writes_nothing_outside_its_folder_for_a_name_with_a_path(tmp_path):
    from neuromech.opensim_export import export

    out = tmp_path / "a" / "o"
    t = np.linspace(0, 0.01, 3)
    with pytest.raises(ValueError, match="name"):
        export(out, np.zeros(1), t, np.zeros((3, 9)), np.zeros((3, 8)), np.zeros((3, 8)), name="../../evil")
    assert list(tmp_path.rglob("*")) == []


def test_opensim_export_refuses_a_name_that_leaves_out(tmp_path, capsys, monkeypatch):
    from neuromech.opensim_export import main as export_main

    monkeypatch.chdir(tmp_path)
    assert export_main(["--name", "../../evil", "--out", "o", "--duration", "0.01"]) == 2
    assert "--name" in capsys.readouterr().err
    assert list(tmp_path.rglob("*")) == [] and not (tmp_path.parent.parent / "evil.osim").exists()


_AT_ONCE = """
import sys
from optim.nsga import main  # imported first; then both processes start the run when told to
print("ready", flush=True)
sys.stdin.readline()
sys.exit(main(["--config", sys.argv[1]]))
"""


def two_optimisers_at_once(tmp_path: Path) -> tuple[int, str]:
    """Two optimisers (seeds 7 and 8) on one out folder, released at the same moment once both
    have imported everything; asserts that exactly one is refused (exit 2, one line naming the
    folder and the lock) and that the store is the other one's run, complete and equal to it run
    alone; returns the winner's seed and the refusal."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    out = tmp_path / "shared"
    configs = {}
    for seed in (7, 8):
        (tmp_path / f"s{seed}").mkdir()
        configs[seed] = tmp_path / f"s{seed}" / "run.toml"
        configs[seed].write_text(TINY.replace("seed = 7", f"seed = {seed}").replace('out = "run"', f'out = "{out}"')
                                 .replace("[budget]", "eval_delay_s = 0.2\n[budget]")
                                 .replace("generations = 2", "generations = 1"))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = {seed: subprocess.Popen([sys.executable, "-c", _AT_ONCE, str(path)], cwd=ROOT, env=env, text=True,
                                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for seed, path in configs.items()}
    try:
        for p in procs.values():
            assert p.stdout.readline().strip() == "ready", p.stderr.read()
        for p in procs.values():  # go
            p.stdin.write("\n")
            p.stdin.flush()
        done = {seed: p.communicate(timeout=300) for seed, p in procs.items()}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    codes = {seed: p.returncode for seed, p in procs.items()}
    assert sorted(codes.values()) == [0, 2], (codes, {s: d[1][-1500:] for s, d in done.items()})
    winner = next(s for s, c in codes.items() if c == 0)
    loser = next(s for s, c in codes.items() if c == 2)
    err = done[loser][1].strip().splitlines()
    assert len(err) == 1 and str(out) in err[0] and "run.lock" in err[0] and "in use by another run" in err[0], err
    store = Store(out)
    try:
        assert store.get("spec")["stage"]["seed"] == winner and store.get("sessions") == 1
        assert str(configs[winner]) in store.get("command_1")
        assert store.count() == 6 and [g["generation"] for g in store.generations()] == [1]
        assert store.last_checkpoint()[0] == 1
    finally:
        store.close()
    alone = tmp_path / "alone"
    alone.mkdir()
    (alone / "run.toml").write_text(configs[winner].read_text().replace(f'out = "{out}"', 'out = "run"'))
    assert main(["--config", str(alone / "run.toml")]) == 0
    assert stored_rows(out) == stored_rows(alone / "run")
    return winner, err[0]


def test_two_optimisers_started_together_on_one_folder_one_is_refused(tmp_path):
    two_optimisers_at_once(tmp_path)


@pytest.mark.slow
def test_two_optimisers_started_together_ten_times(tmp_path):
    winners = [two_optimisers_at_once(tmp_path / f"r{k}")[0] for k in range(10)]
    print(f"10/10: one refused each time; winners by seed {winners}")
