"""The shipped walkers and how to start a search on another body from them.

Shipped walkers (the 28 optimisation parameters, each found for one body): the nominal set
(:data:`neuromech.params.TUNED`, the 80 kg nominal body), participant 1's
(``results/p01/walker.json``) and each fitted participant's optimum
(``results/<participant>/optimum.json``).  :func:`closest_walker` picks the one whose body is
closest to a given body -- by ``|ln(M/M0)| + |ln(L/L0)|``, M the body mass and L the standing hip
height -- and :func:`scale_values` scales it to that body by dimensional analysis.  A start, not a
result: a scaled walker may still fall (the search finds the walker).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eom.params import standing_hip_height, total_mass
from neuromech.params import OPTIMISED, PARAM_NAMES

#: the committed results (a source checkout; an installed package ships none)
RESULTS = Path(__file__).resolve().parents[1] / "results"


@dataclass(frozen=True)
class ShippedWalker:
    """A shipped walker: the body it was found for (a participant name or ``"nominal"``), where
    it comes from, and its 28 values."""

    body: str
    source: str
    values: dict[str, float]


def shipped_walkers() -> list[ShippedWalker]:
    """Every shipped walker (module docstring), the nominal set first."""
    from eom.participant import shipped_participants
    from neuromech.params import TUNED

    out = [ShippedWalker("nominal", "neuromech.params.TUNED", dict(TUNED))]
    for name in shipped_participants():
        for file in ("walker.json", "optimum.json"):
            path = RESULTS / name / file
            if path.is_file():
                values = json.loads(path.read_text())
                out.append(ShippedWalker(name, str(path.relative_to(RESULTS.parent)),
                                         {n: float(values[n]) for n in OPTIMISED}))
                break
    return out


def body_size(p: np.ndarray) -> tuple[float, float]:
    """``(mass (kg), standing hip height (m))`` of a full parameter vector."""
    P = dict(zip(PARAM_NAMES, np.asarray(p, float)))
    return float(total_mass(P)), float(standing_hip_height(P))


def body_distance(a: np.ndarray, b: np.ndarray) -> float:
    """``|ln(M_a/M_b)| + |ln(L_a/L_b)|`` of two parameter vectors (module docstring)."""
    (ma, la), (mb, lb) = body_size(a), body_size(b)
    return abs(math.log(ma / mb)) + abs(math.log(la / lb))


def closest_walker(p: np.ndarray, walkers: list[ShippedWalker] | None = None) -> ShippedWalker:
    """The shipped walker whose body is closest to the body of parameter vector ``p``."""
    from optim.problem import base_params

    walkers = shipped_walkers() if walkers is None else walkers
    return min(walkers, key=lambda w: body_distance(p, base_params(w.body)))


def scale_values(values: dict[str, float], p_from: np.ndarray, p_to: np.ndarray) -> dict[str, float]:
    """Optimisation parameters of a walker found for body ``p_from`` scaled to body ``p_to``
    (full parameter vectors) by dimensional analysis (mass m, standing hip height L, g fixed):
    forces and linear stiffnesses k ~ m g / L (tendons), APF F_max ~ m g, APF l_opt ~ L, ligament
    (N m/rad) ~ m g L; the stance HAT gains drive muscles whose torque capacity does not scale, so
    ~ m L; the swing thigh gains likewise ~ m L^2 (the leg's inertia); the swing ankle PD (N m/rad)
    ~ m L^2; angles and the soleus reflex gains (on normalised signals) unchanged.  Clipped to the
    bounds."""
    from optim.space import Scaling

    (m0, l0), (m1, l1) = body_size(p_from), body_size(p_to)
    rm, rl = m1 / m0, l1 / l0
    factor = {"APF_f_max": rm, "APF_l_opt": rl, "lig_k": rm * rl, "hat_Kp": rm * rl, "hat_Kd": rm * rl,
              "thigh_Kp": rm * rl * rl, "thigh_Kd": rm * rl * rl, "ankle_Kp": rm * rl * rl}
    s = Scaling()
    out = dict(values)
    for name, v in values.items():
        f = rm / rl if name.endswith("_k") and name != "lig_k" else factor.get(name, 1.0)
        if name not in s.names:  # a parameter beyond the paper's 28 (a control law's): dimensionless
            continue
        i = s.names.index(name)
        out[name] = float(np.clip(v * f, s.lower[i], s.upper[i]))
    return out


def start_for(p: np.ndarray, start: str = "closest", scale: bool = False) -> tuple[dict[str, float], str]:
    """Start values for a search on the body of ``p`` and where they come from: ``"closest"``, the
    closest shipped walker scaled to the body; ``"nominal"``, the nominal set scaled to it; or a
    parameter JSON file (every parameter it holds, as it is: a search sets those of its design and
    keeps the others at the scenario's base values).  With ``scale``, a JSON file's values are
    scaled (:func:`scale_values`) from the body it records (``_participant``: a shipped name or
    ``"nominal"``; ValueError without one) to the body of ``p``."""
    from neuromech.inputs import read_param_json
    from neuromech.paramfile import BODY_KEY
    from optim.problem import base_params, read_param_file

    if start in ("closest", "nominal"):
        walkers = shipped_walkers()
        w = closest_walker(p, walkers) if start == "closest" else walkers[0]
        return scale_values(w.values, base_params(w.body), p), f"{w.source} (found for {w.body}), scaled"
    values = read_param_file(start)
    if not scale:
        return values, str(start)
    body = (read_param_json(start).get(BODY_KEY) or {}).get("name")
    if not body:
        raise ValueError(f"{start}: scale_start needs the body the walker was found for ({BODY_KEY}.name)")
    return scale_values(values, base_params(str(body)), p), f"{start} (found for {body}), scaled"
