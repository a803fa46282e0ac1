"""Participant-specific body parameters from body mass, height and (optionally) leg length.

:class:`Participant` holds the measured quantities; :func:`load_participant` reads one from a
TOML file with a ``[participant]`` table; :func:`body_params` turns it into the parameter
vector of :mod:`eom.params` (ordered as :data:`eom.params.BODY_PARAM_NAMES`, bounds checked by
:func:`eom.params.body_param_vector`).  Shipped files: :func:`participant_file`.

How the parameters are built (H = body height, M = body mass, both legs identical):

* **Segment lengths** (literature, Winter 2009 Fig. 4.1): thigh 0.245 H, shank 0.246 H,
  ankle height 0.039 H (sum 0.530 H = greater-trochanter height), foot length 0.152 H (heel to
  toe tip), HAT length hip->shoulder 0.818 H - 0.530 H = 0.288 H.  If ``leg_length_m`` is
  given, thigh, shank and ankle height are scaled by one factor so that their sum equals it.
* **Masses** (literature): the chosen table's mass fractions for thigh, shank and foot.  HAT =
  Dempster's "HAT" row (0.678 M, the fractions sum to 1) or, for de Leva, M - 2 (thigh + shank
  + foot), so the total is always M.
* **COM and inertia** (literature): thigh/shank COM at the table's fraction of the length from
  the proximal joint; I = m (r L)^2 with the sagittal-plane radius of gyration about the COM
  (Dempster: ``radius_of_gyration_about_com``; de Leva: the *transverse*-axis column, see
  ``eom/data/anthropometry/README.md``).  Dempster's HAT (greater trochanter -> glenohumeral
  joint): COM 0.626 and radius 0.496 of the HAT length.
* **Assumptions** (no direct source, stated in :data:`CONSTANTS`): the hip joint is taken at
  the greater trochanter (Dempster's thigh end point); de Leva has no HAT row, so de Leva
  models use Dempster's HAT COM and radius fractions with the de Leva HAT mass; the ankle
  joint lies 0.22 foot lengths in front of the heel and the ball (metatarsal heads) 0.73 foot
  lengths from the heel; heel and ball contact points are at the sole, one ankle height below
  the ankle (flat sole); the foot COM lies half an ankle height below the ankle (Dempster:
  midpoint of the ankle->ball line, his foot segment LMAL->MT2; de Leva: the table's fraction
  along the heel->toe-tip line); de Leva fractions, defined on de Leva's own segment lengths,
  are applied to Winter's length fractions.
"""

from __future__ import annotations

import csv
import io
import math
import numbers
import tomllib
from dataclasses import dataclass, fields
from functools import cache
from importlib.resources import files
from pathlib import Path

import numpy as np

from eom.params import FieldTypeError, body_param_vector


@dataclass(frozen=True)
class Constant:
    """One chosen constant: value, unit (``"H"`` = fraction of body height, etc.), source."""

    value: float
    unit: str
    source: str


_WINTER = "Winter 2009, Biomechanics and Motor Control of Human Movement, 4th ed., Fig. 4.1"

