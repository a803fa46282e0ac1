"""The design space beyond the paper's 28: a scenario stage may add table parameters (the
control laws added for issue 15) and narrow bounds; designs decode into the full parameter
vector; bad entries are refused by name."""

import numpy as np
import pytest

from neuromech.params import OPTIMISED, PARAM_INDEX
from optim.problem import ProblemSpec, WalkingProblem, context
from optim.scenario import ScenarioError, parse_stage
from optim.space import Scaling, design_scaling
from optim.terms import TERMS

DESIGN = (("swing_hf_GL", 0.0, 3.0), ("contact_vy_max", 0.01, 1.0), ("thigh_ref1", -1.0, 1.0))


def test_a_design_adds_table_parameters_and_narrows_the_papers_bounds():
    s = design_scaling(DESIGN)
    assert s.names == (*OPTIMISED, "swing_hf_GL", "contact_vy_max")
    i = s.names.index("thigh_ref1")
    assert (s.lower[i], s.upper[i]) == (-1.0, 1.0)
    j = s.names.index("contact_vy_max")
    assert s.log[j] and not s.log[s.names.index("swing_hf_GL")]
    u = np.full(len(s.names), 0.5)
    assert s.decode(u)[j] == pytest.approx(0.1)  # log-scaled: the geometric mean of 0.01 and 1
    assert Scaling.from_json(s.bounds_json()).names == s.names
    assert design_scaling(()).names == OPTIMISED == Scaling().names


def test_a_problem_with_a_design_decodes_the_added_parameters_into_the_walker():
    spec = ProblemSpec(design=DESIGN)
    problem = WalkingProblem(spec)
    assert problem.n_var == len(OPTIMISED) + 2
    u = np.full(problem.n_var, 0.25)
    p = context(spec).params(u)
    assert p[PARAM_INDEX["swing_hf_GL"]] == pytest.approx(0.75)
    assert problem.encode_params({"swing_hf_GL": 1.5})[len(OPTIMISED)] == pytest.approx(0.5)


@pytest.mark.parametrize("bad, word", [(("no_such", 0.0, 1.0), "no_such"), (("swing_hf_GL", -1.0, 1.0), "swing_hf_GL"),
                                       (("thigh_ref1", 1.0, 0.5), "thigh_ref1")])
def test_a_bad_design_entry_is_refused_by_name(bad, word):
    with pytest.raises(ValueError, match=word):
        design_scaling((bad,))
    stage = {"name": "s", "algorithm": "cma", "objectives": [{"walk": {"band": 1.0}}],
             "design": {bad[0]: [bad[1], bad[2]]}}
    with pytest.raises(ScenarioError, match=word):
        parse_stage(stage, None, 0)


def test_a_scenario_stage_reads_its_design():
    stage = parse_stage({"name": "s", "algorithm": "cma", "objectives": [{"walk": {"band": 1.0, "human": 0.1}}],
                         "design": {"swing_hf_GL": [0.0, 3.0]}}, None, 0)
    assert stage.design == (("swing_hf_GL", 0.0, 3.0),)
    assert "human" in TERMS


def test_a_start_file_keeps_the_parameters_beyond_the_papers_28(tmp_path):
    """A start JSON holding a control law's gain starts the search there (not at the table's
    nominal), so a fit can continue a search whose design added it."""
    import json

    from neuromech.params import nominal_params
    from optim.walkers import start_for

    f = tmp_path / "start.json"
    f.write_text(json.dumps({"hat_Kp": 3.0, "swing_hf_GL": 0.4}))
    values, _ = start_for(nominal_params(), str(f))
    assert values == {"hat_Kp": 3.0, "swing_hf_GL": 0.4}
    spec = ProblemSpec(design=DESIGN)
    x = WalkingProblem(spec).encode_params(values)
    assert context(spec).params(x)[PARAM_INDEX["swing_hf_GL"]] == pytest.approx(0.4)


def test_a_pushed_trial_counts_its_fall_in_the_cost():
    """Robustness as the paper counts falls (issue 18): the cost of a walker is the worst of its
    trials, and a trial pushed hard enough to fall costs a fall."""
    from neuromech.params import TUNED
    from optim.cost import walk_search_cost

    quiet = parse_stage({"name": "s", "algorithm": "cma", "objectives": [{"walk": {"band": 1.0}}],
                         "trials": [{"speed": 1.3}, {"speed": 1.3, "push": [[3.0, 0.2, -600.0]], "duration": 6.0}]},
                        None, 0)
    trial = quiet.cost.trials[1]
    assert trial.pushes == ((3.0, 0.2, -600.0, 0.0),) and trial.perturbations() is not None
    spec = ProblemSpec(cost=walk_search_cost())
    problem = WalkingProblem(spec)
    x = problem.encode_params(dict(TUNED))
    plain, pushed = (context(spec).run(x, t) for t in quiet.cost.trials)
    assert plain.completed and not pushed.completed
    assert pushed.metrics.time_walked < 6.0


