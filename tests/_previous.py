"""The nominal set shipped until session 7 (``results/previous/nominal.json``), for the tests that
need its behaviour: a walker that climbs a 3-cm step in its second stride, a parameter draw that
blows up between records, the study fixtures' hand-built walker, a start whose short walks cost
less than the walk cap."""

from __future__ import annotations

from pathlib import Path

PREVIOUS_NOMINAL = Path(__file__).resolve().parents[1] / "results" / "previous" / "nominal.json"


def previous_values() -> dict[str, float]:
    """Its ``{name: value}`` without the file's metadata (``_participant``)."""
    from neuromech.inputs import read_param_json
    from neuromech.paramfile import split_meta

    return split_meta(read_param_json(PREVIOUS_NOMINAL))[0]
