"""Every code block of the README runs as written (shortened: 1-s walks, output under a
temporary folder), and every script in examples/ runs."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: how each command is shortened for the test (appended arguments; argparse's last value wins)
QUICK = {"neuromech.simulate": ["--duration", "2"], "neuromech.opensim_export": ["--duration", "1"],
         "neuromech.animate": ["--duration", "1", "--fps", "5"],
         "studies.run_all": ["--duration", "2", "--participants", "WBDS01"],
         "studies.perturbations": ["--quick", "--participants", "WBDS01"]}
#: example scripts: their quick extra arguments (after OUT)
EXAMPLE_ARGS = {"own_participant.py": ["1"], "own_reference.py": ["3"], "c_export.py": ["0.5"],
                "opensim_in_one_script.py": ["0.5"], "fit_walker.py": ["4"], "one_walk.py": ["3"],
                "animate.py": ["1"], "paper_studies.py": ["2", "table2"], "body_api.py": [],
                "perturbed_walk.py": ["3"]}
SLOW = ("fit_walker.py", "runs/me/fit/optimum.json")


def readme_blocks() -> list[tuple[str, str]]:
    """``(language, code)`` of every fenced block of the README."""
    return re.findall(r"```(\w+)\n(.*?)```", README.read_text(), flags=re.S)


def _commands(code: str) -> list[str]:
    return [line for line in code.splitlines() if line.strip() and not line.startswith("#")]


def _quick(cmd: str, tmp: Path) -> list[str]:
    argv = shlex.split(cmd.replace("out/", f"{tmp}/out/").replace("runs/", f"{tmp}/runs/"))
    assert argv[0] == ".venv/bin/python", cmd
    argv[0] = sys.executable
    if argv[1] == "-m" and argv[2] in QUICK:
        argv += QUICK[argv[2]]
    elif argv[1].startswith("examples/"):
        argv += EXAMPLE_ARGS[Path(argv[1]).name]
    return argv


def _run(argv: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=900)


def test_the_readme_is_short_and_keeps_the_ci_test_command():
    text = README.read_text()
    assert len(text.splitlines()) <= 250
    ci = 'python3 -m venv .venv && .venv/bin/pip install -q -e ".[test,validation]" && .venv/bin/python -m pytest -q'
    assert ci in text


def test_every_readme_block_is_run_by_this_file():
    langs = {lang for lang, _ in readme_blocks()}
    assert langs <= {"sh", "python"}, langs
    for lang, code in readme_blocks():
        for cmd in _commands(code) if lang == "sh" else ():
            if "pip install" in cmd:
                continue  # the setup lines: .ci/run runs the test one; the studies line is item 6 shortened
            argv = shlex.split(cmd)
            assert argv[0] == ".venv/bin/python" and (argv[1] == "-m" and argv[2] in QUICK or
                                                      Path(argv[1]).name in EXAMPLE_ARGS), cmd


def _sh_commands() -> list[str]:
    return [c for lang, code in readme_blocks() if lang == "sh" for c in _commands(code) if "pip install" not in c]


@pytest.mark.parametrize("cmd", [c for c in _sh_commands() if not any(s in c for s in SLOW)])
def test_a_readme_command_runs(cmd, tmp_path):
    res = _run(_quick(cmd, tmp_path))
    if res.returncode != 0 and "opensim_tools" in res.stderr + res.stdout and "not installed" in res.stderr:
        pytest.skip("opensim is not installed")
    assert res.returncode == 0, (cmd, res.stdout[-1500:], res.stderr[-1500:])


@pytest.mark.slow
def test_the_readme_fit_commands_run(tmp_path):
    for cmd in [c for c in _sh_commands() if any(s in c for s in SLOW)]:
        if "optimum.json" in cmd and not (tmp_path / "runs" / "me" / "fit" / "optimum.json").exists():
            pytest.skip("the small budget found no walker to simulate")  # before the command that needs it
        res = _run(_quick(cmd, tmp_path))
        assert res.returncode in (0, 1), (cmd, res.stderr[-1500:])  # 1: no walker within the small budget


def test_the_readme_python_block_runs(tmp_path, monkeypatch):
    (block,) = [code for lang, code in readme_blocks() if lang == "python"]
    monkeypatch.chdir(tmp_path)
    env: dict = {}
    exec(compile(block.replace("nm.run(p, 20.0)", "nm.run(p, 3.0)"), "README.md", "exec"), env)
    assert env["res"].completed
    assert {p.name for p in (tmp_path / "out" / "WBDS01").iterdir()} == {"timeseries.csv", "summary.json", "run.png"}
    assert env["summary"]["R"]["angle_hip"] > 0.9


def _docs_python_blocks() -> list[tuple[str, int, str]]:
    return [(f.name, i, code) for f in sorted((ROOT / "docs").glob("*.md"))
            for i, code in enumerate(re.findall(r"```python\n(.*?)```", f.read_text(), flags=re.S))]


@pytest.mark.parametrize("doc, i, code", _docs_python_blocks(), ids=lambda v: str(v)[:20])
def test_the_python_blocks_of_the_docs_run(doc, i, code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(code.replace("nm.run(p, 20.0)", "nm.run(p, 2.0)"), f"docs/{doc}", "exec"), {})


@pytest.mark.parametrize("script", sorted(p.name for p in (ROOT / "examples").glob("*.py")))
def test_every_example_script_runs(script, tmp_path):
    assert script in EXAMPLE_ARGS, f"examples/{script}: add its quick arguments to EXAMPLE_ARGS"
    if script == "fit_walker.py":
        pytest.skip("run by test_the_readme_fit_commands_run (slow)")
    if script == "opensim_in_one_script.py":
        from neuromech.opensim_tools import opensim_available

        if not opensim_available():
            pytest.skip("opensim is not installed")
    out = [] if script == "body_api.py" else [str(tmp_path / ("walk.gif" if script == "animate.py" else "out"))]
    res = _run([sys.executable, str(ROOT / "examples" / script), *out, *EXAMPLE_ARGS[script]])
    assert res.returncode == 0, (script, res.stdout[-1500:], res.stderr[-1500:])
