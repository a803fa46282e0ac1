"""Every command (``python -m`` entry points and console scripts) refuses a bad argument or file
before any work: exit status 2, one line ``<prog>: error: ...`` naming the argument, and no new
file or folder (issue 20)."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _no_work(*a, **k):
    raise AssertionError("the command started its work on a bad input")


@pytest.fixture
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A working folder with the files the bad inputs name; the simulation, the search and the
    study are replaced by a function that fails the test if called."""
    (tmp_path / "afile.txt").write_text("x")
    (tmp_path / "w.txt").write_text("x")
    (tmp_path / "binary.toml").write_bytes(bytes(range(256)))
    (tmp_path / "adir").mkdir()
    (tmp_path / "deep.json").write_text("[" * 200_000)
    (tmp_path / "nan.json").write_text('{"G_sol": NaN}')
    (tmp_path / "dt.toml").write_text('out = "run"\ndt = 0.0003\n')
    (tmp_path / "nanstart.toml").write_text('out = "run"\nstart = ["nan.json"]\n')
    (tmp_path / "good.toml").write_text('out = "run"\n')
    (tmp_path / "backwards.csv").write_text("x_m,height_m\n2,0\n3,0.02\n2.5,0\n")
    (tmp_path / "nanground.csv").write_text("x_m,height_m\n2,0\n3,nan\n")
    (tmp_path / "results").mkdir()
    monkeypatch.chdir(tmp_path)
    import neuromech.runner
    import neuromech.simulate
    import optim.fit
    import optim.nsga
    import studies.common

    monkeypatch.setattr(neuromech.runner, "simulate", _no_work)
    monkeypatch.setattr(neuromech.simulate, "simulate", _no_work)
    monkeypatch.setattr(optim.nsga, "run_stage", _no_work)
    monkeypatch.setattr(optim.fit, "fit", _no_work)
    monkeypatch.setattr(studies.common, "Study", _no_work)
    return tmp_path


