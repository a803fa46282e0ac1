"""Golden trajectory: the shipped nominal walker (2 s, state and outputs every 0.1 s) matches the
committed run in ``tests/data/golden_nominal.npz`` to 1e-12 of each column's scale, so changes
to the step's code are shown to leave its numerics alone.  Regenerate with
``.venv/bin/python tests/_golden.py`` only for an intended change of the numbers (and say so)."""

import numpy as np
import pytest
from _golden import DATA, trajectory

RTOL = 1e-12


@pytest.fixture(scope="module")
def golden():
    with np.load(DATA) as g:
        return {k: g[k] for k in g.files}


def _close(a, b, what):
    scale = np.maximum(np.max(np.abs(b), axis=0), 1e-300)  # per column: a value crossing zero is not relative
    err = np.max(np.abs(a - b), axis=0) / scale
    worst = int(np.argmax(err))
    assert err[worst] <= RTOL, f"{what}: column {worst} differs by {err[worst]:.3g} of its scale"


def test_start_state_is_the_golden_one(golden):
    from neuromech.params import nominal_params
    from neuromech.runner import initial_state
    from neuromech.walker import SimConfig

    _close(initial_state(nominal_params(), SimConfig())[None, :], golden["x0"][None, :], "initial state")


def test_nominal_walker_follows_the_golden_trajectory(golden):
    run = trajectory(golden["x0"])
    np.testing.assert_array_equal(run["t"], golden["t"])
    _close(run["X"], golden["X"], "state")
    _close(run["Y"], golden["Y"], "outputs")


def test_golden_columns_are_todays_state_and_outputs(golden):
    """The file names its columns: a changed layout fails here by name, not as a shape mismatch."""
    from _golden import names

    now = names()
    assert list(golden["x_names"]) == list(now["x_names"])
    assert list(golden["y_names"]) == list(now["y_names"])
