"""Issue 7: a summary of any run the simulator accepts is written, strict JSON, with null
(never NaN) for what the run is too short or too broken to define."""

import json

import numpy as np
import pytest

import neuromech.metrics as metrics
import neuromech.runner as sim
import neuromech.simulate as cli
from neuromech import gait
from neuromech.metrics import summarize
from neuromech.params import nominal_params, with_values
from neuromech.runner import initial_state, simulate
from neuromech.walker import SimConfig, load_walker, state_layout
from neuromech.writers import write_outputs

CFG = SimConfig()
L = state_layout(CFG)


def strict(obj) -> dict:
    """The summary through a strict JSON round trip (NaN/Infinity refused)."""
    def refuse(c):
        raise ValueError(f"non-strict JSON constant {c}")

    return json.loads(json.dumps(obj, allow_nan=False), parse_constant=refuse)


def no_nan(o):
    if isinstance(o, dict):
        return all(no_nan(v) for v in o.values())
    if isinstance(o, list):
        return all(no_nan(v) for v in o)
    return not (isinstance(o, float) and not np.isfinite(o))


@pytest.fixture(scope="module", autouse=True)
def walker():
    return load_walker(CFG)


def test_summary_at_the_lowest_gravity_and_the_old_zero_division(tmp_path):
    res = simulate(with_values(nominal_params(), {"g": 1.0}), 0.5)
    s = strict(summarize(res))
    assert s["status"] == res.status and no_nan(s)
    with pytest.raises(ValueError, match="g = 0.0"):
        simulate(with_values(nominal_params(), {"g": 0.0}), 0.5)


def test_summary_of_a_run_shorter_than_one_record(tmp_path, capsys):
    out = tmp_path / "o"
    assert cli.main(["--duration", "0.001", "--out", str(out)]) == 0
    s = strict(json.loads((out / "summary.json").read_text()))
    assert s["status"] == "completed" and s["time_walked_s"] == 0.001
    assert s["cot_J_per_N_m"] == {"krishnaswamy2011": None, "umberger2003": None, "bhargava2004": None}
    assert s["R"] is None and s["energetics"] is None and "cot_J_per_N_m" in s["undefined"]
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert len(rows) == 3  # header, t = 0 and t = 0.001


def test_summary_of_an_infeasible_start():
    p = with_values(nominal_params(), {"HE_l_opt": 0.01, "HE_l_slack": 0.01, "r_HE_hip": 0.2, "ref_HE": 1.5})
    res = simulate(p, 1.0)
    assert res.status == "infeasible_start"
    s = strict(summarize(res))
    assert s["status"] == "infeasible_start" and s["distance_m"] is None and s["speed_m_s"] is None
    assert s["cause"] == res.cause and no_nan(s)


def test_summary_of_a_hand_made_start_with_nan(tmp_path):
    x0 = initial_state(nominal_params(), CFG)
    x0[L["act_r"].start] = np.nan
    res = simulate(nominal_params(), 1.0, x0=x0)
    assert res.status == "infeasible_start"
    s = strict(write_outputs(res, tmp_path / "o"))
    assert s["status"] == "infeasible_start"
    strict(json.loads((tmp_path / "o" / "summary.json").read_text()))


def test_summary_and_plot_of_a_blown_up_run(tmp_path, monkeypatch):
    real = dict(load_walker(CFG))
    col = L.element_names.index("E_met_kr_HE_r")

    def chunk(x, p):
        X, Y = (np.array(a) for a in real["chunk"](x, p))
        X[col, 30:] = 3e292  # issue 7: a run "walking" with a metabolic energy of 3e292 J
        Y[:, 30:] = np.nan
        return X, Y

    monkeypatch.setattr(sim, "load_walker", lambda cfg, backend="auto": {**real, "chunk": chunk})
    res = simulate(nominal_params(), 2.0)
    assert res.status == "blew_up" and "non-finite output" in res.cause  # ranks before the accumulator
    assert res.t_end == pytest.approx(31 * CFG.record_dt)  # chunk column 30 is sample 31
    s = strict(write_outputs(res, tmp_path / "o", plot=True))
    assert s["status"] == "blew_up" and no_nan(s)
    assert all(v is None or abs(v) < 1e6 for v in s["cot_J_per_N_m"].values())
    assert (tmp_path / "o" / "run.png").stat().st_size > 1000


def test_summary_of_a_timed_out_run():
    res = simulate(nominal_params(), 5.0, timeout=1e-9)
    assert res.status == "timed_out"
    s = strict(summarize(res))
    assert s["status"] == "timed_out" and no_nan(s)


def test_energetics_without_positive_metabolic_energy_is_null_not_an_exception(monkeypatch):
    """Issue 7: some in-bounds vectors raised 'metabolic_energy must be positive'."""
    res = simulate(nominal_params(), 0.6)
    t = res.t
    hs = np.array([t[-1] * f for f in (0.1, 0.35, 0.6, 0.85)])
    fake = gait.GaitEvents(heel_strike=hs, foot_flat=hs + 0.01, toe_off=hs + 0.1)
    monkeypatch.setattr(metrics, "gait_events", lambda r, *a, **k: {"r": fake, "l": fake})
    monkeypatch.setattr(metrics, "metabolic_energy", lambda *a, **k: 0.0)
    s = strict(summarize(res))
    assert s["strides_analysed"] > 0
    if s["energetics"] is not None:
        assert s["energetics"]["efficiency"] is None
    assert s["cot_J_per_N_m"]["umberger2003"] in (None, 0.0)