#: (module, arguments, the argument the error line must name)
CASES = [
    # the exports: a file where the folder goes, a basename that is not a C identifier
    ("eom.export", ["--out", "afile.txt"], "--out"),
    ("eom.export", ["--out", "o", "--basename", "my-body"], "--basename"),
    ("eom.export", ["--out", "o", "--basename", "../x"], "--basename"),
    ("neuromech.export", ["--out", "afile.txt"], "--out"),
    ("neuromech.export", ["--out", "o", "--basename", "my-body"], "--basename"),
    ("neuromech.export", ["--out", "o", "--nope"], "--nope"),
    # opensim_export: names confined to --out
    ("neuromech.opensim_export", ["--name", "../../evil", "--out", "o"], "--name"),
    ("neuromech.opensim_export", ["--name", "a/b", "--out", "o"], "--name"),
    ("neuromech.opensim_export", ["--name", "..", "--out", "o"], "--name"),
    ("neuromech.opensim_export", ["--out", "afile.txt"], "--out"),
    ("neuromech.opensim_export", ["--out", "o", "--duration", "nan"], "--duration"),
    ("neuromech.opensim_export", ["--out", "o", "--params", "deep.json"], "deep.json"),
    # animate: refused before simulating
    ("neuromech.animate", ["--out", "a.gif", "--fps", "0"], "--fps"),
    ("neuromech.animate", ["--out", "a.gif", "--fps", "nan"], "--fps"),
    ("neuromech.animate", ["--out", "a.gif", "--speed", "0"], "--speed"),
    ("neuromech.animate", ["--out", "w.txt"], "--out"),
    ("neuromech.animate", ["--out", "adir"], "--out"),
    ("neuromech.animate", ["--out", "a.gif", "--duration", "-1"], "--duration"),
    ("neuromech.animate", ["--out", "a.gif", "--participant", "WBDS99"], "WBDS99"),
    # stiffness: a bad --out found before the computation
    ("optim.stiffness", ["--out", "afile.txt"], "--out"),
    ("optim.stiffness", ["--duration", "-1"], "--duration"),
    ("optim.stiffness", ["--leg", "x"], "--leg"),
    # simulate
    ("neuromech.simulate", ["--out", "o", "--params", "deep.json"], "deep.json"),
    ("neuromech.simulate", ["--out", "x" * 300], "--out"),
    ("neuromech.simulate", ["--out", "o", "--duration", "0.0001"], "--duration"),
    ("neuromech.simulate", ["--out", "o", "--record-every", "0"], "--record-every"),
    ("neuromech.simulate", ["--out", "afile.txt"], "--out"),
    # perturbations: a push in the past, beyond the duration, NaN; a profile going backwards or NaN
    ("neuromech.simulate", ["--out", "o", "--push=-1,0.1,100"], "--push"),
    ("neuromech.simulate", ["--out", "o", "--duration", "2", "--push", "1.95,0.1,100"], "--push"),
    ("neuromech.simulate", ["--out", "o", "--push", "1,0.1,nan"], "--push"),
    ("neuromech.simulate", ["--out", "o", "--push", "1,0,100"], "--push"),
    ("neuromech.simulate", ["--out", "o", "--push", "1,0.1"], "--push"),
    ("neuromech.simulate", ["--out", "o", "--ground", "backwards.csv"], "--ground"),
    ("neuromech.simulate", ["--out", "o", "--ground", "nanground.csv"], "--ground"),
    ("neuromech.simulate", ["--out", "o", "--ground", "nofile.csv"], "--ground"),
    ("neuromech.simulate", ["--out", "o", "--slope", "nan"], "--slope"),
    ("neuromech.simulate", ["--out", "o", "--duration", "-3"], "--duration"),
    # the search: the configuration and its files checked before a store is made
    ("optim.nsga", ["--config", "binary.toml"], "--config"),
    ("optim.nsga", ["--config", "adir"], "--config"),
    ("optim.nsga", ["--config", "missing.toml"], "--config"),
    ("optim.nsga", ["--config", "dt.toml"], "dt"),
    ("optim.nsga", ["--config", "nanstart.toml"], "start"),
    ("optim.nsga", ["--config", "good.toml", "--results", "afile.txt"], "--results"),
    ("optim.nsga", [], "--config"),
    ("optim.nsga", ["--config", "good.toml", "--scheduler", "localhost:8786"], "--scheduler"),
    ("optim.nsga", ["--config", "good.toml", "--scheduler", "tcp://127.0.0.1:99999"], "--scheduler"),
    ("optim.fit", ["--participant", "nominal", "--out", "o", "--workers", "0"], "--workers"),
    ("optim.fit", ["--participant", "nominal", "--out", "afile.txt"], "--out"),
    ("optim.fit", ["--scenario", "missing.toml", "--out", "o"], "--scenario"),
    ("optim.fit", ["--scenario", "binary.toml", "--out", "o"], "binary.toml"),
    ("optim.fit", ["--participant", "WBDS99", "--out", "o"], "WBDS99"),
    ("optim.fit", ["--participant", "nominal", "--out", "o", "--backend", "dask"], "--backend"),
    ("optim.fit", ["--participant", "nominal", "--out", "o", "--scheduler", "localhost:8786"], "--scheduler"),
    ("optim.fit", ["--participant", "nominal", "--out", "o", "--scheduler", "tcp://127.0.0.1:99999"], "--scheduler"),
    ("optim.fit", ["--participant", "nominal", "--out", "o", "--scheduler", "tcp://127.0.0.1:8786", "--workers", "2"],
     "--scheduler"),
    ("optim.bound_check", ["--values", "missing.json"], "--values"),
    ("optim.bound_check", ["--values", "binary.toml"], "--values"),
    ("optim.bound_check", ["--values", "nan.json", "--steps", "abc"], "--steps"),
    ("optim.bound_check", ["--values", "nan.json", "--sigma", "nan"], "--sigma"),
    ("optim.bound_check", ["--values", "nan.json", "--out", "w.txt"], "--out"),
    ("optim.bound_check", ["--values", "nan.json", "--mech-weight", "inf"], "--mech-weight"),
    # the studies
    ("studies.run_all", ["--timeout", "0"], "--timeout"),
    ("studies.run_all", ["--results", "missing"], "--results"),
    ("studies.run_all", ["--participants", "WBDS99"], "--participants"),
    ("studies.run_all", ["--only", "nope"], "--only"),
    ("studies.run_all", ["--duration", "nan"], "--duration"),
    ("studies.run_all", ["--perturbations", "some"], "--perturbations"),
    ("studies.perturbations", ["--pushes", "100"], "--pushes"),
    ("studies.perturbations", ["--bumps", "2:0"], "--bumps"),
    ("studies.perturbations", ["--speeds", "nan"], "--speeds"),
    ("studies.table1", ["--out", "afile.txt"], "--out"),
    ("eom.__main__", ["--backend", "x"], "--backend"),
]


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@pytest.mark.parametrize(("module", "argv", "named"), CASES, ids=[f"{m} {' '.join(a)[:40]}" for m, a, _ in CASES])
def test_a_bad_input_gives_exit_2_one_line_naming_it_and_no_new_file(folder: Path, capsys, module, argv, named):
    before = _tree(folder)
    status = importlib.import_module(module).main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2, err
    assert len(err) == 1 and ": error: " in err[0] and named in err[0], err
    assert _tree(folder) == before


def test_every_console_script_is_in_the_table_of_bad_inputs():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    tested = {m for m, _, _ in CASES}
    assert {target.split(":")[0] for target in scripts.values()} <= tested


def test_a_closed_stdout_ends_a_command_without_a_traceback(monkeypatch):
    import neuromech.simulate

    class Closed:
        def write(self, s):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(sys, "stdout", Closed())
    assert neuromech.simulate.main(["--help"]) == 0


def test_a_command_piped_into_a_reader_that_has_gone_prints_no_traceback():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([sys.executable, "-m", "optim.nsga", "--help"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, cwd=ROOT, env=env)
    p.stdout.close()  # the reader goes away before the command writes (| head -0)
    err = p.stderr.read().decode()
    assert p.wait() == 0 and "Traceback" not in err, err
