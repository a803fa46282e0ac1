"""The Hill units' tendon strain at F_max (issue 15): the physical check every walker's summary
carries, and the candidates' hip flexor tendon it exposes."""

from pathlib import Path

import pytest

from neuromech.metrics import summarize, tendon_check
from neuromech.params import PARAM_INDEX, TENDON_STRAIN_MAX, nominal_params, tendon_strain_at_fmax, with_values
from neuromech.runner import simulate
from neuromech.writers import summary_text

ROOT = Path(__file__).resolve().parents[1]
_P0 = nominal_params()
#: G&H's tendons: F_max / (eps_ref l_slack) with eps_ref = 0.04, on the nominal body's F_max (the
#: soleus's is scaled to the body)
GH_TENDONS = {f"{u}_k": _P0[PARAM_INDEX[f"{u}_f_max"]] / (0.04 * _P0[PARAM_INDEX[f"{u}_l_slack"]])
              for u in ("APF", "HE", "HF")}


def test_geyer_and_herrs_tendons_stretch_four_percent_at_f_max():
    strain = tendon_strain_at_fmax(with_values(nominal_params(), GH_TENDONS))
    assert set(strain) == {"APF", "HE", "HF"}
    for unit, e in strain.items():
        assert e == pytest.approx(0.04, rel=1e-12), unit


def test_a_tendon_ten_times_softer_is_flagged_beyond_the_human_limit_by_name():
    p = with_values(nominal_params(), {**GH_TENDONS, "HF_k": 0.1 * GH_TENDONS["HF_k"]})
    check = tendon_check(p)
    assert check["strain_at_f_max"]["HF"] == pytest.approx(0.4)
    assert check["beyond_limit"] == ["HF"] and check["limit"] == TENDON_STRAIN_MAX == 0.10


def test_the_summary_and_its_printed_reading_name_a_tendon_beyond_the_limit():
    p = with_values(nominal_params(), {**GH_TENDONS, "APF_k": 0.2 * GH_TENDONS["APF_k"]})
    s = summarize(simulate(p, 0.2))
    assert s["tendons"]["beyond_limit"] == ["APF"]
    line = [ln for ln in summary_text(s).splitlines() if ln.startswith("tendon strain at F_max")]
    assert len(line) == 1 and "APF 20.0 %" in line[0] and "survives: APF" in line[0]
    ok = summarize(simulate(with_values(nominal_params(), GH_TENDONS), 0.2))
    assert ok["tendons"]["beyond_limit"] == []
    assert "survives" not in summary_text(ok)


def test_the_shipped_nominal_walker_has_human_tendons_and_the_one_before_it_did_not():
    import neuromech as nm

    assert tendon_check(nominal_params())["beyond_limit"] == []        # session 8's: within 10 %
    from tests._previous import PREVIOUS_NOMINAL

    before = nm.load_params(PREVIOUS_NOMINAL)
    assert tendon_check(before)["beyond_limit"] == ["HF"]              # until session 8: 37.8 %


def test_every_human_candidate_before_session_7_leans_on_an_impossible_hip_flexor_tendon():
    # the finding of issue 15, session 7: the human-like candidates' HF tendon stretches ~380 %
    import neuromech as nm

    for name in ("nominal.json", "nominal_robust.json", "nominal_robust2.json"):
        p = nm.load_params(ROOT / "results" / "human_candidates" / name)
        assert tendon_strain_at_fmax(p)["HF"] > 3.0, name


def test_the_search_term_tendon_is_zero_for_human_tendons_and_grows_beyond_the_limit():
    from optim.cost import walk_search_cost
    from optim.evaluate import Metrics, Run, Trial
    from optim.terms import TERMS

    m = Metrics(status="completed", cause="completed", time_walked=0.05, duration=0.05, distance=0.05, steps=0,
                speed=1.0)
    human = with_values(nominal_params(), GH_TENDONS)
    soft = with_values(human, {"HF_k": GH_TENDONS["HF_k"] / 5.0, "HE_k": GH_TENDONS["HE_k"] / 10.0})
    f = TERMS["tendon"]
    cost = walk_search_cost()
    assert f(Run(Trial(), m, simulate(human, 0.05)), cost) == 0.0
    # HF: 20 % strain = 2x the limit -> 1; HE: 40 % -> 3 (the cap)
    assert f(Run(Trial(), m, simulate(soft, 0.05)), cost) == pytest.approx(1.0 + 3.0)
    assert f(Run(Trial(), m), cost) == 9.0