#: Every constant chosen here (table values are read from ``eom/data/anthropometry``).
CONSTANTS: dict[str, Constant] = {
    "thigh_length": Constant(0.245, "H", _WINTER + " (hip -> knee)"),
    "shank_length": Constant(0.246, "H", _WINTER + " (knee -> ankle)"),
    "ankle_height": Constant(0.039, "H", _WINTER + " (ankle above the sole)"),
    "foot_length": Constant(0.152, "H", _WINTER + " (heel -> toe tip)"),
    "trochanter_height": Constant(0.530, "H", _WINTER + " (= thigh + shank + ankle height)"),
    "hat_length": Constant(0.288, "H", _WINTER + ": shoulder 0.818 H - trochanter 0.530 H"),
    "heel_to_ankle": Constant(
        0.22, "foot length",
        "assumed; matches van den Bogert's Gait2D example (csu-hmc/gait2d data/example_constants.yml:"
        " heel 0.06 m behind the ankle for Winter's 1.8 m body, 0.06 / (0.152 * 1.8) = 0.22)"),
    "heel_to_ball": Constant(
        0.73, "foot length",
        "assumed, inside the 70-79 % range of the first-MTP-joint location (heel -> MTP1 / foot length)"
        " in 453 women's 3D foot scans (study 'Flexion location of the first metatarsophalangeal joint"
        " and the location of forefoot bend in general-purpose women's footwear'); lower end chosen"
        " because the lateral metatarsal heads lie further back"),
    "foot_com_depth": Constant(
        0.5, "ankle height",
        "assumed: foot COM half an ankle height below the ankle (= midpoint of Dempster's"
        " ankle -> ball line; Gait2D example uses the same rule)"),
    "hat_com": Constant(0.626, "HAT length", "Dempster via Winter 2009 Table 4.1, HAT GTR-SJC, from GTR"),
    "hat_gyration": Constant(
        0.496, "HAT length",
        "Dempster via Winter 2009 Table 4.1, HAT about COM; also used (assumed) for de Leva tables"),
    "g": Constant(9.81, "m/s^2", "standard gravity, rounded (as eom.params nominal)"),
}

#: Allowed ranges of the measured quantities (field -> (lower, upper, unit)).
LIMITS: dict[str, tuple[float, float, str]] = {
    "body_mass_kg": (20.0, 250.0, "kg"),
    "height_m": (1.0, 2.5, "m"),
    "leg_length_m": (0.4, 1.4, "m"),
    "leg_length_fraction": (0.40, 0.60, "of height_m"),
}

SEXES: tuple[str, ...] = ("male", "female")


@dataclass(frozen=True)
class TableSpec:
    """Where a body-segment table's values are: file, row per model segment, columns."""

    file: str
    rows: dict[str, str]
    com_column: str
    radius_column: str
    source: str


_DELEVA_ROWS = {"thigh": "Thigh", "shank": "Shank", "foot": "Foot"}
_DELEVA_COLS = ("com_from_origin_fraction_of_length", "radius_of_gyration_transverse_axis_fraction_of_length")
TABLES: dict[str, TableSpec] = {
    "dempster": TableSpec(
        "dempster_via_winter2009_segments.csv", {"thigh": "Thigh", "shank": "Leg", "foot": "Foot", "hat": "HAT"},
        "com_from_proximal_fraction_of_length", "radius_of_gyration_about_com_fraction_of_length",
        "Dempster 1955 via Winter 2009 Table 4.1 (BMClab/BMC, CC BY 4.0)"),
    "deleva_male": TableSpec("deleva1996_male_segments.csv", _DELEVA_ROWS, *_DELEVA_COLS,
                             "de Leva 1996 J Biomech 29:1223, Table 4, male (BMClab/BMC, CC BY 4.0)"),
    "deleva_female": TableSpec("deleva1996_female_segments.csv", _DELEVA_ROWS, *_DELEVA_COLS,
                               "de Leva 1996 J Biomech 29:1223, Table 4, female (BMClab/BMC, CC BY 4.0)"),
}


def _number(field: str, value: object) -> float:
    """``value`` as a float inside ``LIMITS[field]``, else ValueError naming the field."""
    lo, hi, unit = LIMITS[field]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise FieldTypeError(f"{field} must be a number in [{lo}, {hi}] {unit}, got {value!r} "
                             f"({type(value).__name__})")
    v = float(value)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ValueError(f"{field} = {v!r} {unit} is outside the allowed range [{lo}, {hi}] {unit}")
    return v


