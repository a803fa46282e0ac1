"""studies/: every table and figure from a hand-built results folder (two participants, short
re-simulations, one participant missing); tables equal neuromech.metrics.summarize of the same
simulation; missing and non-walking participants are n/a with their reason."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from optim.results import ARCHIVE_COLUMNS
from tests._previous import previous_values

DURATION = 3.0
#: a parameter set from a walk search that walks the nominal 80 kg body for a few seconds
#: (while the model changes it may fall: the tests then check the n/a path instead)
WALKING = {"APF_f_max": 5200.12, "APF_l_opt": 0.0255813, "APF_k": 1198320.0, "HE_k": 276331.0, "HF_k": 167523.0,
           "AD_k": 15149.1, "AKP_k": 92679.9, "KE_k": 129793.0, "KF_k": 1397.15, "KHP_k": 3085.26, "KHA_k": 51439.6,
           "lig_k": 109.439, "lig_angle": -0.389467, "APF_G_F": 3.63641, "APF_G_V": 2.12664, "APF_G_L": 2.97912,
           "APF_F_thr": 1.67552, "APF_l_thr": 0.238908, "hat_Kp": 4.0774, "hat_Kd": 0.686163, "hat_ref": 0.203721,
           "thigh_Kp": 4.94237, "thigh_Kd": 0.0171868, "thigh_ref1": 0.873345, "thigh_retract": 0.940096,
           "ankle_Kp": 9.51987, "ankle_ref": 0.0607666, "knee_ref": 1.36908}
#: ... on session 7's nominal values of the other parameters (results/previous/nominal.json), which it
#: was found with, written out so that it does not depend on today's nominal set
WALKING = {**previous_values(), **WALKING}
#: a few values only: WBDS01 falls within 1.5 s with them (a weak trunk controller)
FEW = {"hat_Kp": 0.5, "APF_G_F": 2.0, "knee_ref": 0.9}
#: WBDS04: no results folder; WBDS05: an optimum.json out of bounds and no other file
PARTICIPANTS = ("nominal", "WBDS01", "WBDS04", "WBDS05")


def _write_csv(path: Path, header, rows) -> None:
    """As optim.results._write_csv: blank for None, floats with 10 significant digits."""
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow(["" if v is None else (f"{v:.10g}" if isinstance(v, float) else v) for v in r])


def _results(folder: Path, name: str, params: dict, seed: int) -> None:
    """A results folder in the layout optim.results.write_results writes."""
    d = folder / name
    d.mkdir(parents=True)
    (d / "optimum.json").write_text(json.dumps(params, indent=1) + "\n")
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(6):
        r = [float(v) for v in rng.uniform(0.5, 0.95, 3)]
        cot = float(rng.uniform(0.18, 0.4))
        rows.append([k // 3 + 1, k % 3, float(rng.uniform(1.2, 1.35)), cot, cot * 0.8, cot * 0.9, *r,
                     float(np.mean(r)), cot, 1 - float(np.mean(r)), 36, 25.0])
    _write_csv(d / "archive.csv", ARCHIVE_COLUMNS, rows)
    names = list(params)
    _write_csv(d / "front.csv", (*ARCHIVE_COLUMNS, *names), [rows[0] + list(params.values())])
    opt = dict(zip(ARCHIVE_COLUMNS, rows[4]), status="completed", time_walked=20.0)
    run = {"commands": ["python -m optim.nsga --config run.toml"], "seed": seed, "participant": name,
           "config": {"dt": 0.0005, "duration": 20.0}, "generations": 2, "evaluations": 200, "wall_time_s": 360.0,
           "stop": "budget", "band_walkers": len(rows), "front_size": 1,
           "human_net_cot": {"mean": 0.22, "sd": 0.02, "source": "assumed"}, "optimum_rule": "paper", "optimum": opt}
    (d / "run.json").write_text(json.dumps(run, indent=1) + "\n")


@pytest.fixture(scope="module")
def study_run(tmp_path_factory):
    """run_all on the hand-built results; returns (results, out, exit status, stdout)."""
    import contextlib
    import io

    from studies import run_all

    base = tmp_path_factory.mktemp("studies")
    results, out = base / "results", base / "out"
    _results(results, "nominal", WALKING, 1)
    _results(results, "WBDS01", FEW, 2)
    (results / "WBDS05").mkdir()
    (results / "WBDS05" / "optimum.json").write_text(json.dumps({"APF_k": -1.0}))
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = run_all.main(["--results", str(results), "--out", str(out), "--duration", str(DURATION),
                           "--participants", ",".join(PARTICIPANTS)])
    return results, out, rc, buf.getvalue()


def _sim(results: Path, name: str):
    from neuromech.inputs import load_params
    from neuromech.metrics import summarize
    from neuromech.runner import simulate
    from studies.common import body_vector

    res = simulate(load_params(results / name / "optimum.json", body_vector(name)), DURATION)
    return res, summarize(res)


def _table(out: Path, name: str) -> dict:
    doc = json.loads((out / f"{name}.json").read_text())
    doc["by_label"] = {}
    for r in doc["rows"]:
        doc["by_label"].setdefault(r["label"], r)
    return doc


EXPECTED = ["status", "table1_participants", "table1_parameters", "table1_optimisation", "table2_gait",
            "table3_energetics", "table4_stiffness", "table4_units", "table4_cot", "efficiency", "cot_models",
            "human_targets", "soleus", "correlations", "fig6_peaks"]


def test_run_all_writes_every_table_and_figure(study_run):
    from studies.run_all import ITEMS

    _, out, rc, stdout = study_run
    assert rc == 0, stdout
    for name in EXPECTED:
        for ext in ("csv", "md", "json"):
            assert (out / f"{name}.{ext}").stat().st_size > 0, f"{name}.{ext}"
    for fig in ("fig3", "fig4", "fig5", "fig6"):
        assert (out / f"{fig}.png").stat().st_size > 5000, fig
        assert (out / f"{fig}.txt").is_file()
    assert (out / "README.md").is_file()
    # one progress line per item (and the status line)
    for k, item in enumerate(ITEMS, start=2):
        assert f"[{k:2d}/{len(ITEMS) + 1}] {item}" in stdout
    assert "FAILED" not in stdout
    # CSV and Markdown hold the same rows as the JSON
    with (out / "table2_gait.csv").open() as fh:
        rows = list(csv.reader(fh))
    k = len(PARTICIPANTS)
    assert [r[0] for r in rows[1:k + 1]] == list(PARTICIPANTS)
    assert [r[0] for r in rows[k + 1:k + 4]] == ["mean", "sd", "n"]
    md = (out / "table2_gait.md").read_text()
    assert "mean ± SD" in md and "human" in md and "Winter 1991" in md


def test_missing_and_non_walking_participants_are_reported(study_run):
    results, out, _, stdout = study_run
    assert "WBDS04" in stdout and "no results folder" in stdout
    status = _table(out, "status")["by_label"]
    assert status["WBDS04"]["values"]["state"] == "missing"
    assert "no results folder" in status["WBDS04"]["note"]
    _, s01 = _sim(results, "WBDS01")
    assert s01["status"] != "completed"          # a few values do not make WBDS01 walk
    assert status["WBDS01"]["values"]["state"] == "not walking"
    assert status["WBDS05"]["values"]["state"] == "invalid" and "APF_k" in status["WBDS05"]["note"]
    assert "archive.csv missing" in status["WBDS05"]["note"]
    for name in ("table2_gait", "table3_energetics", "cot_models", "efficiency", "soleus", "correlations"):
        t = _table(out, name)
        for who in ("WBDS01", "WBDS04", "WBDS05"):
            row = t["by_label"][who]
            model = {k: v for k, v in row["values"].items() if not k.endswith("_human")}   # WBDS data stay
            assert all(v is None for v in model.values()), (name, who)
            assert row["note"], (name, who)
        assert "does not walk" in t["by_label"]["WBDS01"]["note"]
        assert "missing" in t["by_label"]["WBDS04"]["note"] or "no results" in t["by_label"]["WBDS04"]["note"]
        md = (out / f"{name}.md").read_text()
        assert "n/a" in md
    # nothing is filled from elsewhere: the falling participant's COT is not in the table,
    # though summarize defines one for the fall
    assert s01["cot_J_per_N_m"]["krishnaswamy2011"] is not None
    assert _table(out, "cot_models")["by_label"]["WBDS01"]["values"]["krishnaswamy2011"] is None
    # the optimised parameters are the file's, the others n/a
    par = _table(out, "table1_parameters")["by_label"]
    assert par["hat_Kp"]["values"]["p:WBDS01"] == FEW["hat_Kp"]
    assert par["APF_k"]["values"]["p:WBDS01"] is None and par["APF_k"]["values"]["p:WBDS04"] is None
    assert par["APF_k"]["values"]["p:nominal"] == pytest.approx(WALKING["APF_k"])
    from neuromech.params import ALL_PARAMS

    assert par["APF_k"]["values"]["nominal"] == next(s.nominal for s in ALL_PARAMS if s.name == "APF_k")
    # the README index lists every participant's state
    idx = (out / "README.md").read_text()
    assert "WBDS04: missing" in idx and "WBDS01: not walking" in idx


def _close(a, b):
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def test_tables_equal_the_summary_of_the_same_simulation(study_run):
    results, out, _, _ = study_run
    res, s = _sim(results, "nominal")
    state = _table(out, "status")["by_label"]["nominal"]["values"]["state"]
    walks = s["status"] == "completed"
    assert state == ("walks" if walks else "not walking")

    def row(name):
        return _table(out, name)["by_label"]["nominal"]["values"]

    if not walks:
        assert all(v is None for v in row("table2_gait").values())
        pytest.skip("the walking parameter set no longer walks the nominal body: n/a path checked")
    g = row("table2_gait")
    for key, path in (("speed", "speed_m_s"), ("step_length", "step_length_m"), ("stride_time", "stride_time_s"),
                      ("stride_length", "stride_length_m"), ("strides", "strides_analysed"),
                      ("strides_both", "strides_both_legs")):
        assert _close(g[key], s[path]), key
    assert _close(g["cot"], s["cot_J_per_N_m"]["krishnaswamy2011"])
    c = row("cot_models")
    for m in ("krishnaswamy2011", "umberger2003", "bhargava2004"):
        assert _close(c[m], s["cot_J_per_N_m"][m]), m
    shares = s["cot_by_muscle"]  # the muscles' shares add up to the Krishnaswamy COT
    assert _close(sum(shares.values()), s["cot_J_per_N_m"]["krishnaswamy2011"])
    assert _close(c["kr_clutches"], sum(shares[u] for u in ("AD", "AKP", "KE", "KF", "KHP", "KHA")))
    assert _close(c["kr_HF"], shares["HF"]) and c["kr_HF"] > 0
    r = row("correlations")
    if s["R"] is not None:
        for k, v in s["R"].items():
            assert _close(r[k], v), k
        assert _close(r["r_mean"], np.mean([s["R"][f"angle_{j}"] for j in ("ankle", "knee", "hip")]))
    en = s["energetics"]
    if en is not None:
        e = row("table3_energetics")
        tr = en["energy_transfer"]
        assert _close(e["ankle_knee"], tr["AKP->knee"])
        assert _close(e["knee_hip"], tr["KHP->hip"] + tr["KHA->hip"])
        for k in ("FibNet", "FibPos", "FibNeg", "ElaPos", "FibNet_J", "ElaPos_J"):
            assert _close(e[k], en["fibre_work"][k]), k
        assert _close(e["recovery"], en["recovery_percent"])
        assert _close(e["recovery_elastic"], en["recovery_with_elastic_percent"])
        eff = row("efficiency")
        for k, v in (en["efficiency"] or {}).items():
            assert _close(eff[k], v), k
        so = row("soleus")
        for k, v in (en["apf_feedback_contributions"] or {}).items():
            assert _close(so[k], v), k
    # mean ± SD over the one walking participant: its value, SD undefined
    st = _table(out, "table2_gait")["mean_sd"]["speed"]
    assert st["n"] == 1 and _close(st["mean"], s["speed_m_s"]) and st["sd"] is None
    # Table IV of the same simulation
    if s["strides_analysed"] >= 1:
        from optim.stiffness import table_from_simulation

        tab = table_from_simulation(res)
        units = [r for r in _table(out, "table4_units")["rows"] if r["label"] == "nominal"]
        assert [u["values"]["unit"] for u in units] == [r.unit for r in tab["rows"]]
        for u, ref in zip(units, tab["rows"]):
            assert _close(u["values"]["stiffness_ratio"], ref.stiffness_ratio), ref.unit
            assert _close(u["values"]["cot_ratio"], ref.cot_ratio), ref.unit
        assert _close(row("table4_cot")["cot_total"], tab["cot_total"])


def test_figures_r_equal_the_summary(study_run):
    from neuromech import figures
    from studies.common import Entry, cycles

    results, _, _, _ = study_run
    res, s = _sim(results, "nominal")
    if s["R"] is None:
        pytest.skip("no strides to draw")
    e = Entry(name="nominal", folder=results / "nominal", state="walks", res=res, summary=s)
    cd, why = cycles(e)
    assert why is None
    for key, v in s["R"].items():
        tol = 1e-3 if key.startswith("torque") else 1e-9   # Dorschky's N m/kg rounding (test_figures)
        assert figures.correlation(key, cd[key]) == pytest.approx(v, abs=tol), key


def test_fig3_from_the_archive(study_run):
    from studies.common import Entry, Study
    from studies.fig3 import panel

    results, out, _, _ = study_run
    study = Study(results, PARTICIPANTS, duration=DURATION, log=None)
    e = Entry("nominal", results / "nominal")
    study.read_files(e)                       # files only, no simulation
    (label, cot, r, opt, resim), note = panel(e)
    assert label == "nominal" and cot.size == r.size == 6 and opt == 4     # run.json's optimum = archive row 4
    assert resim is None                                                    # files only: nothing re-simulated
    with (results / "nominal" / "archive.csv").open() as fh:
        arch = list(csv.DictReader(fh))
    assert cot[opt] == pytest.approx(float(arch[4]["cot_krishnaswamy2011"]))
    txt = (out / "fig3.txt").read_text()
    assert "nominal: 6 band walkers" in txt and "WBDS04: no results folder" in txt
    line = next(ln for ln in txt.splitlines() if ln.startswith("nominal:"))
    assert f"optimum COT {cot[opt]:.3f} as the search recorded it" in line and "re-simulated today" in line
    assert "WBDS05" in txt and "archive.csv missing" in txt


def test_bad_arguments_and_single_scripts(tmp_path, study_run, capsys):
    from studies import run_all, table2

    results, _, _, _ = study_run
    assert run_all.main(["--results", str(results), "--out", str(tmp_path), "--only", "table9"]) == 2
    assert run_all.main(["--results", str(results), "--out", str(tmp_path), "--duration", "-1"]) == 2
    assert run_all.main(["--duration", "abc"]) == 2 and table2.main(["--bogus"]) == 2
    assert run_all.main(["--help"]) == 0
    # a script on its own: the missing participant only, nothing simulated
    assert table2.main(["--results", str(results), "--out", str(tmp_path), "--participants", "WBDS04"]) == 0
    doc = _table(tmp_path, "table2_gait")
    assert doc["mean_sd"]["speed"]["n"] == 0 and doc["by_label"]["WBDS04"]["values"]["speed"] is None


def test_fig6_peaks_of_a_periodic_curve():
    from studies.fig6 import peaks

    pct = np.linspace(0, 100, 101)
    curve = np.sin(2 * np.pi * (pct - 20) / 50) + 0.1 * np.sin(2 * np.pi * pct / 100)
    p = peaks(pct, curve)
    assert len(p) == 2 and p[0] == pytest.approx(32, abs=2) and p[1] == pytest.approx(82, abs=2)
    assert peaks(pct, np.zeros_like(pct)) == []


def test_cycle_figure_script_gives_fig4_and_fig5_their_named_build_and_main(study_run, tmp_path, capsys):
    from studies import fig4, fig5

    results, _, _, _ = study_run
    for mod in (fig4, fig5):
        assert mod.main(["--bogus"]) == 2
        assert mod.main(["--results", str(results), "--out", str(tmp_path), "--participants", "WBDS04"]) == 0
        assert f"python -m studies.{mod.NAME}: wrote" in capsys.readouterr().out
        assert (tmp_path / f"{mod.NAME}.txt").read_text() == f"WBDS04: no results folder {results / 'WBDS04'}\n"
        assert (tmp_path / f"{mod.NAME}.png").is_file()


def test_index_prints_mean_and_sd_at_one_precision() -> None:
    from studies.run_all import mean_sd_text

    assert mean_sd_text(1.34, 0.0156) == "1.34 ± 0.02"
    assert mean_sd_text(0.736, 0.049) == "0.736 ± 0.049"
    assert mean_sd_text(0.5, None) == "0.5 ± n/a"


def test_the_human_targets_table_measures_each_walker_and_counts_the_targets_it_meets(study_run):
    from neuromech.inputs import load_params
    from neuromech.params import tendon_strain_at_fmax
    from studies.common import body_vector
    from studies.human_targets import TARGETS

    results, out, rc, _ = study_run
    doc = _table(out, "human_targets")
    row = doc["by_label"]["nominal"]["values"]
    p = load_params(results / "nominal" / "optimum.json", body_vector("nominal"))
    assert row["tendon_strain_max"] == pytest.approx(max(tendon_strain_at_fmax(p).values()))
    met = sum(row[k] is not None and bool(test(row[k])) for k, _, _, _, test in TARGETS)
    assert row["met"] == met < len(TARGETS)
    # a 3-s run has no strides after 5 s: the human measures are n/a and the note says why
    assert row["cot"] is None and "human measures from 5 s" in doc["by_label"]["nominal"]["note"]
    for name in ("WBDS01", "WBDS04", "WBDS05"):          # falls, missing, invalid: n/a with the reason
        r = doc["by_label"][name]
        assert all(v is None for v in r["values"].values()) and r["note"]
