"""The energetics work (issue 15): the committed human-like candidate walker of the
nominal body (``results/human_candidates/nominal.json``) walks, closes its energy budget, and is
closer to human walking than the nominal set shipped until session 7 (``results/previous/nominal.json``)
on the measures of
:data:`neuromech.mechanisms.HUMAN_TARGETS`: it lands without the shipped set's heel-strike spike
and holds its trunk upright.  (It does not yet meet every target: see the folder's README.)"""

from pathlib import Path

import pytest

from neuromech import mechanisms as M
from neuromech import metrics

CANDIDATE = Path(__file__).resolve().parent.parent / "results" / "human_candidates" / "nominal.json"


@pytest.fixture(scope="module")
def previous_walk():
    """The nominal set shipped until session 7 (the paper-replication walk search's), 20 s."""
    from neuromech.inputs import load_params
    from neuromech.runner import simulate
    from tests._previous import PREVIOUS_NOMINAL

    return simulate(load_params(PREVIOUS_NOMINAL, None), 20.0)


@pytest.fixture(scope="module")
def candidate_walk():
    from neuromech.inputs import load_params
    from neuromech.runner import simulate

    return simulate(load_params(CANDIDATE, None), 20.0)


def test_the_human_candidate_walks_in_the_band_and_closes_its_energy_budget(candidate_walk):
    res = candidate_walk
    assert res.completed
    s = metrics.summarize(res)
    assert 1.2 <= s["speed_m_s"] <= 1.35
    assert abs(s["energy_balance"]["residual_fraction"]) < 0.01
    assert s["energy_balance"]["fibre_net_J_per_stride"] > 0


def test_the_human_candidate_is_closer_to_people_than_the_previous_nominal_set(candidate_walk, previous_walk):
    new, old = (M.human_measures_of(r, 5.0) for r in (candidate_walk, previous_walk))
    assert new["peak_grf_bw"] < 1.5 < old["peak_grf_bw"]  # issue 15's bound: human heel strikes
    assert new["pitch_abs_deg"] < 6.0 < old["pitch_abs_deg"]
    assert new["limit_work_J_per_kg"] < old["limit_work_J_per_kg"]
    assert new["cot"] < old["cot"]
    assert M.human_penalty(candidate_walk, 5.0) < 0.5 * M.human_penalty(previous_walk, 5.0)


def test_the_shipped_nominal_set_walks_like_a_person_on_most_of_issue_15s_targets(nominal_walk, previous_walk):
    """Session 9's shipped set (``TUNED``, ``results/human_candidates/human_nsga.json``): the COT
    target (0.264; the set shipped until session 7: 0.82), human heel strikes, trunk and hip, R >=
    0.95, human tendons, a closed budget with FibNet > 0.  Not met: the ankle work (0.27 of 0.35
    J/kg), below the hip's (0.30), and the hip's above 0.25."""
    h = M.human_measures_of(nominal_walk, 5.0)
    assert h["peak_grf_bw"] <= 1.5 and h["pitch_abs_deg"] <= 6.0 and h["hip_mean_abs_diff_deg"] <= 5.0
    assert h["cot"] <= 0.30 and M.human_measures_of(previous_walk, 5.0)["cot"] > 3.0 * h["cot"]
    s = metrics.summarize(M.after(nominal_walk, 5.0))
    assert s["tendons"]["beyond_limit"] == []
    assert abs(s["energy_balance"]["residual_fraction"]) < 0.01 and s["energy_balance"]["fibre_net_J_per_stride"] > 0
    R = metrics.summarize(nominal_walk)["R"]
    assert (R["angle_hip"] + R["angle_knee"] + R["angle_ankle"]) / 3 >= 0.95


@pytest.mark.slow
def test_the_human_candidate_walks_60_s_in_the_band_and_at_the_half_step():
    from neuromech.inputs import load_params
    from neuromech.runner import simulate
    from neuromech.walker import SimConfig

    p = load_params(CANDIDATE, None)
    long = simulate(p, 60.0)
    assert long.completed and 1.2 <= metrics.speed_after(long, 20.0) <= 1.35
    assert simulate(p, 20.0, SimConfig(dt=2.5e-4, substeps=20)).completed


ROBUST = CANDIDATE.with_name("nominal_robust.json")


@pytest.fixture(scope="module")
def robust_walk():
    from neuromech.inputs import load_params
    from neuromech.runner import simulate

    return simulate(load_params(ROBUST, None), 20.0)


