"""The parameter table: 28 optimisation parameters, valid nominal set, generated docs in sync."""

import re
from pathlib import Path

import numpy as np
import pytest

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
AT_BOUND_WITH_REASON = {"APF_F_thr": "lower bound 0 is physical: G&H use no threshold",
                        # session 8's nominal set (the human-energetics searches) switches the knee
                        # flexor and rectus clutches off: at 17 and 127 N/m they hold at most 0.7 N
                        # in a 20-s walk (the KE clutch ~1,100 N), so a lower bound changes nothing
                        "KF_k": "clutch off (at most 0.7 N in the shipped walk)",
                        "KHA_k": "clutch off (at most 0.6 N in the shipped walk)"}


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


#: what cites material that is not in the repository (the reference folder beside the project)
_OUTSIDE = re.compile(r"shared/(data|reference)|paper-numbers\.md|000_62e616d72b196ea7")
#: files that may name it: this test, and the test that compares the shipped data with the
#: original conversions when they happen to sit beside the repository (skipped otherwise)
_MAY_NAME_IT = {"tests/test_params_table.py", "tests/test_analysis.py"}


def test_no_file_in_the_repository_cites_files_outside_it():
    import subprocess

    root = Path(__file__).parent.parent
    ls = subprocess.run(["git", "ls-files"], cwd=root, capture_output=True, text=True)
    if ls.returncode != 0:
        pytest.skip("not a git checkout")
    files = ls.stdout.split()
    bad = []
    for name in files:
        path = root / name
        if name in _MAY_NAME_IT or not path.is_file() or path.stat().st_size > 2_000_000:
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue  # binary
        bad += [f"{name}:{i}" for i, line in enumerate(text.splitlines(), 1) if _OUTSIDE.search(line)]
    assert not bad, f"cite the published source or a file in the repository instead: {bad}"


def test_the_parameter_table_lists_its_sources_in_full():
    from neuromech.params import SOURCES

    doc = markdown_table()
    sources = doc.split("## Sources", 1)[1]
    for key, ref in SOURCES:
        assert f"**{key}**" in sources and re.search(r"\(\d{4}\)|\d{4}\b", ref), key
    # the abbreviations the source column uses are among them
    column = " ".join(s.source for s in ALL_PARAMS)
    for abbreviation in ("G&H 2010", "Geyer's 2006 model scripts", "Endo & Herr 2014", "Winter 1991",
                         "Riener & Edrich 1999", "SCONE's ControllerGH2010"):
        assert abbreviation in column and abbreviation in dict(SOURCES), abbreviation
