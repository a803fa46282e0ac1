"""Parameter files record the body they were fitted for; a shipped participant's committed walker
is its default; a file fitted for another body warns, naming both."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_every_committed_walker_records_the_body_it_was_fitted_for():
    from neuromech.inputs import committed_walker, load_participant
    from neuromech.paramfile import BODY_KEY, body_record

    for name in ("p01", "WBDS01", "WBDS04", "WBDS22"):
        path = committed_walker(name)
        assert path is not None and path.is_file(), name
        assert json.loads(path.read_text())[BODY_KEY] == body_record(load_participant(name))


def test_a_shipped_participant_defaults_to_its_own_committed_walker():
    from neuromech.inputs import committed_walker, params_file

    assert committed_walker(1) == ROOT / "results" / "p01" / "walker.json"
    assert committed_walker("1") == committed_walker("p01")
    assert committed_walker("WBDS01") == ROOT / "results" / "WBDS01" / "optimum.json"
    assert committed_walker("nominal") is None
    assert committed_walker(ROOT / "eom" / "participants" / "WBDS01.toml") is None
    assert params_file("WBDS01", None) == committed_walker("WBDS01")
    assert params_file("WBDS01", "mine.json") == Path("mine.json")


def test_a_file_fitted_for_another_body_warns_naming_both(capsys):
    from neuromech.inputs import load_params, load_participant

    load_params(ROOT / "results" / "WBDS01" / "optimum.json", load_participant(1))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "WBDS01" in err[0] and "Dorschky2019_P01" in err[0] and err[0].startswith("warning:")


def test_a_file_on_its_own_body_or_without_a_record_does_not_warn(capsys, tmp_path):
    from neuromech.inputs import load_params, load_participant

    p = load_params(ROOT / "results" / "WBDS01" / "optimum.json", load_participant("WBDS01"))
    plain = json.loads((ROOT / "results" / "WBDS01" / "optimum.json").read_text())
    del plain["_participant"]
    (tmp_path / "plain.json").write_text(json.dumps(plain))
    q = load_params(tmp_path / "plain.json", load_participant(1))
    assert capsys.readouterr().err == ""
    assert p.shape == q.shape


def test_the_recorded_body_is_not_a_parameter_of_the_loaded_vector():
    from neuromech.inputs import load_params, load_participant
    from neuromech.params import PARAM_INDEX

    path = ROOT / "results" / "WBDS01" / "optimum.json"
    values = json.loads(path.read_text())
    p = load_params(path, load_participant("WBDS01"))
    for k, v in values.items():
        if not k.startswith("_"):
            assert p[PARAM_INDEX[k]] == v


@pytest.mark.parametrize("bad", [{"_comment": "x"}, {"_participant": "WBDS01"}, {"_participant": {"mass": 1}}])
def test_unknown_or_malformed_metadata_is_refused_by_name(tmp_path, bad):
    from neuromech.inputs import load_params

    f = tmp_path / "bad.json"
    f.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="_"):
        load_params(f)


def test_optim_reads_a_file_with_a_recorded_body():
    from optim.problem import read_param_file

    values = read_param_file(ROOT / "results" / "WBDS01" / "optimum.json")
    assert "_participant" not in values and all(isinstance(v, float) for v in values.values())


def test_with_body_puts_the_record_first_and_replaces_an_old_one():
    from neuromech.inputs import load_participant
    from neuromech.paramfile import BODY_KEY, NOMINAL_BODY, with_body

    out = with_body({BODY_KEY: {"name": "old"}, "APF_k": 1.0}, load_participant("WBDS04"))
    assert list(out) == [BODY_KEY, "APF_k"] and out[BODY_KEY]["name"] == "WBDS04"
    assert with_body({"APF_k": 1.0}, None)[BODY_KEY] == NOMINAL_BODY


def test_the_simulate_command_warns_before_it_simulates(tmp_path, capsys):
    from neuromech.simulate import main

    rc = main(["--participant", "1", "--params", str(ROOT / "results" / "WBDS01" / "optimum.json"),
               "--duration", "0.05", "--out", str(tmp_path / "run")])
    assert rc == 0
    err = capsys.readouterr().err
    assert "WBDS01" in err and "Dorschky2019_P01" in err


def test_timeseries_columns_are_unique(tmp_path):
    import csv

    from neuromech.inputs import load_params
    from neuromech.runner import simulate
    from neuromech.writers import write_timeseries

    res = simulate(load_params(None), 0.05)
    with write_timeseries(res, tmp_path / "t.csv").open() as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert len(set(header)) == len(header)
    assert header[0] == "time [s]" and "state_time [s]" in header
    k = header.index("state_time [s]")
    assert np.allclose([float(r[k]) for r in rows[1:]], [float(r[0]) for r in rows[1:]], atol=1e-6)
