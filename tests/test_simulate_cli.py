"""``python -m neuromech.simulate`` writes a named, unit-labelled time series and a JSON
summary; bad parameter files are rejected naming the parameter."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from neuromech.inputs import load_params
from neuromech.metrics import summarize
from neuromech.params import nominal_params
from neuromech.runner import simulate


def test_cli_writes_timeseries_and_summary(tmp_path):
    params = tmp_path / "p.json"
    params.write_text(json.dumps({"hat_Kp": 3.0}))
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "neuromech.simulate", "--participant", "1", "--params", str(params),
                          "--duration", "1.0", "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    for key in ("time_walked_s", "fell", "cause", "distance_m", "speed_m_s", "step_length_m", "stride_time_s",
                "cot_J_per_N_m", "R", "participant"):
        assert key in summary
    assert set(summary["cot_J_per_N_m"]) == {"krishnaswamy2011", "umberger2003", "bhargava2004"}
    assert summary["participant"]["body_mass_kg"] == 73.0
    with open(out / "timeseries.csv") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    for col in ("time [s]", "hip_r [rad]", "knee_l [rad]", "tau_ankle_r [N m]", "grf_heel_y_r [N]",
                "force_APF_r [N]", "act_HE_l [-]", "fsm_knee_r [-]", "clutch_mode_KE_r [-]", "E_kinetic [J]",
                "P_met_kr_APF_r [W]"):
        assert col in header
    data = np.array(rows[1:], dtype=float)
    t_end = summary["time_walked_s"]
    assert data[-1, 0] == pytest.approx(t_end, abs=0.006)
    assert np.all(np.diff(data[:, 0]) > 0)


def test_unknown_or_out_of_bounds_parameter_file_is_rejected(tmp_path):
    f = tmp_path / "p.json"
    f.write_text(json.dumps({"hat_kp": 1.0}))
    with pytest.raises(ValueError, match="hat_kp"):
        load_params(f)
    f.write_text(json.dumps({"KE_k": -5.0}))
    with pytest.raises(ValueError, match="KE_k"):
        load_params(f)


def test_summary_of_a_short_run_reports_outcome_and_distance():
    res = simulate(nominal_params(), 0.3)
    s = summarize(res)
    assert s["time_walked_s"] == pytest.approx(res.t_end)
    assert s["distance_m"] == pytest.approx(res.x("x")[-1] - res.x("x")[0])
    with pytest.raises(ValueError, match="duration"):
        simulate(nominal_params(), -1.0)


def test_plot_run_writes_a_png(tmp_path):
    from neuromech.plots import plot_run

    path = plot_run(simulate(nominal_params(), 0.5), tmp_path / "run.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path.stat().st_size > 10_000


def test_participant_nominal_runs_the_shipped_walker_on_the_80_kg_body(tmp_path):
    from neuromech.simulate import main

    out = tmp_path / "nominal"
    assert main(["--participant", "nominal", "--duration", "3", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "participant" not in summary and not summary["fell"]
    ref = summarize(simulate(nominal_params(), 3.0))
    assert summary["distance_m"] == pytest.approx(ref["distance_m"], rel=1e-9)
    # a participant's body walks a different distance with the same control parameters
    other = tmp_path / "p1"
    assert main(["--participant", "1", "--duration", "3", "--out", str(other)]) == 0
    assert json.loads((other / "summary.json").read_text())["distance_m"] != pytest.approx(ref["distance_m"])


def test_the_printed_summary_is_short_and_labelled_and_the_file_keeps_everything(tmp_path, capsys):
    from neuromech.simulate import main

    out = tmp_path / "out"
    assert main(["--participant", "WBDS01", "--duration", "6", "--summary-only", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    lines = printed.strip().splitlines()
    assert len(lines) <= 10 and "{" not in printed and "per_muscle" not in printed
    assert lines[0].startswith("WBDS01 (74.3 kg, 1.725 m): completed, 6.00 s walked")
    for label in ("speed", "stride time", "strides:", "of the right leg analysed", "of both legs", "net COT",
                  "Krishnaswamy 2011", "R (eq. 14)", "angles hip", "energy balance", "wrote summary.json"):
        assert label in printed, label
    summary = json.loads((out / "summary.json").read_text())
    per_muscle = summary["energetics"]["fibre_work"]["per_muscle_J"]
    assert set(per_muscle["APF_r"]) == {"FibPos_J", "FibNeg_J"}
    assert f"{summary['strides_analysed']} of the right leg analysed" in printed


def test_the_printed_summary_of_a_fall_says_when_and_why():
    from neuromech.writers import summary_text

    s = summarize(simulate(nominal_params(), 0.2))
    s.update(status="fell", cause="hip too low", time_walked_s=2.28, fell=True)
    text = summary_text(s)
    assert text.splitlines()[0].startswith("fell at t = 2.28 s (hip too low)")
    assert "not computed: R (" in text


def test_print_of_a_simresult_is_one_short_line():
    res = simulate(nominal_params(), 0.2)
    text = str(res)
    assert text == repr(res) and "\n" not in text and len(text) < 200
    assert text.startswith("SimResult(completed at t = 0.200 s;") and "dt = 0.0005 s" in text
