"""The fuzz benchmark's own pieces: deterministic vectors inside the bounds, and an independent
misclassification check that agrees with correct results and flags wrong ones."""

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from neuromech.params import ALL_PARAMS, nominal_params
from neuromech.runner import Status, simulate

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import fuzz_simulate as fuzz  # noqa: E402  (the benchmark script; its worker process imports it by name)


def test_vectors_are_deterministic_and_inside_the_bounds():
    a, b = fuzz.draw_vectors(300, 7), fuzz.draw_vectors(300, 7)
    assert [k for k, _ in a] == [k for k, _ in b]
    assert all(np.array_equal(p, q) for (_, p), (_, q) in zip(a, b))
    lo = np.array([s.lower for s in ALL_PARAMS])
    hi = np.array([s.upper for s in ALL_PARAMS])
    assert all(np.all((p >= lo) & (p <= hi)) for _, p in a)
    assert a[0][0] == f"{ALL_PARAMS[0].name}@lower" and {k for k, _ in a[2 * len(ALL_PARAMS):]} == {
        "uniform", "near-nominal"}


def test_the_independent_check_flags_misclassified_runs():
    res = simulate(nominal_params(), 0.2)
    assert res.status == "completed" and fuzz.misclassification(res, 0.2) is None
    X = res.X.copy()
    X[20, res.x_names.index("act_HE_l")] = 1.7  # a hidden muscle state in a "completed" run
    bad = dataclasses.replace(res, X=X)
    assert "activation" in fuzz.misclassification(bad, 0.2)
    short = dataclasses.replace(res, t=res.t[:10], X=res.X[:10], Y=res.Y[:10], t_end=res.t[9])
    assert "short of the duration" in fuzz.misclassification(short, 0.2)
    fell = dataclasses.replace(res, status=Status.FELL, t_end=res.t[-1])
    assert "no fall" in fuzz.misclassification(fell, 0.2)
    blew = dataclasses.replace(res, status=Status.BLEW_UP, t_end=res.t[-1])
    assert "passes every check" in fuzz.misclassification(blew, 0.2)
    assert "beyond the duration" in fuzz.misclassification(res, 0.1)


@pytest.mark.slow
def test_a_small_fuzz_run_reports_no_failures(capsys):
    assert fuzz.main(["--n", "30", "--duration", "1"]) == 0
    out = capsys.readouterr().out
    assert "exceptions: 0" in out and "hangs: 0" in out and "misclassified: 0" in out