def test_the_robust_candidate_meets_the_angle_grf_trunk_and_hip_work_targets(robust_walk):
    """Session 6's robust candidate (``nominal_robust.json``): the targets of issue 15 it meets
    (mean R of the angles, heel strike, trunk, hip angle, hip work, energy budget); COT and ankle
    work it does not yet (its README)."""
    res = robust_walk
    assert res.completed
    s = metrics.summarize(res)
    assert 1.2 <= s["speed_m_s"] <= 1.35
    assert sum(s["R"][f"angle_{j}"] for j in ("hip", "knee", "ankle")) / 3 >= 0.95
    m = M.human_measures_of(res, 5.0)
    assert m["peak_grf_bw"] <= 1.5 and m["pitch_abs_deg"] <= 6.0
    assert s["human"]["hip_work_pos_J_per_kg"] <= 0.25
    assert abs(s["human"]["hip_mean_minus_winter_deg"]) <= 5.0
    assert abs(s["energy_balance"]["residual_fraction"]) < 0.01 and s["energy_balance"]["fibre_net_J_per_stride"] > 0


def test_the_robust_candidate_survives_more_parameter_noise_than_the_first():
    from neuromech.inputs import load_params
    from neuromech.runner import simulate
    from studies.perturbations import noisy_parameters

    def survivors(path):
        p = load_params(path, None)
        return sum(simulate(q, 20.0).completed for q in noisy_parameters(p, 24, 0.01))

    first, robust = survivors(CANDIDATE), survivors(ROBUST)
    robust2 = survivors(ROBUST.with_name("nominal_robust2.json"))
    assert robust >= first + 4 and robust2 >= first + 6, (first, robust, robust2)  # measured: 3, 9 and 12 of 24
    p = load_params(ROBUST, None)
    assert simulate(p, 60.0).completed


def test_the_second_robust_candidate_walks_in_the_band_cheaper_than_the_first_candidates():
    from neuromech.inputs import load_params
    from neuromech.runner import simulate

    res = simulate(load_params(ROBUST.with_name("nominal_robust2.json"), None), 20.0)
    s = metrics.summarize(res)
    assert res.completed and 1.2 <= s["speed_m_s"] <= 1.35
    assert s["cot_J_per_N_m"]["krishnaswamy2011"] < 0.527  # the first candidate's (measured 0.520)
    assert M.human_measures_of(res, 5.0)["peak_grf_bw"] <= 1.5
    assert abs(s["energy_balance"]["residual_fraction"]) < 0.01 and s["energy_balance"]["fibre_net_J_per_stride"] > 0


def test_the_candidate_with_a_human_hip_flexor_tendon_walks_cheaper_with_reciprocal_inhibition():
    # session 7: stiff_hf.json's hip flexor tendon stretches 10 % at F_max (the candidates' 380 %);
    # reciprocal inhibition of the swing hip muscles is what makes it cheap (measured 0.461 vs 0.632
    # without; docs/energetics.md, "Hill tendons and reciprocal inhibition")
    from neuromech.inputs import load_params
    from neuromech.params import PARAM_INDEX, tendon_strain_at_fmax
    from neuromech.runner import simulate

    p = load_params(ROBUST.with_name("stiff_hf.json"), None)
    assert tendon_strain_at_fmax(p)["HF"] <= 0.10 + 1e-12
    res = simulate(p, 20.0)
    s = metrics.summarize(res)
    assert res.completed and 1.2 <= s["speed_m_s"] <= 1.35
    cot = s["cot_J_per_N_m"]["krishnaswamy2011"]
    assert cot < 0.50
    assert abs(s["energy_balance"]["residual_fraction"]) < 0.01 and s["energy_balance"]["fibre_net_J_per_stride"] > 0
    q = p.copy()
    q[PARAM_INDEX["swing_reciprocal"]] = 0.0
    off = simulate(q, 20.0)
    assert off.completed and metrics.summarize(off)["cot_J_per_N_m"]["krishnaswamy2011"] > cot + 0.1


@pytest.fixture(scope="module")
def human_soleus_walk():
    from neuromech.inputs import load_params
    from neuromech.runner import simulate

    return simulate(load_params(ROBUST.with_name("human_soleus.json"), None), 20.0)


