"""Table I: the participants (measured and model body), their optimised parameters and the
optimisation runs behind them.

Writes ``table1_participants``, ``table1_parameters`` and ``table1_optimisation`` (``.csv``,
``.md``, ``.json``):

* participants: WBDS body mass, height and leg length (human) beside the model's body mass,
  centre-of-mass height standing straight (the paper's "CM height during quiet standing") and
  leg length (hip-joint height standing), and the state of each participant's results;
* parameters: the 28 optimised parameters of each participant's ``optimum.json`` (a value the
  file does not hold is n/a, never the nominal value), mean ± SD across participants, with the
  nominal value and bounds;
* optimisation: from ``run.json``, generations, evaluations, wall time, stop reason, band
  walkers, front size, the optimum's rule and its stored COT, R and speed.

    python -m studies.table1 --results results --out OUT
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from studies import reference
from studies.common import Col, Study, Table, body_vector, dig, mean_sd, number, script_main

NAME = "table1"
TITLE = "Table I: participants, optimised parameters, optimisation runs"


def model_body(name: str) -> dict[str, float]:
    """Body mass (kg), COM height standing straight (m) and hip-joint height standing (m) of the
    model of a participant."""
    from eom.body import load_body
    from eom.params import as_dict, standing_hip_height, total_mass

    p = body_vector(name)
    P = as_dict(p)
    q = np.zeros(9)
    q[1] = standing_hip_height(P)
    pos, _ = load_body()["body_com"](q, np.zeros(9), p)
    return {"mass": float(total_mass(P)), "cm_height": float(np.asarray(pos).ravel()[1]),
            "leg_length": float(standing_hip_height(P))}


def participants_table(study: Study) -> Table:
    cols = [Col("sex", "sex", aggregate=False), Col("mass_human", "body mass, WBDS [kg]", ".1f"),
            Col("height_human", "height, WBDS [m]", ".3f"), Col("leg_human", "leg length, WBDS [m]", ".2f"),
            Col("mass_model", "model body mass [kg]", ".1f"), Col("cm_model", "model CM height standing [m]", ".3f"),
            Col("leg_model", "model leg length (hip height) [m]", ".3f"),
            Col("results", "results", aggregate=False)]
    t = Table("table1_participants", "Table I: participant body mass, CM height during quiet standing, leg length",
              cols)
    for e in study.entries():
        row = {"sex": (reference.wbds().get(e.name) or {}).get("sex"),
               "mass_human": reference.wbds_value(e.name, "body_mass_kg"),
               "height_human": reference.wbds_value(e.name, "body_height_m"),
               "leg_human": reference.wbds_value(e.name, "leg_length_m"),
               "results": e.state.replace("_", " ")}
        note = None if e.walks else e.reason
        try:
            b = model_body(e.name)
            row.update(mass_model=b["mass"], cm_model=b["cm_height"], leg_model=b["leg_length"])
        except (ValueError, FileNotFoundError, OSError) as exc:
            note = f"{note}; " if note else ""
            note += f"no model body: {exc}"
        t.add(e.name, row, note)
    t.notes += ["Human: WBDS (Fukuchi et al. 2018, eom/data/fukuchi2018_wbds); its leg length's landmarks are not "
                "stated in our copy, so the model's segment lengths follow from height alone.",
                "Model: the participant's body (eom/participants/*.toml, de Leva tables); CM height = whole-body "
                "centre of mass standing straight with the soles on the ground; leg length = hip-joint height "
                "standing. These are inputs of the model, not results.",
                "The paper's Table I values: " + reference.NOT_RECOVERED + "."]
    return t


def parameters_table(study: Study) -> Table:
    from neuromech.params import ALL_PARAMS, OPTIMISED

    specs = [s for s in ALL_PARAMS if s.name in OPTIMISED]
    cols = [Col("unit", "unit"), Col("lower", "lower", ".4g"), Col("upper", "upper", ".4g"),
            Col("nominal", "nominal", ".4g")]
    cols += [Col(f"p:{e.name}", e.name, ".4g") for e in study.entries()]   # "p:" keeps names apart
    cols += [Col("mean", "mean", ".4g"), Col("sd", "SD", ".4g"), Col("n", "n", "d")]
    t = Table("table1_parameters", "Optimised parameters of each participant's optimum (optimum.json)", cols,
              label_header="parameter", aggregate=False)
    nominal = {s.name: s.nominal for s in specs}
    for s in specs:
        row = {"unit": s.unit, "lower": s.lower, "upper": s.upper, "nominal": nominal[s.name]}
        vals = []
        for e in study.entries():
            v = number((e.optimum_values or {}).get(s.name)) if e.state in ("walks", "not_walking") else None
            row[f"p:{e.name}"] = v
            vals.append(v)
        m, sd, n = mean_sd(vals)
        row.update(mean=m, sd=sd, n=n)
        t.add(s.name, row, s.description)
    for e in study.entries():
        if e.state not in ("walks", "not_walking"):
            t.notes.append(f"{e.name}: n/a, {e.reason}")
        elif e.optimum_values is not None:
            absent = [s.name for s in specs if s.name not in e.optimum_values]
            if absent:
                t.notes.append(f"{e.name}: optimum.json holds no value for {', '.join(absent)} (n/a here; the "
                               "simulation used the nominal value)")
            if e.state == "not_walking":
                t.notes.append(f"{e.name}: {e.reason}")
    t.notes.append("Mean ± SD over the participants whose optimum.json holds the parameter (whether or not the "
                   "optimum walks the re-simulation).")
    return t


def optimisation_table(study: Study) -> Table:
    cols = [Col("generations", "generations", "d"), Col("evaluations", "evaluations", "d"),
            Col("wall_time_h", "wall time [h]", ".2f"), Col("stop", "stop", aggregate=False),
            Col("band_walkers", "band walkers", "d"), Col("front_size", "front size", "d"),
            Col("rule", "optimum rule", aggregate=False), Col("cot", "optimum COT (stored)", ".3f"),
            Col("r_mean", "optimum mean R (stored)", ".3f"), Col("speed", "optimum speed (stored) [m/s]", ".3f"),
            Col("cot_resim", "COT re-simulated", ".3f"), Col("seed", "seed", "d", aggregate=False)]
    t = Table("table1_optimisation", "Optimisation runs (run.json)", cols)

    def intish(v):
        v = number(v)
        return None if v is None else int(v)

    for e in study.entries():
        r = e.run
        note = e.file_notes.get("run.json")
        if r is None:
            t.add(e.name, {}, note or e.reason)
            continue
        wall = number(r.get("wall_time_s"))
        row = {"generations": intish(r.get("generations")), "evaluations": intish(r.get("evaluations")),
               "wall_time_h": None if wall is None else wall / 3600, "stop": r.get("stop"),
               "band_walkers": intish(r.get("band_walkers")), "front_size": intish(r.get("front_size")),
               "rule": r.get("optimum_rule"), "cot": number(dig(r, "optimum", "cot_krishnaswamy2011")),
               "r_mean": number(dig(r, "optimum", "r_mean")), "speed": number(dig(r, "optimum", "speed")),
               "seed": intish(r.get("seed")),
               "cot_resim": number(dig(e.summary, "cot_J_per_N_m", "krishnaswamy2011")) if e.walks else None}
        notes = [] if e.walks else [e.reason]
        if e.walks and row["cot"] is not None and row["cot_resim"] is not None \
                and abs(row["cot_resim"] - row["cot"]) > 0.01 * abs(row["cot"]):
            notes.append("re-simulated COT differs from the stored one by more than 1 % (model or duration "
                         "changed since the optimisation?)")
        t.add(e.name, row, "; ".join(notes) or None)
    t.notes.append("Stored values are the optimiser's evaluation of the optimum (run.json); 'COT re-simulated' is "
                   f"this run's {study.duration:g} s re-simulation (n/a when it does not walk).")
    return t


def build(study: Study, out: Path) -> list[Path]:
    paths = []
    for t in (participants_table(study), parameters_table(study), optimisation_table(study)):
        paths += t.write(out)
    return paths


def main(argv=None) -> int:
    return script_main("python -m studies.table1", __doc__.splitlines()[0], build, argv)


__all__ = ["NAME", "TITLE", "build", "main", "model_body", "optimisation_table", "parameters_table",
           "participants_table"]

if __name__ == "__main__":
    raise SystemExit(main())
