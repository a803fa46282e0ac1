"""The package's shape: imports between neuromech's modules run one way (function-level imports
count too), the top layer sits where it should, and the public API and entry points exist."""

from __future__ import annotations

import ast
import inspect
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "neuromech"

def _modules() -> dict[str, Path]:
    return {f"neuromech.{p.stem}": p for p in PACKAGE.glob("*.py") if p.stem != "__init__"}


def _imports(path: Path, modules: set[str]) -> set[str]:
    """neuromech modules ``path`` imports anywhere in its code (``from neuromech import mtu``
    counts as neuromech.mtu)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name in modules}
        elif isinstance(node, ast.ImportFrom) and node.module:
            if node.module in modules:
                out.add(node.module)
            elif node.module == "neuromech":
                out |= {f"neuromech.{a.name}" for a in node.names if f"neuromech.{a.name}" in modules}
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: _imports(p, set(mods)) - {m} for m, p in mods.items()}


def test_imports_inside_the_package_have_no_cycles():
    g = _graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(m, stack):
        state[m] = 1
        for d in sorted(g[m]):
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in sorted(g):
        if m not in state:
            visit(m, [m])
    assert cycles == [], " ; ".join(" -> ".join(c) for c in cycles)


def test_the_layers_point_down():
    g = _graph()
    # nothing imports the command line
    assert [m for m, deps in g.items() if "neuromech.simulate" in deps] == []
    # measures are pure: no files, plots, command line; signal processing needs nothing of the package
    for m in ("neuromech.metrics", "neuromech.measures", "neuromech.gait", "neuromech.runner"):
        assert not g[m] & {"neuromech.writers", "neuromech.plots", "neuromech.figures", "neuromech.simulate"}, m
    assert g["neuromech.gait"] == set()
    assert g["neuromech.measures"] == {"neuromech.gait", "neuromech.params"}
    # the physics does not know the layer above it
    top = {"neuromech.runner", "neuromech.metrics", "neuromech.writers", "neuromech.plots", "neuromech.simulate",
           "neuromech.inputs"}
    for m in ("neuromech.walker", "neuromech.muscle", "neuromech.contact", "neuromech.mtu", "neuromech.metabolics",
              "neuromech.params", "neuromech.fsm", "neuromech.clutch", "neuromech.reflex", "neuromech.delay"):
        assert not g[m] & top, m


def test_public_api_names_what_a_user_calls_first():
    import neuromech as nm
    from neuromech import inputs, metrics, plots, runner, writers

    assert nm.run is runner.simulate and nm.SimResult is runner.SimResult
    assert nm.load_participant is inputs.load_participant and nm.load_params is inputs.load_params
    assert nm.summarize is metrics.summarize and nm.write_outputs is writers.write_outputs
    assert nm.plot_run is plots.plot_run and nm.summary_text is writers.summary_text
    assert set(nm.__all__) <= set(dir(nm))
    with pytest.raises(AttributeError):
        nm.no_such_name  # noqa: B018


def test_every_python_m_entry_point_is_main_argv_returning_int(capsys):
    import importlib

    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    targets = set(scripts.values())
    for folder in ("eom", "neuromech", "optim", "studies"):
        for p in (ROOT / folder).glob("*.py"):
            if 'if __name__ == "__main__":' in p.read_text():
                targets.add(f"{folder}.{p.stem}:main")
    for t in sorted(targets):
        mod, fn = t.split(":")
        f = getattr(importlib.import_module(mod), fn)
        sig = inspect.signature(f)
        assert list(sig.parameters)[:1] == ["argv"], t
        assert sig.return_annotation in (int, "int"), t
        assert f(["--no-such-flag"]) == 2, t  # a usage error is a status, not SystemExit


def test_console_scripts_are_named_after_what_they_do():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["neuromech-simulate"] == "neuromech.simulate:main"
    assert all(name.startswith("neuromech-") for name in scripts)


@pytest.mark.parametrize("module", ["neuromech.simulate", "neuromech.animate", "neuromech.opensim_export",
                                    "optim.stiffness"])
def test_entry_points_read_participants_alike_and_return_2_on_a_bad_one(module, tmp_path, capsys):
    import importlib

    main = importlib.import_module(module).main
    assert main(["--participant", "WBDS99", "--out", str(tmp_path / "o.gif")]) == 2
    err = capsys.readouterr().err
    assert "WBDS99" in err and "Traceback" not in err
    assert main(["--no-such-flag"]) == 2
