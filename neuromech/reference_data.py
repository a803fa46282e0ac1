"""Human reference gait data shipped with :mod:`neuromech` (mean and SD over the gait cycle).

Data sets (package data in ``neuromech/data/``, converted from the published files named in each
folder's README, values unchanged; licences and attribution there too):

``"winter1991_normal_cadence"`` (alias ``"winter1991"``, ``"winter"``)
    Winter (1991) natural-cadence ensemble, right leg, 0-98 % in 2 % steps (50 points; the
    100 % point equals 0 % and is not stored): hip/knee/ankle angles and anterior/vertical GRF.
    Apache-2.0 via BioMAC-Sim-Toolbox; cite Winter DA (1991).
``"dorschky2019_p01_walking"`` (alias ``"dorschky2019"``, ``"dorschky"``)
    Dorschky et al. (2019) participant P01, right leg, 0-99 % in 1 % steps (100 points):
    angles, joint moments (N·m and N·m/kg), GRF (BW and N/kg).
    Apache-2.0 via BioMAC-Sim-Toolbox; cite Dorschky et al. (2019), J Biomech 95:109278.

Quantities are the CSV column stems (the column name without ``_mean``/``_sd``), e.g.
``"knee_flexion_deg"``, ``"ankle_plantarflexor_moment_Nm_per_kg"``, ``"grf_vertical_bw"``.
``gait_cycle_pct`` 0 is heel strike of the described (right) leg.

Sign mapping data -> model (``ReferenceData.model_sign``; the model convention is the
``eom/derive.py`` docstring):

=====================================  ==========  ==============================================
data quantity                          model_sign  reason
=====================================  ==========  ==============================================
``*_flexion_deg``, ``*_dorsiflexion``  +1          model angles: hip flexion +, knee flexion +,
                                                   ankle dorsiflexion + (same as the data)
``*_extensor_moment_*``,               -1          data: internal moment, extensor/plantarflexor +;
``*_plantarflexor_moment_*``                       model torque ``tau`` is + in the + angle
                                                   direction, so ``tau = -extensor moment``
``grf_*``                              +1          anterior + = walking direction (+x), vertical +
                                                   = up (+y); in body weights (or N/kg)
=====================================  ==========  ==============================================

Only signs are mapped; units are those of the column names (angles in **degrees**, while the
model works in rad; use :meth:`ReferenceData.model_mean` with ``radians=True`` to convert).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from functools import cache
from importlib.resources import files

import numpy as np

__all__ = ["DATASETS", "USER_QUANTITIES", "ReferenceData", "joint_work_by_phase", "joint_work_per_stride",
           "load_reference", "model_sign_for", "read_reference_csv", "toe_off_pct", "write_reference_csv"]

#: canonical data-set name -> (package data folder, cycle CSV, summary CSV)
DATASETS: dict[str, tuple[str, str, str]] = {
    "winter1991_normal_cadence": (
        "winter1991_normal_cadence",
        "winter1991_normal_cadence_right_leg.csv",
        "winter1991_normal_cadence_summary.csv",
    ),
    "dorschky2019_p01_walking": (
        "dorschky2019_p01_walking",
        "dorschky2019_p01_walking_right_leg.csv",
        "dorschky2019_p01_summary.csv",
    ),
}

_ALIASES = {
    "winter": "winter1991_normal_cadence",
    "winter1991": "winter1991_normal_cadence",
    "dorschky": "dorschky2019_p01_walking",
    "dorschky2019": "dorschky2019_p01_walking",
    "dorschky2019_p01": "dorschky2019_p01_walking",
}


def model_sign_for(quantity: str) -> int:
    """Sign that maps a data quantity onto the model convention (see module docstring).

    Joint moments (``*_moment_*``, extensor/plantarflexor positive) map to model joint torque
    ``tau = -moment`` (sign -1); angles and GRF keep their sign (+1).
    """
    if "_moment_" in quantity:
        return -1
    if quantity.startswith("grf_") or quantity.endswith("_deg") or "flexion" in quantity:
        return 1
    raise KeyError(f"no sign mapping known for quantity {quantity!r}")


@dataclass(frozen=True)
class ReferenceData:
    """One reference data set on its gait-cycle grid.

    Attributes
    ----------
    name : canonical data-set name.
    gait_cycle_pct : (n,) grid in % of the gait cycle, 0 = heel strike; the 100 % point is
        not stored (the data are cyclic).
    mean, sd : quantity -> (n,) arrays in the data's units and signs.  ``sd`` is NaN where the
        source has no SD column (the N/kg GRF columns of Dorschky).
    model_sign : quantity -> +1/-1, multiply the data by it to get the model's sign convention.
    units : quantity -> unit string taken from the column name.
    summary : summary-CSV quantity -> (value, sd, note); value is a float where numeric
        (sd NaN when absent), else the raw string.
    """

    name: str
    gait_cycle_pct: np.ndarray
    mean: dict[str, np.ndarray]
    sd: dict[str, np.ndarray]
    model_sign: dict[str, int]
    units: dict[str, str]
    summary: dict[str, tuple[float | str, float, str]] = field(default_factory=dict)

    @property
    def quantities(self) -> tuple[str, ...]:
        """Quantity names (CSV column stems) in file order."""
        return tuple(self.mean)

    def model_mean(self, quantity: str, radians: bool = False) -> np.ndarray:
        """Mean of ``quantity`` in the model's sign convention (``model_sign * mean``).

        With ``radians=True`` degree quantities are converted to rad (the model's angle unit).
        """
        out = self.model_sign[quantity] * self.mean[quantity]
        if radians and self.units[quantity] == "deg":
            out = np.deg2rad(out)
        return out

    def model_sd(self, quantity: str, radians: bool = False) -> np.ndarray:
        """SD of ``quantity`` (sign-independent), optionally converted deg -> rad."""
        out = self.sd[quantity]
        if radians and self.units[quantity] == "deg":
            out = np.deg2rad(out)
        return out


def _unit_of(stem: str) -> str:
    for suffix, unit in (("_Nm_per_kg", "N·m/kg"), ("_N_per_kg", "N/kg"), ("_Nm", "N·m"),
                         ("_deg", "deg"), ("_bw", "BW")):
        if stem.endswith(suffix):
            return unit
    return ""


def _read_text(folder: str, filename: str) -> str:
    return files(f"neuromech.data.{folder}").joinpath(filename).read_text(encoding="utf-8")


def _to_float(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def load_reference(name: str) -> ReferenceData:
    """Load a shipped reference data set (``"winter1991_normal_cadence"`` or
    ``"dorschky2019_p01_walking"``, or a short alias) as a :class:`ReferenceData`.

    Parsed once per process and data set (every simulation's start and summary use it); the
    returned object and its arrays are shared and read-only (copy before modifying)."""
    return _load_reference(_ALIASES.get(name, name))


@cache
def _load_reference(key: str) -> ReferenceData:
    if key not in DATASETS:
        raise KeyError(f"unknown reference data set {key!r}; known: {sorted(DATASETS)}")
    folder, cycle_csv, summary_csv = DATASETS[key]

    rows = list(csv.reader(io.StringIO(_read_text(folder, cycle_csv))))
    header, body = rows[0], [r for r in rows[1:] if r]
    cols = {h: np.array([float(r[i]) for r in body]) for i, h in enumerate(header)}
    pct = cols.pop("gait_cycle_pct")
    mean: dict[str, np.ndarray] = {}
    sd: dict[str, np.ndarray] = {}
    for h in header:
        if h.endswith("_mean"):
            stem = h[: -len("_mean")]
            mean[stem] = cols[h]
            sd[stem] = cols.get(f"{stem}_sd", np.full_like(pct, np.nan))

    summary: dict[str, tuple[float | str, float, str]] = {}
    for r in csv.DictReader(io.StringIO(_read_text(folder, summary_csv))):
        raw = r.get("mean", r.get("value", ""))
        value = _to_float(raw)
        summary[r["quantity"]] = (raw if math.isnan(value) else value, _to_float(r.get("sd", "")),
                                  r.get("note", ""))

    for arr in (pct, *mean.values(), *sd.values()):
        arr.setflags(write=False)
    return ReferenceData(
        name=key,
        gait_cycle_pct=pct,
        mean=mean,
        sd=sd,
        model_sign={q: model_sign_for(q) for q in mean},
        units={q: _unit_of(q) for q in mean},
        summary=summary,
    )


#: joint -> (angle stem, moment stem per kg) of :func:`joint_work_per_stride`
_JOINT_STEMS = {"hip": ("hip_flexion_deg", "hip_extensor_moment_Nm_per_kg"),
                "knee": ("knee_flexion_deg", "knee_extensor_moment_Nm_per_kg"),
                "ankle": ("ankle_dorsiflexion_deg", "ankle_plantarflexor_moment_Nm_per_kg")}


def _joint_power(ref: ReferenceData, joint: str, stride_time_s: float | None) -> tuple[np.ndarray, float]:
    """The mean joint power (W/kg) over the cycle grid and the grid's time step (s)."""
    if joint not in _JOINT_STEMS:
        raise ValueError(f"joint = {joint!r}: must be one of {sorted(_JOINT_STEMS)}")
    angle, moment = _JOINT_STEMS[joint]
    if angle not in ref.mean or moment not in ref.mean:
        raise ValueError(f"{ref.name} has no {moment} and {angle}: cannot compute the {joint}'s work")
    if stride_time_s is None:
        stride_time_s = float(ref.summary.get("stride_time_s", (math.nan,))[0])
    if not (math.isfinite(stride_time_s) and stride_time_s > 0):
        raise ValueError(f"stride_time_s = {stride_time_s!r}: must be a positive number of seconds")
    theta = np.deg2rad(ref.mean[angle])
    n = theta.size
    dt = stride_time_s / n  # the grid covers the cycle evenly without its 100 % point
    omega = -(np.roll(theta, -1) - np.roll(theta, 1)) / (2.0 * dt)  # + in the moment's direction
    return ref.mean[moment] * omega, dt


def joint_work_per_stride(ref: ReferenceData, joint: str, stride_time_s: float | None = None) -> tuple[float, float]:
    """Positive and negative work of ``joint`` (``"hip"``, ``"knee"``, ``"ankle"``) per stride, J/kg,
    from a data set's mean moment and angle: power = moment x angular velocity in the moment's
    direction (extension / plantarflexion), the velocity by periodic central differences over
    the cycle, each sign's power summed over the stride (``stride_time_s``, default the data
    set's ``stride_time_s`` summary).  Work of the mean curves, so a little below the mean of
    each stride's work.  ValueError when the data set has no moment of that joint."""
    power, dt = _joint_power(ref, joint, stride_time_s)
    return float(np.sum(np.clip(power, 0.0, None)) * dt), float(np.sum(np.clip(power, None, 0.0)) * dt)


def toe_off_pct(ref: ReferenceData, threshold_bw: float = 0.02) -> float:
    """The toe off (% of the cycle) of a data set: the first grid point after 40 % where the mean
    vertical GRF is below ``threshold_bw`` body weights (ValueError without a vertical GRF)."""
    if "grf_vertical_bw" not in ref.mean:
        raise ValueError(f"{ref.name} has no grf_vertical_bw: cannot find its toe off")
    pct, grf = np.asarray(ref.gait_cycle_pct, float), np.asarray(ref.mean["grf_vertical_bw"], float)
    after = np.flatnonzero((pct > 40.0) & (grf < threshold_bw))
    if after.size == 0:
        raise ValueError(f"{ref.name}: the vertical GRF stays above {threshold_bw} BW after 40 %")
    return float(pct[after[0]])


def joint_work_by_phase(ref: ReferenceData, joint: str, stride_time_s: float | None = None,
                        early_stance_pct: float = 30.0) -> dict[str, tuple[float, float]]:
    """:func:`joint_work_per_stride` split into early stance (before ``early_stance_pct`` % of the
    cycle), late stance (to :func:`toe_off_pct`) and swing: ``{phase: (positive, negative)}`` J/kg,
    the phases as :func:`neuromech.metrics.joint_work_by_phase` has them for the model."""
    power, dt = _joint_power(ref, joint, stride_time_s)
    pct, off = np.asarray(ref.gait_cycle_pct, float), toe_off_pct(ref)
    phases = {"early_stance": pct < early_stance_pct, "late_stance": (pct >= early_stance_pct) & (pct < off),
              "swing": pct >= off}
    return {ph: (float(np.sum(np.clip(power[m], 0.0, None)) * dt), float(np.sum(np.clip(power[m], None, 0.0)) * dt))
            for ph, m in phases.items()}


# --- your own reference data (docs/reference-data.md) ------------------------------------

#: model signal -> the reference column stem it is compared with (R, eq. 14), by group
USER_QUANTITIES: dict[str, tuple[str, ...]] = {
    "angle": ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg"),
    "torque": ("hip_extensor_moment_Nm", "knee_extensor_moment_Nm", "ankle_plantarflexor_moment_Nm"),
    "grf": ("grf_anterior_bw", "grf_vertical_bw"),
}
_USER_STEMS = tuple(q for group in USER_QUANTITIES.values() for q in group)


def read_reference_csv(path) -> ReferenceData:
    """A user's reference data (docs/reference-data.md): a CSV with ``gait_cycle_pct`` (% of the
    cycle, 0 = heel strike of the right leg, increasing, in [0, 100)) and ``<quantity>_mean``
    (``_sd`` optional) columns for the three joint angles (deg, required), and optionally the
    joint moments (N m, extensor/plantarflexor +) and GRF (body weights).  Lines starting with
    ``#`` are comments.  A bad file raises ValueError naming the problem."""
    from pathlib import Path

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: cannot read: {e}") from None
    rows = [r for r in csv.reader(line for line in io.StringIO(text) if not line.lstrip().startswith("#")) if r]
    if not rows:
        raise ValueError(f"{path}: empty")
    header, body = [h.strip() for h in rows[0]], rows[1:]
    allowed = {"gait_cycle_pct"} | {f"{q}_{s}" for q in _USER_STEMS for s in ("mean", "sd")}
    unknown = [h for h in header if h not in allowed]
    if unknown:
        raise ValueError(f"{path}: unknown column(s) {unknown}; allowed: gait_cycle_pct and <quantity>_mean/_sd "
                         f"for {list(_USER_STEMS)}")
    if len(set(header)) != len(header):
        raise ValueError(f"{path}: a column is repeated")
    need = ["gait_cycle_pct"] + [f"{q}_mean" for q in USER_QUANTITIES["angle"]]
    missing = [h for h in need if h not in header]
    if missing:
        raise ValueError(f"{path}: missing column(s) {missing}")
    cols: dict[str, np.ndarray] = {}
    for i, h in enumerate(header):
        try:
            cols[h] = np.array([float(r[i]) for r in body])
        except (ValueError, IndexError):
            raise ValueError(f"{path}: column {h}: every row needs a number") from None
        if not np.all(np.isfinite(cols[h])):
            raise ValueError(f"{path}: column {h}: values must be finite")
    pct = cols.pop("gait_cycle_pct")
    if pct.size < 4 or np.any(np.diff(pct) <= 0) or pct[0] < 0 or pct[-1] >= 100:
        raise ValueError(f"{path}: gait_cycle_pct must increase through [0, 100) with at least 4 rows")
    mean = {q: cols[f"{q}_mean"] for q in _USER_STEMS if f"{q}_mean" in cols}
    sd = {q: cols.get(f"{q}_sd", np.full_like(pct, np.nan)) for q in mean}
    for arr in (pct, *mean.values(), *sd.values()):
        arr.setflags(write=False)
    return ReferenceData(name=str(path), gait_cycle_pct=pct, mean=mean, sd=sd,
                         model_sign={q: model_sign_for(q) for q in mean}, units={q: _unit_of(q) for q in mean})


def write_reference_csv(path, gait_cycle_pct, mean: dict, sd: dict | None = None):
    """Write reference data in the format :func:`read_reference_csv` reads (values as ``repr``,
    so they read back exactly); returns the path."""
    from pathlib import Path

    path = Path(path)
    sd = sd or {}
    names = ["gait_cycle_pct"]
    for q in mean:
        names += [f"{q}_mean"] + ([f"{q}_sd"] if q in sd else [])
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for k, pc in enumerate(gait_cycle_pct):
            row = [repr(float(pc))]
            for q in mean:
                row += [repr(float(mean[q][k]))] + ([repr(float(sd[q][k]))] if q in sd else [])
            w.writerow(row)
    return path
