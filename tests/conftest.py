"""Fixtures shared by the whole test run: the shipped nominal walk, simulated once."""

import pytest


@pytest.fixture(scope="session")
def nominal_walk():
    """The nominal parameter set on the 80 kg nominal body, 20 s at the default step."""
    from neuromech.params import nominal_params
    from neuromech.runner import simulate

    return simulate(nominal_params(), 20.0)

