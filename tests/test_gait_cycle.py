"""The gait cycle of Endo & Herr's Fig. 2 in a walk: the shipped nominal set walks 20 s in the
speed band on the nominal body (participant 1's own walker on its body), keeps walking at half
the step and for longer, and the paper's mechanisms are active (state machines once per stride,
soleus driven by force feedback rising in late stance, hip ligament in late stance, ankle
push-off) with the stance shape of the paper and of human walking (soleus force peak, knee
flexion in loading response, stance fraction), for both shipped walkers."""

import numpy as np
import pytest

from neuromech import mechanisms, metrics
from neuromech.params import nominal_params
from neuromech.runner import simulate
from neuromech.walker import SimConfig

BAND = (1.2, 1.35)


def _speed(res) -> float:
    """Average forward speed (m/s) over the second half of the run."""
    return metrics.speed_after(res, res.t[len(res.t) // 2])


def _steady(res, t_from: float = 5.0):
    return mechanisms.after(res, t_from)


def test_nominal_set_walks_20_s_in_the_speed_band(nominal_walk):
    res = nominal_walk
    assert res.status == "completed", f"{res.status} at {res.t_end:.2f} s: {res.cause}"
    assert BAND[0] <= _speed(res) <= BAND[1]


def test_nominal_set_keeps_walking_at_half_the_step():
    res = simulate(nominal_params(), 20.0, SimConfig(dt=2.5e-4, substeps=20))
    assert res.status == "completed", f"{res.status} at {res.t_end:.2f} s: {res.cause}"
    assert BAND[0] - 0.05 <= _speed(res) <= BAND[1] + 0.05


@pytest.mark.slow
def test_nominal_set_keeps_walking_for_60_s():
    res = simulate(nominal_params(), 60.0)
    assert res.status == "completed", f"{res.status} at {res.t_end:.2f} s: {res.cause}"


def _p01_params() -> np.ndarray:
    from pathlib import Path

    from eom.participant import body_params, load_participant, participant_file
    from neuromech.inputs import load_params

    path = Path(__file__).resolve().parent.parent / "results" / "p01" / "walker.json"
    return load_params(path, body_params(load_participant(participant_file(1))))


@pytest.fixture(scope="module")
def p01_walk():
    """Participant 1's shipped walker on its body, 20 s at the default step."""
    return simulate(_p01_params(), 20.0)


@pytest.fixture(params=["nominal", "p01"])
def walk(request, nominal_walk, p01_walk):
    """Each shipped walker's 20-s walk (the nominal set; participant 1's set)."""
    return {"nominal": nominal_walk, "p01": p01_walk}[request.param]


@pytest.mark.parametrize("leg", ["r", "l"])
def test_each_state_machine_runs_its_fig2_cycle_once_per_stride(walk, leg):
    h = _steady(walk)
    n = len(mechanisms.heel_strikes(h, leg)) - 1
    assert n >= 8  # 15 s of steady walking
    spurious = mechanisms.spurious_strides(h, leg)
    assert spurious["ankle"] == 0 and spurious["hip"] == 0, spurious
    # the knee: at most one stride in ten lands before maximum swing extension (the heel
    # strike's safety transition), none with any other deviation from 1 -> 2 -> 3 -> 4 -> 1
    seqs = mechanisms.stride_sequences(h, leg)["knee"]
    assert all(s in ((1, 2, 3, 4, 1), (1, 2, 3, 4)) for s in seqs), seqs
    assert spurious["knee"] <= n // 10, seqs


@pytest.mark.parametrize("leg", ["r", "l"])
def test_soleus_is_driven_by_force_feedback_small_before_30_percent(walk, leg):
    sol = mechanisms.soleus_feedback(_steady(walk), leg)
    # the paper: force feedback dominant, length feedback ~0, the normalised force near zero
    # before 30 % of the cycle
    assert sol["force_fb_share"] >= 0.5 and sol["length_fb_mean"] < 0.05, sol
    assert sol["force_mean_before_30pct"] < 0.1, sol


@pytest.mark.parametrize("leg", ["r", "l"])
def test_soleus_force_peaks_in_late_stance_at_the_papers_magnitude(walk, leg):
    sol = mechanisms.soleus_feedback(_steady(walk), leg)
    # the paper (Section III-D): the normalised force feedback peaks at 0.65 at 50 % of the cycle
    assert 0.45 <= sol["force_peak"] <= 0.95 and 40.0 <= sol["force_peak_pct"] <= 60.0, sol


@pytest.mark.parametrize("leg", ["r", "l"])
def test_knee_flexes_in_loading_response_and_loads_the_knee_extensor(walk, leg):
    kn = mechanisms.stance_knee(_steady(walk), leg)
    # Winter 1991: ~15 deg of flexion after heel strike, taken by the vasti (here the KE clutch)
    assert kn["flexion_deg"] >= 8.0 and kn["ke_force_peak_N"] >= 200.0, kn
    assert kn["min_stance_deg"] >= -3.0, kn  # no mid-stance hyperextension


@pytest.mark.parametrize("leg", ["r", "l"])
def test_stance_lasts_about_60_percent_of_the_cycle(walk, leg):
    # Perry 1992: ~61 % at self-selected speed
    assert 0.56 <= mechanisms.stance_fraction(_steady(walk), leg) <= 0.66


@pytest.mark.parametrize("leg", ["r", "l"])
def test_hip_ligament_engages_in_late_stance(walk, leg):
    lig = mechanisms.ligament_engagement(_steady(walk), leg)
    assert lig["first_pct"] is not None and 30.0 <= lig["first_pct"] <= 65.0, lig


@pytest.mark.parametrize("leg", ["r", "l"])
def test_ankle_pushes_off(walk, leg):
    po = mechanisms.push_off(_steady(walk), leg)
    assert po["plantarflexion_rad"] >= np.radians(6.0), po
    assert po["positive_work_J"] > 2.0, po


@pytest.mark.parametrize("dt", [5e-4, 2.5e-4, 1e-4])
def test_participant_1_walker_walks_20_s_in_the_band_at_three_steps(dt):
    res = simulate(_p01_params(), 20.0, SimConfig(dt=dt, substeps=round(5e-3 / dt)))
    assert res.status == "completed", f"{res.status} at {res.t_end:.2f} s: {res.cause}"
    assert BAND[0] <= _speed(res) <= BAND[1]


def test_shipped_walkers_score_near_zero_on_the_mechanism_penalty(walk):
    # the search's own measure (neuromech.mechanisms), over the second half of the walk
    assert mechanisms.mechanism_penalty(walk, walk.t[len(walk.t) // 2]) <= 0.1


def test_shipped_walkers_score_near_zero_on_the_shape_penalty_without_the_stride_term(walk):
    t_half = walk.t[len(walk.t) // 2]
    assert mechanisms.shape_penalty(walk, t_half, stride_s=None) <= 0.1
