"""Body parameters of the planar 7-segment model: names, units, meaning, nominal values.

The parameter vector ``p`` passed to every compiled body function is ordered as
:data:`BODY_PARAMS`.  Both legs share one set of segment parameters (the model is
left/right symmetric).  Nominal values are those of Geyer & Herr's 80 kg model
(H. Geyer, ``nms_model_MechInit.m``, 2006, the parameter script of the Simulink model behind
Geyer & Herr 2010; full references under "Sources" in ``docs/parameters.md``);
participant-specific values come from :mod:`eom.participant`.

Frames: world x forward (walking direction), y up.  Segment frames are described in
:mod:`eom.derive`.  Foot-frame coordinates are measured from the ankle joint, x along the
sole towards the toes, y perpendicular to the sole, up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ParamSpec:
    """One named model parameter."""

    name: str
    unit: str
    description: str
    nominal: float
    lower: float
    upper: float
    source: str
    optimised: bool = False  #: one of Endo & Herr's 28 optimisation parameters (Section II-E)


_GEYER = "Geyer 2006 nms_model_MechInit.m (the G&H 2010 model's segments)"

BODY_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("g", "m/s^2", "gravitational acceleration (acts along -y)", 9.81, 1.0, 30.0,
              _GEYER + "; bounds: below the Moon's 1.6 to above Jupiter's 24.8 (g = 0 has no weight, no gait)"),
    ParamSpec("m_hat", "kg", "mass of head-arms-trunk (HAT)", 53.5, 1.0, 300.0, _GEYER),
    ParamSpec("i_hat", "kg m^2", "HAT moment of inertia about its COM (z axis)", 3.0, 1e-4, 50.0, _GEYER),
    ParamSpec("c_hat", "m", "hip joint to HAT COM, along the trunk axis", 0.35, 0.0, 1.5, _GEYER),
    ParamSpec("l_hat", "m", "hip joint to shoulder (drawing only, no dynamic effect)", 0.80, 0.05, 2.0, _GEYER),
    ParamSpec("m_thigh", "kg", "mass of one thigh", 8.5, 0.1, 60.0, _GEYER),
    ParamSpec("i_thigh", "kg m^2", "thigh moment of inertia about its COM", 0.15, 1e-5, 5.0, _GEYER),
    ParamSpec("l_thigh", "m", "hip joint to knee joint", 0.50, 0.05, 1.2, _GEYER),
    ParamSpec("c_thigh", "m", "hip joint to thigh COM, along the thigh", 0.20, 0.0, 1.2, _GEYER + ": 0.30 from knee"),
    ParamSpec("m_shank", "kg", "mass of one shank", 3.5, 0.05, 30.0, _GEYER),
    ParamSpec("i_shank", "kg m^2", "shank moment of inertia about its COM", 0.05, 1e-5, 3.0, _GEYER),
    ParamSpec("l_shank", "m", "knee joint to ankle joint", 0.50, 0.05, 1.2, _GEYER),
    ParamSpec("c_shank", "m", "knee joint to shank COM, along the shank", 0.20, 0.0, 1.2, _GEYER + ": 0.30 from ankle"),
    ParamSpec("m_foot", "kg", "mass of one foot", 1.25, 0.01, 10.0, _GEYER),
    ParamSpec("i_foot", "kg m^2", "foot moment of inertia about its COM", 0.005, 1e-6, 0.5, _GEYER),
    ParamSpec("foot_com_x", "m", "foot COM, foot-frame x from the ankle", 0.02, -0.3, 0.4, _GEYER + ": 0.14 from ball"),
    ParamSpec("foot_com_y", "m", "foot COM, foot-frame y from the ankle", -0.04, -0.3, 0.3,
              "assumed: half the ankle height"),
    ParamSpec("heel_x", "m", "heel contact point, foot-frame x from the ankle (behind: < 0)", -0.04, -0.3, 0.1, _GEYER),
    ParamSpec("heel_y", "m", "heel contact point, foot-frame y from the ankle (below: < 0)", -0.08, -0.3, 0.1,
              "ankle height 0.039 H (Winter 2009 Fig. 4.1) for H = 1.8 m, rounded"),
    ParamSpec("ball_x", "m", "ball (metatarsal head) contact point, foot-frame x from the ankle", 0.16, -0.1, 0.5,
              _GEYER),
    ParamSpec("ball_y", "m", "ball contact point, foot-frame y from the ankle", -0.08, -0.3, 0.1,
              "as heel_y (flat sole)"),
)

BODY_PARAM_NAMES: tuple[str, ...] = tuple(s.name for s in BODY_PARAMS)
N_BODY_PARAMS = len(BODY_PARAMS)


class FieldTypeError(TypeError, ValueError):
    """A field of the wrong type (str, None, bool, complex, a container, ...); both a
    TypeError and a ValueError, so callers catching either see it."""


def _type_name(v: object) -> str:
    return type(v).__name__


def real_field(field: str, value: object) -> float:
    """``value`` as a float; FieldTypeError naming ``field`` unless it is a real number
    (Python or NumPy int/float; bool, str, None, complex and containers are refused).
    Non-finite values are returned (bounds checks name them)."""
    import numbers

    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise FieldTypeError(f"{field} must be a real number, got {value!r} ({_type_name(value)})")
    return float(value)


def real_vector(p: object, names: tuple[str, ...], what: str = "parameter vector") -> np.ndarray:
    """``p`` as a float vector of ``len(names)`` entries; FieldTypeError naming every entry of
    the wrong type (or the whole vector if it is not a sequence), ValueError for a wrong shape.
    NumPy arrays of a real dtype pass at once; other sequences are checked entry by entry."""
    n = len(names)
    if p is None or isinstance(p, (str, bytes, dict, set, frozenset)) or np.isscalar(p):
        raise FieldTypeError(f"{what} must be a sequence of {n} real numbers, got {_type_name(p)}")
    if isinstance(p, np.ndarray) and p.dtype.kind in "fiu":
        if p.shape != (n,):
            raise ValueError(f"{what} must have shape ({n},), got {p.shape}")
        return p.astype(float)
    if isinstance(p, np.ndarray) and p.ndim != 1:
        raise FieldTypeError(f"{what} must be {n} real numbers, got shape {p.shape} of {p.dtype}")
    try:
        items = list(p)
    except TypeError:
        raise FieldTypeError(f"{what} must be a sequence of {n} real numbers, got {_type_name(p)}") from None
    bad = []
    for name, v in zip(names, items):
        try:
            real_field(name, v)
        except FieldTypeError:
            bad.append(f"{name} = {v!r} ({_type_name(v)})")
    if bad:
        raise FieldTypeError(f"{what}: not real number(s): " + "; ".join(bad))
    if len(items) != n:
        a = np.asarray(p) if all(np.isscalar(v) for v in items) else None
        shape = a.shape if a is not None else (len(items), "...")
        raise ValueError(f"{what} must have shape ({n},), got {shape}")
    return np.array(items, dtype=float)


def nominal_body_params() -> np.ndarray:
    """The nominal parameter vector (80 kg, Geyer & Herr's segments), ordered as BODY_PARAMS."""
    return np.array([s.nominal for s in BODY_PARAMS], dtype=float)


def body_param_vector(values: dict[str, float]) -> np.ndarray:
    """Build a validated parameter vector from a complete ``{name: value}`` mapping.

    Raises ``ValueError`` naming the field for unknown or missing names, non-finite values
    and values outside ``[lower, upper]``.
    """
    from collections.abc import Mapping

    if not isinstance(values, Mapping):
        raise FieldTypeError(f"body parameters must be a mapping of names to numbers, got {_type_name(values)}")
    odd = [k for k in values if not isinstance(k, str)]
    if odd:
        raise FieldTypeError(f"body parameter names must be strings, got {odd!r}")
    unknown = sorted(set(values) - set(BODY_PARAM_NAMES))
    if unknown:
        raise ValueError(f"unknown body parameter(s) {unknown}; known: {list(BODY_PARAM_NAMES)}")
    missing = [n for n in BODY_PARAM_NAMES if n not in values]
    if missing:
        raise ValueError(f"missing body parameter(s) {missing}")
    out = np.empty(N_BODY_PARAMS)
    for i, spec in enumerate(BODY_PARAMS):
        v = real_field(f"body parameter {spec.name!r}", values[spec.name])
        if not np.isfinite(v) or not (spec.lower <= v <= spec.upper):
            raise ValueError(
                f"body parameter {spec.name!r} = {v!r} {spec.unit} is outside the allowed range "
                f"[{spec.lower}, {spec.upper}] {spec.unit}"
            )
        out[i] = v
    return out


def total_mass(P) -> float:
    """Whole-body mass (kg) from a ``{name: value}`` mapping (floats or CasADi symbols)."""
    return P["m_hat"] + 2 * (P["m_thigh"] + P["m_shank"] + P["m_foot"])


def standing_hip_height(P) -> float:
    """Hip-joint height (m) standing straight with the soles on the ground, from a mapping."""
    return P["l_thigh"] + P["l_shank"] - P["heel_y"]


def as_dict(p: np.ndarray) -> dict[str, float]:
    """``{name: value}`` view of a parameter vector."""
    p = np.asarray(p, dtype=float).ravel()
    if p.shape != (N_BODY_PARAMS,):
        raise ValueError(f"body parameter vector must have {N_BODY_PARAMS} entries, got {p.shape}")
    return dict(zip(BODY_PARAM_NAMES, p.tolist()))
