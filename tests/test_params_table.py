"""The parameter table: 28 optimisation parameters, valid nominal set, generated docs in sync."""

from pathlib import Path

import numpy as np

from neuromech.params import ALL_PARAMS, OPTIMISED, markdown_table, nominal_params, optimised_bounds, validate


def test_table_marks_the_papers_28_parameters_and_nominal_is_within_bounds():
    assert len(OPTIMISED) == 28
    stiff = [n for n in OPTIMISED if n.endswith("_k")]
    assert len(stiff) == 10  # 6 clutch springs, 3 Hill tendons, hip ligament
    validate(nominal_params())
    lo, hi = optimised_bounds()
    assert np.all(lo < hi)
    for s in ALL_PARAMS:
        assert s.unit and s.description and s.source, s.name


def test_docs_parameter_table_is_generated_from_the_code():
    doc = Path(__file__).parent.parent / "docs" / "parameters.md"
    assert doc.read_text() == markdown_table(), "run: python -m neuromech.params > docs/parameters.md"


#: shipped walker parameters allowed within 3 % of a bound (in the search's unit coordinates),
#: each with its reason
AT_BOUND_WITH_REASON = {"APF_F_thr": "lower bound 0 is physical: G&H use no threshold"}


def test_shipped_walkers_sit_inside_their_bounds_except_where_a_reason_is_recorded():
    """The paper's rule: a bound the search reached is widened and the search rerun
    (docs/parameters.md names each widened bound)."""
    import json

    from neuromech.params import TUNED
    from optim.space import Scaling

    root = Path(__file__).parent.parent
    walkers = {"nominal": TUNED, "p01": json.loads((root / "results" / "p01" / "walker.json").read_text())}
    for who, values in walkers.items():
        u = Scaling().encode(np.array([values[n] for n in OPTIMISED]))
        near = {n for n, ui in zip(OPTIMISED, u) if min(ui, 1.0 - ui) < 0.03}
        assert near <= set(AT_BOUND_WITH_REASON), (who, sorted(near - set(AT_BOUND_WITH_REASON)))
