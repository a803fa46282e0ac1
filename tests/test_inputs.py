"""Issue 7: every bad argument or file is refused by name (exit status 2, one line, before any
simulation, no output); the API validators name the field for every wrong type; output
folders hold one complete run or nothing new."""

import json
import math

import numpy as np
import pytest

import neuromech.runner as runner
import neuromech.simulate as sim
import neuromech.writers as writers
from eom.params import BODY_PARAM_NAMES, FieldTypeError, body_param_vector, nominal_body_params
from eom.participant import Participant
from neuromech.outcome import check_config
from neuromech.params import PARAM_NAMES, nominal_params, validate, with_values
from neuromech.walker import SimConfig

WRONG_TYPES = ["abc", "3.0", None, [3.0], {"value": 3}, 1j, True, np.bool_(False)]


@pytest.fixture
def no_simulation(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("simulate was called for a usage error")

    monkeypatch.setattr(sim, "simulate", refuse)


def run_cli(argv, capsys):
    rc = sim.main(argv)
    err = capsys.readouterr().err
    return rc, err


def assert_usage_error(argv, capsys, *words, out=None):
    rc, err = run_cli(argv, capsys)
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for w in words:
        assert w in lines[0], (w, lines[0])
    if out is not None:
        assert not out.exists()
    return lines[0]


@pytest.mark.parametrize("value", ["nan", "0", "-1", "inf", "-inf", "1e9", "abc", "", "3601"])
def test_bad_duration_is_a_usage_error(value, tmp_path, capsys, no_simulation):
    out = tmp_path / "o"
    assert_usage_error(["--duration", value, "--out", str(out)], capsys, "--duration", "(0, 3600]", out=out)
    assert_usage_error([f"--duration={value}", "--out", str(out)], capsys, "--duration", "(0, 3600]", out=out)


@pytest.mark.parametrize("content,words", [
    ('{"hat_Kp": "abc"}', ("hat_Kp", "real number")),
    ('{"hat_Kp": "3.0"}', ("hat_Kp", "real number")),
    ('{"hat_Kp": true}', ("hat_Kp", "real number")),
    ('{"hat_Kp": null}', ("hat_Kp", "real number")),
    ('{"hat_Kp": {"value": 3}}', ("hat_Kp", "real number")),
    ('{"hat_Kp": [3.0]}', ("hat_Kp", "real number")),
    ('{"hat_Kp": NaN}', ("hat_Kp", "finite")),
    ('{"hat_Kp": -Infinity}', ("hat_Kp", "finite")),
    ('{"hat_Kp": 1e999}', ("hat_Kp",)),
    ('{"hat_Kp": 1, "hat_Kp": 2}', ("hat_Kp", "twice")),
    ('{"hat_kp": 1.0}', ("hat_kp", "unknown")),
    ('{"KE_k": -5.0}', ("KE_k", "allowed")),
    ('{"g": 0.0}', ("g", "allowed")),
    ('[3.0]', ("JSON object",)),
    ('3', ("JSON object",)),
    ('{"hat_Kp": 1', ("invalid JSON",)),
    ('', ("invalid JSON",)),
])
def test_bad_parameter_file_is_a_usage_error_naming_the_field(content, words, tmp_path, capsys, no_simulation):
    f = tmp_path / "p.json"
    f.write_text(content)
    out = tmp_path / "o"
    assert_usage_error(["--params", str(f), "--out", str(out)], capsys, "--params", *words, out=out)


def test_parameter_file_that_is_missing_a_folder_or_binary(tmp_path, capsys, no_simulation):
    out = tmp_path / "o"
    assert_usage_error(["--params", str(tmp_path / "none.json"), "--out", str(out)], capsys, "no such file", out=out)
    assert_usage_error(["--params", str(tmp_path), "--out", str(out)], capsys, "not a file", out=out)
    b = tmp_path / "b.json"
    b.write_bytes(b"\xff\xfe\x00{")
    assert_usage_error(["--params", str(b), "--out", str(out)], capsys, "--params", out=out)


@pytest.mark.parametrize("toml,words", [
    ('[participant]\nname = "x"\nbody_mass_kg = 70\nheight_m = 1.7\ntable = ["dempster"]\n', ("table",)),
    ('[participant]\nname = "x"\nbody_mass_kg = "70"\nheight_m = 1.7\n', ("body_mass_kg",)),
    ('[participant]\nname = "x"\nbody_mass_kg = true\nheight_m = 1.7\n', ("body_mass_kg",)),
    ('[participant]\nname = "x"\nbody_mass_kg = nan\nheight_m = 1.7\n', ("body_mass_kg",)),
    ('[participant]\nname = 3\nbody_mass_kg = 70\nheight_m = 1.7\n', ("name",)),
    ('[participant]\nname = "x"\nbody_mass_kg = 70\nheight_m = 1.7\nsex = ["male"]\n', ("sex",)),
    ('[participant]\nname = "x"\nbody_mass_kg = 70\nheight_m = 1.7\nwings = 2\n', ("wings",)),
    ('[participant]\nname = "x"\nheight_m = 1.7\n', ("body_mass_kg",)),
    ('participant = 3\n', ("[participant]",)),
    ('[participant\n', ("invalid TOML",)),
])
def test_bad_participant_file_is_a_usage_error_naming_the_field(toml, words, tmp_path, capsys, no_simulation):
    f = tmp_path / "me.toml"
    f.write_text(toml)
    out = tmp_path / "o"
    line = assert_usage_error(["--participant", str(f), "--out", str(out)], capsys, "--participant", *words, out=out)
    assert "me.toml" in line


@pytest.mark.parametrize("value,words", [("", ("--participant",)), ("0", ("positive",)), ("99", ("p99",)),
                                         ("nobody", ("nobody",))])
def test_bad_participant_argument_is_a_usage_error(value, words, tmp_path, capsys, no_simulation):
    out = tmp_path / "o"
    assert_usage_error(["--participant", value, "--out", str(out)], capsys, "--participant", *words, out=out)


def test_participant_naming_a_folder_is_a_usage_error(tmp_path, capsys, no_simulation):
    out = tmp_path / "o"
    assert_usage_error(["--participant", str(tmp_path), "--out", str(out)], capsys, "--participant", "not a file",
                       out=out)


def test_out_naming_a_file_or_below_a_file_is_refused_before_the_simulation(tmp_path, capsys, no_simulation):
    f = tmp_path / "afile"
    f.write_text("keep")
    assert_usage_error(["--duration", "0.01", "--out", str(f)], capsys, "--out", "not a folder")
    assert_usage_error(["--duration", "0.01", "--out", str(f / "sub")], capsys, "--out", "not a folder")
    assert_usage_error(["--out", ""], capsys, "--out")
    assert f.read_text() == "keep"


@pytest.mark.parametrize("argv,words", [
    (["--dt", "0.0007"], ("--dt", "multiple")),
    (["--dt", "abc"], ("--dt",)),
    (["--dt", "nan"], ("--dt",)),
    (["--dt", "1"], ("--dt", "0.005")),
    (["--record-every", "0"], ("--record-every", "[1, 1000]")),
    (["--record-every", "2.5"], ("--record-every",)),
    (["--record-every", "1e9"], ("--record-every",)),
    (["--bogus"], ("--bogus",)),
    (["--duration"], ("--duration",)),
])
def test_other_bad_arguments_are_usage_errors(argv, words, tmp_path, capsys, no_simulation):
    out = tmp_path / "o"
    assert_usage_error(argv + ["--out", str(out)], capsys, *words, out=out)


def test_missing_out_is_a_usage_error(capsys, no_simulation):
    assert_usage_error([], capsys, "--out")


def test_help_exits_zero(capsys):
    assert sim.main(["--help"]) == 0
    assert "--participant" in capsys.readouterr().out


def _cli_parser():
    import argparse

    ap = argparse.ArgumentParser(prog="prog")
    ap.add_argument("--participant", default="1")
    ap.add_argument("--params", default=None)
    ap.add_argument("--duration", type=float, default=1.0)
    return ap


def test_simulate_from_cli_simulates_the_participants_committed_walker_for_the_duration(monkeypatch):
    from neuromech.inputs import committed_walker, load_params, load_participant, simulate_from_cli

    calls = []
    monkeypatch.setattr(runner, "simulate", lambda p, duration: calls.append((p, duration)) or "run")
    args, res = simulate_from_cli(_cli_parser(), ["--participant", "WBDS04", "--duration", "0.5"])
    assert res == "run" and args.participant == "WBDS04" and len(calls) == 1
    np.testing.assert_array_equal(calls[0][0], load_params(committed_walker("WBDS04"), load_participant("WBDS04")))
    assert calls[0][1] == 0.5


def test_simulate_from_cli_returns_status_2_and_one_line_on_a_bad_input_without_simulating(tmp_path, capsys,
                                                                                            monkeypatch):
    from neuromech.inputs import simulate_from_cli

    def refuse(*a, **k):
        raise AssertionError("simulate was called for a usage error")

    def check(args):
        raise ValueError("--x: not allowed")

    monkeypatch.setattr(runner, "simulate", refuse)
    bad = tmp_path / "p.json"
    bad.write_text('{"no_such_name": 1}')
    for argv, c, word in ((["--params", str(bad)], None, "no_such_name"),
                          (["--participant", "WBDS99"], None, "WBDS99"), ([], check, "--x: not allowed"),
                          (["--duration", "-1"], None, "--duration -1"), (["--duration", "nan"], None, "--duration")):
        assert simulate_from_cli(_cli_parser(), argv, c) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("prog: error: ") and word in lines[0], lines
    assert simulate_from_cli(_cli_parser(), ["--no-such-flag"]) == 2
    assert simulate_from_cli(_cli_parser(), ["--help"]) == 0


# --- outputs ---------------------------------------------------------------------------------

def _files(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_a_failed_run_leaves_the_previous_complete_run_and_no_temporary_files(tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    assert sim.main(["--duration", "0.02", "--out", str(out)]) == 0
    first = _files(out)
    assert set(first) == {"timeseries.csv", "summary.json"}
    assert json.loads(first["summary.json"])["time_walked_s"] == 0.02

    def broken(res):
        raise RuntimeError("summary failed")

    monkeypatch.setattr(writers, "summarize", broken)
    with pytest.raises(RuntimeError):
        sim.main(["--duration", "0.03", "--out", str(out)])
    assert _files(out) == first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    monkeypatch.undo()
    assert sim.main(["--duration", "0.03", "--out", str(out), "--plot"]) == 0
    second = _files(out)
    assert set(second) == {"timeseries.csv", "summary.json", "run.png"}
    assert json.loads(second["summary.json"])["time_walked_s"] == 0.03
    assert sim.main(["--duration", "0.02", "--out", str(out)]) == 0
    assert set(_files(out)) == {"timeseries.csv", "summary.json"}  # no stale run.png
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_outputs_into_the_current_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = runner.simulate(nominal_params(), 0.02)
    writers.write_outputs(res, ".")
    writers.write_outputs(res, ".")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json", "timeseries.csv"]


def test_the_command_exits_with_status_2_on_a_usage_error(tmp_path):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "neuromech.simulate", "--duration", "nan", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--duration" in r.stderr
    assert not (tmp_path / "o").exists()


def test_outputs_in_a_folder_with_other_files_replace_only_the_run(tmp_path):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine")
    (folder / "run.png").write_bytes(b"old")
    res = runner.simulate(nominal_params(), 0.02)
    writers.write_outputs(res, folder)
    assert (folder / "notes.txt").read_text() == "mine"
    assert set(p.name for p in folder.iterdir()) == {"notes.txt", "timeseries.csv", "summary.json"}
    with pytest.raises(ValueError, match="not a folder"):
        writers.write_outputs(res, folder / "notes.txt")


# --- API validators ----------------------------------------------------------------------------

@pytest.mark.parametrize("bad", WRONG_TYPES + [math.nan])
def test_validate_names_the_field_for_every_wrong_type(bad):
    p = list(nominal_params())
    p[PARAM_NAMES.index("hat_Kd")] = bad
    with pytest.raises(ValueError, match="hat_Kd"):
        validate(p)
    with pytest.raises(ValueError, match="hat_Kd"):
        validate(np.array(p, dtype=object))


@pytest.mark.parametrize("bad", [None, "abc", {"hat_Kp": 1.0}, 3.0, [1.0, 2.0], np.zeros((2, 3)), [[1.0]] * 5])
def test_validate_refuses_what_is_not_a_vector(bad):
    with pytest.raises(ValueError, match="parameter vector"):
        validate(bad)


def test_validate_accepts_numeric_arrays_and_lists():
    p = nominal_params()
    assert np.array_equal(validate(list(p)), p)
    # float32 rounds a value at its bound (prestim = STIM_MIN) outside it: take one inside
    q = with_values(p, {"prestim": 0.02})
    assert validate(q.astype(np.float32)).dtype == float


@pytest.mark.parametrize("bad", WRONG_TYPES + [math.nan, math.inf])
def test_with_values_names_the_field_for_every_wrong_type(bad):
    with pytest.raises(ValueError, match="hat_Kp"):
        with_values(nominal_params(), {"hat_Kp": bad})


def test_with_values_type_errors_are_also_type_errors():
    with pytest.raises(TypeError, match="hat_Kp"):
        with_values(nominal_params(), {"hat_Kp": "abc"})
    with pytest.raises(FieldTypeError):
        with_values(nominal_params(), [("hat_Kp", 1.0)])
    with pytest.raises(ValueError, match="names must be strings"):
        with_values(nominal_params(), {3: 1.0})
    assert with_values(nominal_params(), {"hat_Kp": np.float32(2.0), "hat_Kd": 1})[PARAM_NAMES.index("hat_Kd")] == 1.0


@pytest.mark.parametrize("bad", WRONG_TYPES + [math.nan])
def test_body_param_vector_names_the_field_for_every_wrong_type(bad):
    values = dict(zip(BODY_PARAM_NAMES, nominal_body_params()))
    values["m_thigh"] = bad
    with pytest.raises(ValueError, match="m_thigh"):
        body_param_vector(values)
    with pytest.raises(ValueError, match="mapping"):
        body_param_vector(list(values.items()))


def test_gravity_bound_refuses_zero():
    values = dict(zip(BODY_PARAM_NAMES, nominal_body_params()))
    values["g"] = 0.0
    with pytest.raises(ValueError, match="'g'"):
        body_param_vector(values)
    with pytest.raises(ValueError, match="g = 0.0"):
        validate(with_values(nominal_params(), {"g": 0.0}))


@pytest.mark.parametrize("field", ["body_mass_kg", "height_m", "leg_length_m"])
@pytest.mark.parametrize("bad", ["abc", "70", [70.0], {"v": 70}, 70j, True, math.nan])
def test_participant_names_the_field_for_every_wrong_type(field, bad):
    kw = {"name": "x", "body_mass_kg": 70.0, "height_m": 1.7, field: bad}
    with pytest.raises(ValueError, match=field):
        Participant(**kw)


@pytest.mark.parametrize("field,bad", [("name", 3), ("name", None), ("name", ["x"]), ("sex", ["male"]),
                                       ("sex", 1), ("table", ["dempster"]), ("table", {"a": 1}), ("table", None)])
def test_participant_names_the_text_field_for_every_wrong_type(field, bad):
    kw = {"name": "x", "body_mass_kg": 70.0, "height_m": 1.7, field: bad}
    with pytest.raises(ValueError, match=field):
        Participant(**kw)


@pytest.mark.parametrize("field,bad", [("dt", "abc"), ("dt", None), ("dt", 1j), ("dt", True), ("dt", math.nan),
                                       ("dt", [5e-4]), ("substeps", 2.5), ("substeps", "10"), ("substeps", True),
                                       ("substeps", None), ("n_record", 0), ("delay_hip", math.nan)])
def test_sim_config_fields_are_checked_by_name(field, bad):
    cfg = SimConfig()
    object.__setattr__(cfg, field, bad)  # SimConfig's own constructor fails earlier on some of these
    with pytest.raises(ValueError, match=field):
        check_config(cfg)
    with pytest.raises(ValueError, match=field):
        runner.simulate(nominal_params(), 0.01, cfg)


def test_config_field_checks_work_on_any_object_with_the_fields():
    from types import SimpleNamespace

    from neuromech.checks import check_config_fields

    good = dict(dt=5e-4, substeps=10, n_record=100, delay_ankle=0.02, delay_hip=0.005)
    check_config_fields(SimpleNamespace(**good))
    check_config_fields(SimConfig())
    for field, bad in (("dt", "abc"), ("substeps", 1.5), ("delay_ankle", None)):
        with pytest.raises(ValueError, match=field):
            check_config_fields(SimpleNamespace(**{**good, field: bad}))


def test_sim_parser_gives_the_options_simulate_from_cli_reads_with_their_defaults():
    from neuromech.inputs import sim_parser

    args = sim_parser("prog", None, duration=5.0).parse_args([])
    assert (args.participant, args.params, args.duration) == ("1", None, 5.0)
    args = sim_parser("prog", None).parse_args(["--participant", "WBDS04", "--duration", "2.5"])
    assert (args.participant, args.duration) == ("WBDS04", 2.5)