def test_a_bad_push_in_a_scenario_is_refused_by_name():
    with pytest.raises(ScenarioError, match="push"):
        parse_stage({"name": "s", "algorithm": "cma", "objectives": [{"walk": {"band": 1.0}}],
                     "trials": [{"push": [[-1.0, 0.1, 100.0]]}]}, None, 0)


def test_a_trial_on_a_stepped_ground_counts_its_fall_and_level_ground_is_stored_as_before():
    """A ground profile as a trial (issue 18: steps and bumps as search conditions): a 30-cm
    step up in the walker's path makes it fall; a level-ground cost's stored JSON has no
    ``ground`` field, so runs stored before it existed resume."""
    from neuromech.params import TUNED
    from optim.cost import walk_search_cost

    st = parse_stage({"name": "s", "algorithm": "cma", "objectives": [{"walk": {"band": 1.0}}],
                      "trials": [{"speed": 1.3, "duration": 4.0},
                                 {"speed": 1.3, "duration": 4.0, "ground": [[2.0, 0.0], [2.01, 0.3]]}]}, None, 0)
    flat, stepped = st.cost.trials
    assert stepped.ground == ((2.0, 0.0), (2.01, 0.3)) and stepped.perturbations().ground.height == (0.0, 0.3)
    assert flat.perturbations() is None
    spec = ProblemSpec(cost=walk_search_cost())
    x = WalkingProblem(spec).encode_params(dict(TUNED))
    plain, step = (context(spec).run(x, t) for t in st.cost.trials)
    assert plain.completed and not step.completed
    assert [("ground" in t) for t in st.cost.as_json()["trials"]] == [False, True]
    assert type(st.cost).from_json(st.cost.as_json()) == st.cost


@pytest.mark.parametrize("ground, words", [
    ([[2.0, 0.0], [1.0, 0.1]], "not monotonic"),
    ([[2.0, 0.0]], "knots"),
    ([[0.1, 0.0], [0.5, 0.05]], "must be 0"),
    ([[2.0, 0.0, 1.0]], "[x, height]"),
])
def test_a_bad_ground_profile_in_a_trial_is_refused_by_name(ground, words):
    with pytest.raises(ScenarioError, match=r"trials\[0\]") as e:
        parse_stage({"name": "s", "algorithm": "cma", "objectives": [{"walk": {"band": 1.0}}],
                     "trials": [{"ground": ground}]}, None, 0)
    assert words in str(e.value)


def test_a_continuation_stage_expands_into_stages_moving_the_parameter_geometrically():
    from optim.scenario import expand_continuation

    d = {"name": "hf", "algorithm": "cma", "seed": 5, "objectives": [{"walk": {"band": 1.0}}],
         "design": {"swing_hf_GL": [0.0, 3.0]},
         "continuation": {"param": "HF_k", "from": 10000.0, "to": 160000.0, "stages": 5, "width": 1.5}}
    stages = expand_continuation(d, 0)
    assert [e["name"] for e in stages] == ["hf01", "hf02", "hf03", "hf04", "hf05"]
    assert [e["seed"] for e in stages] == [5, 6, 7, 8, 9]
    lows = [e["design"]["HF_k"][0] for e in stages]
    assert lows == pytest.approx([10000.0, 20000.0, 40000.0, 80000.0, 160000.0])   # ratio 2 a stage
    assert all(e["design"]["HF_k"][1] == pytest.approx(1.5 * e["design"]["HF_k"][0]) for e in stages)
    assert all(e["design"]["swing_hf_GL"] == [0.0, 3.0] and "continuation" not in e for e in stages)
    parsed = [parse_stage(e, None, i) for i, e in enumerate(stages)]
    assert parsed[-1].design[-1] == ("HF_k", pytest.approx(160000.0), pytest.approx(240000.0))
    assert expand_continuation({"name": "x"}, 0) == [{"name": "x"}]


@pytest.mark.parametrize("bad, word", [({"param": "no_such", "from": 1.0, "to": 2.0, "stages": 2}, "no_such"),
                                       ({"param": "HF_k", "to": 2e5, "stages": 2}, "continuation.from"),
                                       ({"param": "HF_k", "from": 1.0, "to": 2e5, "stages": 2}, "continuation.from"),
                                       ({"param": "HF_k", "from": 7e3, "to": 2e5, "stages": 0}, "continuation.stages"),
                                       ({"param": "HF_k", "from": 7e3, "to": 2e5, "stages": 3, "step": 1},
                                        "step")])
def test_a_bad_continuation_is_refused_by_name(bad, word):
    from optim.config import ConfigError
    from optim.scenario import expand_continuation

    with pytest.raises(ConfigError, match=word):       # ScenarioError is one
        expand_continuation({"name": "hf", "algorithm": "cma", "continuation": bad}, 2)


