"""OpenSim without the clash: a user script that imports casadi can export a walk and have
OpenSim load it and run inverse dynamics (opensim runs in its own process)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_casadi_and_the_opensim_export_work_in_one_user_script(tmp_path):
    from neuromech.opensim_tools import opensim_available

    if not opensim_available():
        pytest.skip("opensim is not installed (pip install -e '.[validation]')")
    res = subprocess.run([sys.executable, str(ROOT / "examples" / "opensim_in_one_script.py"), str(tmp_path), "1.0"],
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "OpenSim model:" in res.stdout and "hip_r" in res.stdout
    assert (tmp_path / "walker_id.sto").is_file()
    text = (tmp_path / "walker_id.sto").read_text()
    assert "hip_r_moment" in text and "knee_l_moment" in text


def test_the_worker_refuses_an_unknown_command():
    from neuromech.opensim_tools import OpenSimError, _run, opensim_available

    if not opensim_available():
        pytest.skip("opensim is not installed")
    with pytest.raises(OpenSimError, match="unknown command"):
        _run("no-such-command")
