"""Bad input at every entry point gets an error naming the problem ."""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from agents import pbacs_bidding as bid
from channel_env.onboard import codec, payloads
from tests.conftest import make_env, straight_map


# ----------------------------------------------------------------- env construction
def test_unknown_estimator_and_fusion_options_fail_at_construction():
    with pytest.raises(ValueError, match=r"estimator_options.*'bogus'.*ExactGP"):
        channel_env.parallel_env(estimator="exact_gp", estimator_options={"bogus": 1})
    with pytest.raises(ValueError, match=r"fusion_options.*'q2'.*did you mean 'q'"):
        channel_env.parallel_env(fusion_options={"q2": 1})
    with pytest.raises(ValueError, match="set by the env"):
        channel_env.parallel_env(estimator_options={"rng": 1})
    # the default fusion of cell_kalman is share_soundings: its own option names are the ones checked
    make_env(estimator="cell_kalman", fusion_options={"share_period_s": 20.0})
    with pytest.raises(ValueError, match="ShareSoundings|share_soundings|fusion_options"):
        make_env(estimator="cell_kalman", fusion_options={"round_period_s": 20.0})


@pytest.mark.parametrize("thr, match", [(1e6, "deepest navigable cell"), (0.0, "> 0"), (-3.0, "> 0"),
                                        (float("nan"), "finite")])
def test_threshold_must_leave_a_channel_possible(thr, match):
    with pytest.raises(ValueError, match=match):
        make_env(threshold_ft=thr)


def test_threshold_up_to_the_deepest_cell_is_accepted():
    bathy = straight_map(depth=23.0)
    env = make_env(bathy, threshold_ft=23.0)  # the deepest cell itself: a channel of exactly 23 ft counts
    env.reset(seed=0)
    assert env.unwrapped.episode_summary().threshold_ft == 23.0
    with pytest.raises(ValueError, match=r"23\.00 ft.*0 < threshold_ft <= 23\.00"):
        make_env(bathy, threshold_ft=23.5)


def test_more_vehicles_than_start_cells_is_an_error_unless_placed():
    d = np.full((8, 6), 23.0)
    d[0, :] = np.nan
    d[0, 2:4] = 23.0  # two start cells
    bathy = channel_env.Bathymetry(d, 20.0, name="two-starts")
    env = make_env(bathy, n_vehicles=3)
    with pytest.raises(ValueError, match="only 2 start cell"):
        env.reset(seed=0)
    obs, _ = env.reset(seed=0, options={"start_poses": [(0, 2, 4), (0, 3, 4), (1, 2, 4)]})
    assert len(obs) == 3
    env2 = make_env(bathy, n_vehicles=2)
    env2.reset(seed=0)
    poses = env2.unwrapped.episode_summary().poses
    assert len({(r, c) for r, c, _ in poses}) == 2  # distinct cells, not stacked


# ----------------------------------------------------------------- actions
# Non-integer actions (1.0, np.float64, 1-d arrays, np.bool_, complex): test_env_dynamics.py's
# test_action_outside_the_space_raises, one test for every value outside the space.


def test_zero_d_integer_arrays_are_actions():
    # Discrete(3).contains(np.array(1)) is True, so the env takes it too
    env = make_env(n_vehicles=1)
    obs, _ = env.reset(seed=0)
    assert env.action_space("usv_0").contains(np.array(1))
    env.step({"usv_0": np.array(1)})


# ----------------------------------------------------------------- radio messages
def test_garbled_proposals_are_codec_errors_not_crashes():
    good = bid.encode((1, 2, 3), 4.0, 1, 0, False, 100)
    assert bid.decode(good, 1, 0.0, 100).path == (1, 2, 3)
    with pytest.raises(codec.CodecError, match="lacks field"):
        bid.decode(payloads.pack({"path": np.array([1])}), 1)
    with pytest.raises(codec.CodecError, match="outside the map"):
        bid.decode(bid.encode((1, 2, 300), 4.0, 1, 0, False, 1000), 1, 0.0, 100)
    with pytest.raises(codec.CodecError):
        bid.decode(b"\x00\x01garbage", 1)


def test_a_garbled_pbacs_message_is_counted_and_the_mission_goes_on():
    from agents import POLICIES, make_team

    env = make_env(n_vehicles=2, illegal_action="raise")
    u = env.unwrapped
    obs, infos = env.reset(seed=0)
    team = make_team(env, POLICIES["pbacs"], np.random.SeedSequence([0, 1]))
    u.radio("usv_1").send(b"not a proposal", bid.TOPIC)
    u.radio("usv_1").send(payloads.pack({"path": np.array([10**6])}), bid.TOPIC)
    while env.agents:
        obs, _, _, _, infos = env.step(team.actions(obs, infos, u.mission_time_s))
    assert team.policies["usv_0"].garbled == 2
    assert u.episode_summary().valid


def test_garbled_wire_chunks_are_counted():
    env = make_env(n_vehicles=2)
    env.reset(seed=0)
    r = env.unwrapped.radio("usv_0")
    chunk = codec.encode("usv_1", "x", b"payload", 0)[0]
    for bad in (chunk[:-3] + "###", "CE1|usv_1", "", "\x00" * 20, chunk.replace("CE1", "CE9")):
        r.feed_raw(bad, 0.0)
    assert r.receive("x") == [] and r.counts["garbled"] == 5


# ----------------------------------------------------------------- loaders
def test_a_ragged_depth_grid_is_a_clear_error():
    with pytest.raises(channel_env.BathymetryError, match="not a rectangular array"):
        channel_env.load_bathymetry([[1.0, 2.0], [3.0]], cell_size_m=10.0)