def test_a_scaled_start_file_is_scaled_from_the_body_it_records_to_the_fits(tmp_path):
    import json

    from optim.problem import base_params
    from optim.scenario import parse_scenario
    from optim.walkers import body_size, scale_values, start_for

    src = tmp_path / "w.json"
    src.write_text(json.dumps({"_participant": {"name": "nominal"}, "HF_k": 200000.0, "APF_f_max": 8000.0,
                               "hat_ref": 0.05, "swing_reciprocal": 0.9}))
    p = base_params("WBDS20")
    values, source = start_for(p, str(src), scale=True)
    (m0, l0), (m1, l1) = body_size(base_params(None)), body_size(p)
    assert values["APF_f_max"] == pytest.approx(8000.0 * m1 / m0)           # F_max ~ m g
    assert values["HF_k"] == pytest.approx(200000.0 * (m1 / m0) / (l1 / l0))  # k ~ m g / L
    assert values["hat_ref"] == 0.05 and values["swing_reciprocal"] == 0.9    # angles, beyond the 28
    assert values == scale_values(start_for(p, str(src))[0], base_params(None), p) and "scaled" in source
    assert start_for(p, str(src))[0]["HF_k"] == 200000.0                      # without scale: as it is
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps({"HF_k": 200000.0}))
    with pytest.raises(ValueError, match="_participant"):
        start_for(p, str(bare), scale=True)
    doc = {"participant": "WBDS20", "start": "closest", "scale_start": True,
           "stage": [{"name": "s", "algorithm": "cma", "objectives": [{"walk": {"band": 1.0}}]}]}
    with pytest.raises(ScenarioError, match="scale_start"):
        parse_scenario(doc, tmp_path)
    doc.update(start="w.json")
    s = parse_scenario(doc, tmp_path)
    assert s.scale_start and s.as_json()["scale_start"] is True
    doc.pop("scale_start")
    assert "scale_start" not in parse_scenario(doc, tmp_path).as_json()


def test_a_start_path_names_the_participant_so_one_scenario_fits_each_from_its_own_walker(tmp_path):
    from optim.scenario import parse_scenario

    stage = [{"name": "s", "algorithm": "cma", "objectives": [{"walk": {"band": 1.0}}]}]
    for who in ("WBDS20", "p01"):
        (tmp_path / "fits" / who).mkdir(parents=True)
        (tmp_path / "fits" / who / "optimum.json").write_text("{}")
    doc = {"participant": "WBDS20", "start": "fits/{participant}/optimum.json", "stage": stage}
    assert parse_scenario(doc, tmp_path).start == str(tmp_path / "fits" / "WBDS20" / "optimum.json")
    s = parse_scenario(doc, tmp_path, participant="p01", override=True)        # optim.fit --participant p01
    assert s.start == str(tmp_path / "fits" / "p01" / "optimum.json")
    with pytest.raises(ValueError, match="fits/WBDS04/optimum.json"):         # no walker of its own: refused
        parse_scenario({**doc, "participant": "WBDS04"}, tmp_path)


def test_the_search_terms_grf_hip_over_ankle_and_hip_offset_measure_issue_15s_targets():
    """``grf``: the steady walk's median peak vertical GRF (BW) minus 1.5, 0 below; 3 without
    records.  WBDS19's session-10 optimum lands at ~1.53 BW, WBDS01's at ~1.26.  ``hip_over_ankle``:
    the hip's positive work per stride beyond the ankle's (both hip-driven: > 0)."""
    import numpy as np

    import neuromech as nm
    from neuromech.inputs import load_participant
    from neuromech.mechanisms import human_measures_of
    from optim.cost import walk_search_cost
    from optim.evaluate import Metrics, Run, Trial, metrics_from_result
    from optim.terms import TERMS

    f, cost = TERMS["grf"], walk_search_cost()
    seen = {}
    for name in ("WBDS19", "WBDS01"):
        p = nm.load_params(f"results/human_nsga_fit/{name}/optimum.json", load_participant(name))
        res = nm.run(p, 20.0)
        run = Run(Trial(), metrics_from_result(res, 20.0), res)
        peak = human_measures_of(res, run.steady_from)["peak_grf_bw"]
        assert f(run, cost) == pytest.approx(max(0.0, peak - 1.5), abs=1e-12)
        hm = human_measures_of(res, run.steady_from)
        excess = hm["hip_work_pos_J_per_kg"] - hm["ankle_work_pos_J_per_kg"]
        assert TERMS["hip_over_ankle"](run, cost) == pytest.approx(max(0.0, excess), abs=1e-12) and excess > 0
        off = hm["hip_mean_abs_diff_deg"]
        assert TERMS["hip_offset"](run, cost) == pytest.approx(max(0.0, off - 5.0), abs=1e-12) and off < 5.0
        seen[name] = peak
    assert seen["WBDS19"] > 1.5 > seen["WBDS01"] > 1.0 and np.isfinite(list(seen.values())).all()
    m = Metrics.failed("error", "no records", 20.0)
    assert f(Run(Trial(), m), cost) == 3.0 and TERMS["hip_over_ankle"](Run(Trial(), m), cost) == 3.0
    assert TERMS["hip_offset"](Run(Trial(), m), cost) == 30.0