@dataclass(frozen=True)
class Participant:
    """Measured body data of one person.

    ``body_mass_kg`` in kg, ``height_m`` standing body height in m, ``leg_length_m`` hip-joint
    (greater-trochanter) height while standing in m, or None to derive it as 0.530 H;
    ``sex`` ``"male"``, ``"female"`` or None; ``table`` one of :data:`TABLES`.
    """

    name: str
    body_mass_kg: float
    height_m: float
    leg_length_m: float | None = None
    sex: str | None = None
    table: str = "dempster"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            err = ValueError if isinstance(self.name, str) else FieldTypeError
            raise err(f"name must be a non-empty string, got {self.name!r}")
        object.__setattr__(self, "body_mass_kg", _number("body_mass_kg", self.body_mass_kg))
        object.__setattr__(self, "height_m", _number("height_m", self.height_m))
        if self.leg_length_m is not None:
            leg = _number("leg_length_m", self.leg_length_m)
            lo, hi, _ = LIMITS["leg_length_fraction"]
            frac = leg / self.height_m
            if not lo <= frac <= hi:
                raise ValueError(
                    f"leg_length_m = {leg!r} m is {frac:.3f} of height_m = {self.height_m!r} m; "
                    f"allowed range [{lo}, {hi}] of height_m ({lo * self.height_m:.3f}-"
                    f"{hi * self.height_m:.3f} m)")
            object.__setattr__(self, "leg_length_m", leg)
        if self.sex is not None and (not isinstance(self.sex, str) or self.sex not in SEXES):
            err = ValueError if isinstance(self.sex, str) else FieldTypeError
            raise err(f"sex = {self.sex!r} is not allowed; allowed: {list(SEXES)} or omitted")
        if not isinstance(self.table, str) or self.table not in TABLES:
            err = ValueError if isinstance(self.table, str) else FieldTypeError
            raise err(f"table = {self.table!r} is not allowed; allowed: {list(TABLES)}")


PARTICIPANT_KEYS: tuple[str, ...] = tuple(f.name for f in fields(Participant))
REQUIRED_KEYS: tuple[str, ...] = ("name", "body_mass_kg", "height_m")


def load_participant(path: str | Path) -> Participant:
    """Read a :class:`Participant` from the ``[participant]`` table of a TOML file.

    Keys: ``name``, ``body_mass_kg`` (kg), ``height_m`` (m) required; ``leg_length_m`` (m),
    ``sex``, ``table`` optional.  Unknown or missing keys raise ValueError naming them.
    """
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: invalid TOML: {exc}") from exc
    data = doc.get("participant")
    if not isinstance(data, dict):
        raise ValueError(f"{path}: no [participant] table (keys: {list(PARTICIPANT_KEYS)})")
    unknown = sorted(set(data) - set(PARTICIPANT_KEYS))
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown} in [participant]; "
                         f"allowed keys: {list(PARTICIPANT_KEYS)}")
    missing = [k for k in REQUIRED_KEYS if k not in data]
    if missing:
        raise ValueError(f"{path}: missing required key(s) {missing} in [participant]")
    return Participant(**data)


def participant_file(n: int | str) -> Path:
    """Path of a shipped participant file in ``eom/participants/``.

    ``n``: a number (``1`` or ``"1"`` -> ``p01.toml``) or a file stem (``"WBDS01"`` ->
    ``WBDS01.toml``, ``"p01"``).  Unknown names raise FileNotFoundError listing the shipped ones.
    """
    if isinstance(n, str) and n.strip().isdigit():
        n = int(n)
    if isinstance(n, bool) or not isinstance(n, int | str):
        raise ValueError(f"participant must be a positive integer or a shipped file name, got {n!r}")
    if isinstance(n, int):
        if n < 1:
            raise ValueError(f"participant number n must be a positive integer, got {n!r}")
        stem = f"p{n:02d}"
    else:
        stem = n.strip().removesuffix(".toml")
        if not stem or "/" in stem or "\\" in stem:
            raise ValueError(f"participant name must be a shipped file name such as 'WBDS01', got {n!r}")
    folder = Path(str(files("eom.participants")))
    path = folder / f"{stem}.toml"
    if not path.is_file():
        shipped = sorted(p.name for p in folder.glob("*.toml"))
        raise FileNotFoundError(f"no shipped participant file {path.name}; shipped: {shipped}")
    return path


def shipped_participants() -> list[str]:
    """Names (file stems) of the shipped participant files, sorted."""
    return sorted(p.stem for p in Path(str(files("eom.participants"))).glob("*.toml"))


