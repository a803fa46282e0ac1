"""Issue 7, property-based (Hypothesis): parameter vectors drawn inside the bounds always give
a status and a strict-JSON summary, never an exception, and every completed run holds only
finite, physical samples; malformed files and arguments always give a usage error naming the
argument (or the field) and leave no output.

A bounded number of examples runs by default; ``pytest -m slow`` runs a larger search."""

import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import neuromech.runner as sim
import neuromech.simulate as cli
from neuromech.metrics import summarize
from neuromech.outcome import STATUSES, SampleChecker
from neuromech.params import ALL_PARAMS, PARAM_NAMES, nominal_params
from neuromech.walker import SimConfig, load_walker

CFG = SimConfig()
LO = np.array([s.lower for s in ALL_PARAMS])
HI = np.array([s.upper for s in ALL_PARAMS])
LOG = (LO > 0) & (HI >= 10 * np.where(LO > 0, LO, 1.0))


def _from_unit(u: np.ndarray) -> np.ndarray:
    """A point inside the bounds from ``u`` in [0, 1]^n (log-uniform on wide positive ranges)."""
    safe = np.where(LO > 0, LO, 1.0)
    p = np.where(LOG, safe * (np.maximum(HI, safe) / safe) ** u, LO + u * (HI - LO))
    return np.clip(p, LO, HI)


unit = st.floats(0.0, 1.0, allow_nan=False)
# uniform draws, near-nominal draws and vectors with some parameters at a bound
in_bounds = st.one_of(
    st.lists(unit, min_size=len(LO), max_size=len(LO)).map(lambda u: _from_unit(np.array(u))),
    st.lists(st.floats(-0.2, 0.2), min_size=len(LO), max_size=len(LO)).map(
        lambda z: np.clip(nominal_params() + np.array(z) * (HI - LO) * ~LOG + nominal_params() * np.array(z) * LOG,
                          LO, HI)),
    st.dictionaries(st.sampled_from(range(len(LO))), st.booleans(), min_size=1, max_size=8).map(
        lambda d: _at_bounds(d)),
)


def _at_bounds(d: dict) -> np.ndarray:
    p = nominal_params()
    for i, upper in d.items():
        p[i] = HI[i] if upper else LO[i]
    return p


def strict_json(obj):
    def refuse(c):
        raise ValueError(c)

    return json.loads(json.dumps(obj, allow_nan=False), parse_constant=refuse)


def check_run(p: np.ndarray, duration: float) -> None:
    res = sim.simulate(p, duration, CFG)
    assert res.status in STATUSES and isinstance(res.cause, str) and res.cause
    assert 0.0 <= res.t_end <= duration + 1e-12 and res.t[-1] <= duration + 1e-12
    assert np.all(np.diff(res.t) > 0)
    s = strict_json(summarize(res))
    assert s["status"] == res.status
    checker = SampleChecker(res.p, CFG)
    if res.status == "completed":
        assert np.all(np.isfinite(res.X)) and np.all(np.isfinite(res.Y))
        assert checker.first(res.t, res.X, res.Y) is None
        assert abs(res.t_end - duration) <= CFG.dt
    elif res.status in ("fell", "blew_up"):
        assert checker.first(res.t[:-1], res.X[:-1], res.Y[:-1]) is None
        n = round((res.t[-1] - res.t[-2]) / CFG.dt)
        if n <= 1:  # the last two records are consecutive steps: the last sample fails on its own
            v = checker.first(res.t[-1:], res.X[-1:], res.Y[-1:], t_prev=res.t[-2], x_prev=res.X[-2])
            assert v is not None and v.status == res.status
        else:  # unrecorded steps between them (an accumulator's rate is per step): step them again
            from neuromech.runner import _refine

            t, x, _, v = _refine(load_walker(CFG), res.p, checker, res.X[-2], res.t[-2], n, CFG.dt)
            assert v is not None and v.status == res.status and t == pytest.approx(res.t[-1])
            np.testing.assert_allclose(x, res.X[-1], rtol=1e-9, atol=1e-9)


@pytest.fixture(scope="module", autouse=True)
def walker():
    return load_walker(CFG)


@settings(max_examples=15, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(in_bounds)
def test_in_bounds_vectors_always_give_a_status_and_a_summary(p):
    check_run(p, 0.4)


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(in_bounds)
def test_in_bounds_vectors_always_give_a_status_and_a_summary_many(p):
    check_run(p, 3.0)


# --- malformed files and arguments -----------------------------------------------------------

not_a_number = st.one_of(st.text(max_size=8), st.none(), st.booleans(), st.lists(st.floats(), max_size=3),
                         st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
                         st.sampled_from([math.nan, math.inf, -math.inf]))


def _usage_error(argv: list[str], out: Path, *words: str, capsys) -> None:
    rc = cli.main(argv + ["--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    for w in words:
        assert w in err[0], (w, err[0])
    assert not out.exists()


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(PARAM_NAMES), value=not_a_number)
def test_malformed_parameter_values_name_the_field_and_leave_no_output(name, value, capsys):
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "p.json"
        f.write_text(json.dumps({name: value}))
        _usage_error(["--params", str(f)], Path(d) / "out", "--params", name, capsys=capsys)


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.one_of(st.text(max_size=12).map(lambda t: t.encode("utf-8", "surrogatepass")), st.binary(max_size=12)))
def test_malformed_parameter_files_give_a_usage_error(data, capsys):
    try:
        v = json.loads(data.decode("utf-8"))
        if isinstance(v, dict) and not v:
            return  # "{}" is a valid file: no overrides
    except ValueError:
        pass
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "p.json"
        f.write_bytes(data)
        _usage_error(["--params", str(f)], Path(d) / "out", "--params", capsys=capsys)


def _allowed(flag: str, text: str) -> bool:
    try:
        v = float(text)
    except ValueError:
        return False
    if flag == "--duration":
        return math.isfinite(v) and 0 < v <= 3600
    if flag == "--dt":
        return math.isfinite(v) and 1e-5 <= v <= 5e-3
    return text.strip().lstrip("+").isdigit() and 1 <= int(text) <= 1000


@settings(max_examples=80, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(flag=st.sampled_from(["--duration", "--dt", "--record-every"]),
       text=st.one_of(st.text(max_size=10), st.floats().map(repr), st.integers(-10**12, 10**12).map(str)))
def test_malformed_numeric_arguments_name_the_argument(flag, text, capsys):
    if _allowed(flag, text):
        return
    with tempfile.TemporaryDirectory() as d:
        _usage_error([f"{flag}={text}"], Path(d) / "out", flag, capsys=capsys)
