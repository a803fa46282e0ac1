"""The nine WBDS participant files (Fukuchi et al. 2018): each loads, matches the shipped CSV
(height, mass, sex; de Leva table of that sex) and gives body parameters inside their bounds;
participant_file accepts names as well as numbers."""

import csv
from importlib.resources import files

import pytest

from eom.params import BODY_PARAMS, as_dict
from eom.participant import body_params, load_participant, participant_file, shipped_participants
from studies.common import PARTICIPANTS

WBDS = list(PARTICIPANTS)  # the study's nine (studies/common.py), checked against the data below


def _rows() -> dict[str, dict[str, str]]:
    text = (files("eom.data.fukuchi2018_wbds") / "wbds_subjects.csv").read_text(encoding="utf-8")
    return {r["subject_id"]: r for r in csv.DictReader(text.splitlines())}


@pytest.mark.parametrize("sid", WBDS)
def test_wbds_file_matches_csv(sid: str) -> None:
    row = _rows()[sid]
    part = load_participant(participant_file(sid))
    sex = {"M": "male", "F": "female"}[row["sex"]]
    assert part.name == sid
    assert part.height_m == float(row["body_height_m"])
    assert part.body_mass_kg == float(row["body_mass_kg"])
    assert part.sex == sex and part.table == f"deleva_{sex}"
    assert part.leg_length_m is None
    p = body_params(part)
    for spec, v in zip(BODY_PARAMS, p):
        assert spec.lower <= v <= spec.upper, spec.name
    d = as_dict(p)
    assert d["m_hat"] + 2 * (d["m_thigh"] + d["m_shank"] + d["m_foot"]) == pytest.approx(part.body_mass_kg)


def test_the_nine_are_the_band_walkers() -> None:
    """Young adults whose comfortable speed lies in the paper's 1.2-1.35 m/s band; six men, three women."""
    rows = _rows()
    band = sorted(s for s, r in rows.items() if r["age_group"] == "young"
                  and 1.2 <= float(r["comfortable_speed_m_per_s"]) <= 1.35)
    assert band == WBDS
    assert [rows[s]["sex"] for s in WBDS].count("F") == 3
    assert set(WBDS) <= set(shipped_participants())


def test_participant_file_names_and_numbers() -> None:
    assert participant_file("WBDS01").name == "WBDS01.toml"
    assert participant_file("WBDS01.toml").name == "WBDS01.toml"
    assert participant_file("1").name == participant_file(1).name == "p01.toml"
    with pytest.raises(FileNotFoundError, match="WBDS01.toml"):
        participant_file("WBDS99")
    with pytest.raises(ValueError):
        participant_file(0)
    with pytest.raises(ValueError):
        participant_file("../p01")
    assert (files("eom.data.fukuchi2018_wbds") / "LICENSE").is_file()
    assert (files("eom.data.fukuchi2018_wbds") / "README.md").is_file()
