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


def _agreement_module():
    import importlib.util

    path = ROOT / "benchmarks" / "opensim_id_agreement.py"
    spec = importlib.util.spec_from_file_location("opensim_id_agreement", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_documented_inverse_dynamics_agreement_is_what_the_benchmark_measures(tmp_path):
    """README and docs/model.md state OpenSim's ID of the README's export (WBDS01, 5 s) against
    the recorded torques: medians below 1 N m, peaks at contact onsets; the numbers they quote
    are the benchmark's (re-measure and update both when the walker changes)."""
    from neuromech.opensim_tools import opensim_available, read_sto

    if not opensim_available():
        pytest.skip("opensim is not installed (pip install -e '.[validation]')")
    import neuromech as nm

    bench = _agreement_module()
    res = nm.run(nm.load_params(nm.committed_walker("WBDS01"), nm.load_participant("WBDS01")), 5.0)
    readme = (ROOT / "README.md").read_text()
    model = (ROOT / "docs" / "model.md").read_text()
    for fine, label in ((False, "5-ms rows"), (True, "every step")):
        rows, info = bench.agreement(res, tmp_path / label.replace(" ", "_"), fine)
        for r in rows:
            assert r["median"] < 1.0, (label, r)
            kind, ms = r["onset"].split()[0], float(r["onset"].split()[-2])    # "foot flat r +4.8 ms"
            # each joint's largest difference follows a contact onset within the benchmark's window,
            # or is small beside the torques the walker produces
            assert (kind in ("heel", "foot") and 0 < ms <= 1e3 * bench.IMPACT_WINDOW) or \
                r["max"] < 0.35 * r["peak_tau"], (label, r)
            assert f"| {r['joint']} |" in model and f"{r['max']:.0f} ({r['onset']})" in model, (label, r)
        hip = max((r for r in rows if r["joint"].startswith("hip")), key=lambda r: r["max"])
        assert f"{hip['max']:.0f} N m" in readme, (label, hip)
        assert info["big_near"] > 0.5 * info["big"]
        assert f"{info['big_near']} of {info['big']}" in model
    sto = read_sto(tmp_path / "5-ms_rows" / "walker_id.sto")
    assert sto["time"].size == info["rows"] // 10 + 1 and "hip_r_moment" in sto