def test_the_human_soleus_candidate_meets_the_cot_grf_trunk_hip_and_tendon_targets(human_soleus_walk):
    # session 7 (docs/energetics.md): human tendons, a human soleus (3-5 cm fibres), and the ankle,
    # not the hip, doing the most positive work; it still misses the ankle work (>= 0.35 J/kg), the
    # hip work (<= 0.25) by a little, and R >= 0.95 (results/human_candidates/README.md)
    from neuromech.params import PARAM_INDEX, tendon_strain_at_fmax

    res = human_soleus_walk
    s = metrics.summarize(res)
    assert res.completed and 1.2 <= s["speed_m_s"] <= 1.35
    h = M.human_measures_of(res, 5.0)
    assert h["cot"] <= 0.30 and s["cot_J_per_N_m"]["krishnaswamy2011"] <= 0.30
    assert h["peak_grf_bw"] <= 1.5 and h["pitch_abs_deg"] <= 6.0 and h["hip_mean_abs_diff_deg"] <= 5.0
    assert h["ankle_work_pos_J_per_kg"] > h["hip_work_pos_J_per_kg"]
    assert h["limit_work_J_per_kg"] <= 0.05
    assert max(tendon_strain_at_fmax(res.p).values()) <= 0.10
    assert 0.03 <= res.p[PARAM_INDEX["APF_l_opt"]] <= 0.05
    assert abs(s["energy_balance"]["residual_fraction"]) < 0.01 and s["energy_balance"]["fibre_net_J_per_stride"] > 0


def test_the_participants_human_fits_walk_with_human_tendons_at_half_the_previous_optimums_cot():
    # results/human_fit (session 7): each folder's fit passed its final check; WBDS11's walker,
    # re-simulated, walks in the band at about half the COT of the optimum published until session 9
    # (results/previous/WBDS11: 0.337 vs 0.701)
    import json

    from neuromech.inputs import load_params, load_participant
    from neuromech.params import tendon_strain_at_fmax
    from neuromech.runner import simulate

    folder = ROBUST.parent.parent / "human_fit"
    fits = sorted(p for p in folder.iterdir() if (p / "optimum.json").is_file())
    assert len(fits) == 10                   # the nine WBDS participants and p01
    for p in fits:
        assert json.loads((p / "fit.json").read_text())["walker"] is True, p.name
    part = load_participant("WBDS11")
    res = simulate(load_params(folder / "WBDS11" / "optimum.json", part), 20.0)
    s = metrics.summarize(res)
    assert res.completed and 1.2 <= s["speed_m_s"] <= 1.35
    committed = simulate(load_params(folder.parent / "previous" / "WBDS11" / "optimum.json", part), 20.0)
    before = metrics.summarize(committed)["cot_J_per_N_m"]["krishnaswamy2011"]
    assert s["cot_J_per_N_m"]["krishnaswamy2011"] < 0.55 * before
    assert max(tendon_strain_at_fmax(res.p).values()) <= 0.10 + 1e-9
    assert M.human_measures_of(res, 5.0)["peak_grf_bw"] <= 1.5


def test_the_robust_physical_candidate_recovers_from_100_n_pushes_its_start_falls_to():
    # session 7: the robust search (combine = "mean") bought the issue's 100 N x 0.1 s pushes
    from neuromech.environment import Push
    from neuromech.inputs import load_params
    from neuromech.runner import simulate

    robust = load_params(ROBUST.with_name("robust_physical.json"), None)
    start = load_params(ROBUST.with_name("human_soleus.json"), None)
    pushes = [Push(8.0, 0.1, 100.0), Push(8.33, 0.1, -100.0)]
    assert all(simulate(robust, 14.0, perturbations=[p]).completed for p in pushes)
    assert not any(simulate(start, 14.0, perturbations=[p]).completed for p in pushes)


def test_the_shipped_sets_speed_and_cot_converge_as_the_step_shrinks(nominal_walk):
    """The averages a user reads are those of the equations, not of the step: from the default
    0.5 ms to 0.25 and 0.1 ms, speed and COT change less at each step refinement, the last change
    is small, and the walk stays in the band (measured in session 9: speed 1.227, 1.213, 1.206 m/s;
    COT 0.264, 0.250, 0.240; session 8's set: 1.217, 1.201, 1.194 m/s, below the band at 0.1 ms)."""
    from neuromech.params import nominal_params
    from neuromech.runner import simulate
    from neuromech.walker import SimConfig

    walks = [nominal_walk] + [simulate(nominal_params(), 20.0, SimConfig(dt=dt, substeps=round(5e-3 / dt)))
                              for dt in (2.5e-4, 1e-4)]
    assert all(w.completed for w in walks)
    speed = [metrics.summarize(w)["speed_m_s"] for w in walks]
    cot = [M.human_measures_of(w, 5.0)["cot"] for w in walks]
    assert abs(speed[2] - speed[1]) < abs(speed[1] - speed[0]) and abs(speed[2] - speed[1]) <= 0.01, speed
    assert abs(cot[2] - cot[1]) < abs(cot[1] - cot[0]) and abs(cot[2] - cot[1]) <= 0.015, cot
    assert all(1.2 <= v <= 1.35 for v in speed) and all(c <= 0.30 for c in cot), (speed, cot)