@cache
def segment_table(table: str) -> dict[str, dict[str, float]]:
    """``{model segment: {"mass": fraction, "com": fraction, "radius": fraction}}`` of ``table``."""
    spec = TABLES[table]
    text = (files("eom.data.anthropometry") / spec.file).read_text(encoding="utf-8")
    rows = {r["segment"]: r for r in csv.DictReader(io.StringIO(text))}
    return {seg: {"mass": float(rows[row]["mass_fraction_of_body_mass"]),
                  "com": float(rows[row][spec.com_column]),
                  "radius": float(rows[row][spec.radius_column])}
            for seg, row in spec.rows.items()}


def body_param_dict(participant: Participant) -> dict[str, float]:
    """``{name: value}`` of all body parameters (SI units, see :mod:`eom.params`), unchecked."""
    c = {k: v.value for k, v in CONSTANTS.items()}
    H, M = participant.height_m, participant.body_mass_kg
    tab = segment_table(participant.table)
    scale = 1.0 if participant.leg_length_m is None else participant.leg_length_m / (c["trochanter_height"] * H)
    l_thigh, l_shank = c["thigh_length"] * H * scale, c["shank_length"] * H * scale
    h_ankle = c["ankle_height"] * H * scale
    l_foot, l_hat = c["foot_length"] * H, c["hat_length"] * H

    m = {seg: tab[seg]["mass"] * M for seg in ("thigh", "shank", "foot")}
    leg_mass = m["thigh"] + m["shank"] + m["foot"]
    if "hat" in tab:
        if abs(tab["hat"]["mass"] * M + 2 * leg_mass - M) > 1e-9 * M:
            raise ValueError(f"table {participant.table!r}: HAT and leg mass fractions do not sum to 1")
        hat_com, hat_radius = tab["hat"]["com"], tab["hat"]["radius"]
    else:
        hat_com, hat_radius = c["hat_com"], c["hat_gyration"]
    m_hat = M - 2 * leg_mass

    heel_x = -c["heel_to_ankle"] * l_foot
    ball_x = (c["heel_to_ball"] - c["heel_to_ankle"]) * l_foot
    if participant.table == "dempster":   # Dempster's foot: ankle (LMAL) -> ball (MT2 head)
        l_foot_seg = math.hypot(ball_x, h_ankle)
        foot_com_x = tab["foot"]["com"] * ball_x
        foot_com_y = -tab["foot"]["com"] * h_ankle
    else:                                 # de Leva's foot: heel -> toe tip, along the sole
        l_foot_seg = l_foot
        foot_com_x = heel_x + tab["foot"]["com"] * l_foot
        foot_com_y = -c["foot_com_depth"] * h_ankle

    return {
        "g": c["g"],
        "m_hat": m_hat,
        "i_hat": m_hat * (hat_radius * l_hat) ** 2,
        "c_hat": hat_com * l_hat,
        "l_hat": l_hat,
        "m_thigh": m["thigh"],
        "i_thigh": m["thigh"] * (tab["thigh"]["radius"] * l_thigh) ** 2,
        "l_thigh": l_thigh,
        "c_thigh": tab["thigh"]["com"] * l_thigh,
        "m_shank": m["shank"],
        "i_shank": m["shank"] * (tab["shank"]["radius"] * l_shank) ** 2,
        "l_shank": l_shank,
        "c_shank": tab["shank"]["com"] * l_shank,
        "m_foot": m["foot"],
        "i_foot": m["foot"] * (tab["foot"]["radius"] * l_foot_seg) ** 2,
        "foot_com_x": foot_com_x,
        "foot_com_y": foot_com_y,
        "heel_x": heel_x,
        "heel_y": -h_ankle,
        "ball_x": ball_x,
        "ball_y": -h_ankle,
    }


def body_params(participant: Participant) -> np.ndarray:
    """Body parameter vector of ``participant``, ordered as :data:`eom.params.BODY_PARAM_NAMES`
    and checked against the bounds of :data:`eom.params.BODY_PARAMS` (SI units)."""
    return body_param_vector(body_param_dict(participant))
