"""Parameter files: a JSON object ``{"name": value, ...}`` of parameter values, with the body
they were fitted for recorded under the metadata key ``"_participant"``::

    {
     "_participant": {"name": "WBDS01", "body_mass_kg": 74.3, "height_m": 1.725},
     "APF_f_max": 3582.3,
     ...
    }

Keys starting with ``_`` are metadata, not parameters; the only one defined is
:data:`BODY_KEY`.  A file without it is accepted (nothing is checked).  :func:`body_mismatch`
compares the recorded body with the one a run uses; :func:`with_body` adds the record to
values about to be written.  Pure Python: no simulation is imported here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

__all__ = ["BODY_KEY", "META_KEYS", "NOMINAL_BODY", "body_mismatch", "body_record", "describe_body",
           "split_meta", "with_body"]

#: the metadata key naming the body a parameter file was fitted for
BODY_KEY = "_participant"
#: every metadata key a parameter file may hold
META_KEYS = (BODY_KEY,)
#: the record of the nominal 80 kg body (``--participant nominal``)
NOMINAL_BODY = {"name": "nominal"}

_RECORD_FIELDS = ("name", "body_mass_kg", "height_m")


def body_record(participant: Any | None) -> dict[str, Any]:
    """``{"name", "body_mass_kg" (kg), "height_m" (m)}`` of an :class:`eom.participant.Participant`,
    or :data:`NOMINAL_BODY` for None (the nominal body)."""
    if participant is None:
        return dict(NOMINAL_BODY)
    return {"name": str(participant.name), "body_mass_kg": float(participant.body_mass_kg),
            "height_m": float(participant.height_m)}


def with_body(values: Mapping[str, float], participant: Any | None) -> dict[str, Any]:
    """``values`` with the :data:`BODY_KEY` record of ``participant`` first (any old record replaced)."""
    out: dict[str, Any] = {BODY_KEY: body_record(participant)}
    out.update((k, v) for k, v in values.items() if k not in META_KEYS)
    return out


def _check_record(rec: object) -> dict[str, Any]:
    if not isinstance(rec, dict) or not isinstance(rec.get("name"), str) or not rec["name"].strip():
        raise ValueError(f"{BODY_KEY} must be an object with a non-empty \"name\" "
                         f"(and optionally body_mass_kg, height_m), got {rec!r}")
    unknown = sorted(set(rec) - set(_RECORD_FIELDS))
    if unknown:
        raise ValueError(f"{BODY_KEY}: unknown field(s) {unknown}; allowed: {list(_RECORD_FIELDS)}")
    for k in ("body_mass_kg", "height_m"):
        v = rec.get(k)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)):
            raise ValueError(f"{BODY_KEY}.{k} must be a finite number, got {v!r}")
    return rec


def split_meta(data: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(parameter values, metadata)`` of a parameter file's JSON object.  Metadata keys (starting
    with ``_``) other than :data:`META_KEYS`, or a malformed body record, raise ValueError."""
    values = {k: v for k, v in data.items() if not k.startswith("_")}
    meta = {k: v for k, v in data.items() if k.startswith("_")}
    unknown = sorted(set(meta) - set(META_KEYS))
    if unknown:
        raise ValueError(f"unknown metadata key(s) {unknown}; allowed: {list(META_KEYS)}")
    if BODY_KEY in meta:
        _check_record(meta[BODY_KEY])
    return values, meta


def describe_body(rec: Mapping[str, Any]) -> str:
    """``"WBDS01 (74.3 kg, 1.725 m)"``, or ``"nominal"``."""
    if rec.get("body_mass_kg") is None or rec.get("height_m") is None:
        return str(rec["name"])
    return f"{rec['name']} ({rec['body_mass_kg']:g} kg, {rec['height_m']:g} m)"


def _same(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    if a["name"] != b["name"]:
        return False
    for k in ("body_mass_kg", "height_m"):
        x, y = a.get(k), b.get(k)
        if x is not None and y is not None and not math.isclose(x, y, rel_tol=1e-9):
            return False
    return True


def body_mismatch(meta: Mapping[str, Any], participant: Any | None, source: str = "the parameter file") -> str | None:
    """One line naming both bodies when ``meta`` records a body other than ``participant``
    (None: the nominal body); None when they agree or the file records no body."""
    rec = meta.get(BODY_KEY)
    if rec is None:
        return None
    run = body_record(participant)
    if _same(rec, run):
        return None
    return (f"warning: {source} was fitted for {describe_body(rec)}, "
            f"but this run uses the body of {describe_body(run)}")
