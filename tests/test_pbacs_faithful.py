"""PBACS's path following forms (``follow``) and the two rules Algorithm 1 leaves open (agents.pbacs)."""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from agents import channel_paths as pp
from agents import make_team, run_episode
from agents import pbacs_bidding as bid
from agents.pbacs import PBACSPolicy


def _policy(n=2, **options):
    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=n, estimator="cell_kalman")
    env.reset(seed=0)
    return make_team(env, PBACSPolicy, np.random.SeedSequence(0), **options).policies["usv_0"]


def _path(p, col=3):
    return pp.to_flat([(r, col) for r in range(15)], p.cols)


@pytest.mark.parametrize("follow", ["extended", "paper"])
def test_follow_forms_on_explored_cells(follow, monkeypatch):
    p = _policy(follow=follow)
    # every cell counts as explored: s_th above the prior variance
    s_th = 2.0 * float(np.max(p.view.var))
    monkeypatch.setattr(p, "obstacles", lambda before_t=None: (np.zeros((15, 10), bool), s_th))
    p._enter(_path(p))
    cells = [(r, 3) for r in range(15)]
    if follow == "extended":  # explored cells are skipped: nothing left to drive
        assert p.follower.done
    else:  # Algorithm 1: the won path end to end, every cell, one at a time
        assert sorted(p.follower.remaining) == cells and p.follower.lookahead == 1


def test_bad_options_are_named():
    with pytest.raises(ValueError, match="follow"):
        _policy(follow="loose")
    with pytest.raises(ValueError, match="tie_break"):
        _policy(tie_break="left")
    with pytest.raises(ValueError, match="lookahead"):
        _policy(lookahead=0)


def _lose_last_round(p, current, proposed):
    """State after p proposed ``proposed`` in its last round and a teammate holds that path."""
    p.current = current
    p.mode = "path"
    p._bidding, p._round = True, p.max_rounds
    p.proposal = bid.Proposal(0, proposed, 5.0, proposed == p.held_path, p.epoch, p._round - 1, 0.0)
    p.book.add(bid.Proposal(1, proposed, 1.0, True, p.epoch, 0, 0.0), p.epoch)  # usv_1 holds it
    p._round_step(100.0)


def test_a_vehicle_stops_following_a_path_it_no_longer_claims():
    p = _policy()
    cur, other = _path(p, 3), _path(p, 6)
    p._enter(cur)
    p.held_path = None  # it proposed `other`, giving up the claim on `cur`
    _lose_last_round(p, cur, other)
    assert p.events[-1][1] == "gave_up" or p.events[-2][1] == "gave_up"
    # would break if it kept driving `cur` unclaimed (a teammate could win `cur` meanwhile)
    assert p.current is None and p.follower is None and p.mode == "survey"


def test_a_claimed_path_is_kept_when_the_rounds_end():
    p = _policy()
    cur = _path(p, 3)
    p._enter(cur)
    p.held_path = cur
    follower = p.follower
    p.proposal = None
    p.current, p._bidding, p._round = cur, True, p.max_rounds
    p._round_step(100.0)
    assert p.current == cur and p.follower is follower and p.mode == "path"


def test_a_finished_path_won_again_is_driven_again_an_unfinished_one_is_not_restarted():
    p = _policy()
    cur = _path(p, 3)
    p._enter(cur)
    p.current = p.held_path = cur
    first = p.follower
    p.proposal = bid.Proposal(0, cur, 2.0, True, p.epoch, 0, 0.0)
    p._on_win(10.0)
    assert p.follower is first  # in progress: not restarted (Algorithm 1's p_prop != p_curr guard)
    first.legs = []  # driven to the end; the vehicle surveys
    p.mode = "survey"
    p.proposal = bid.Proposal(0, cur, 2.0, True, p.epoch, 0, 0.0)
    p._on_win(20.0)
    # would break if the finished path were only re-claimed and not driven (nobody else may take it)
    assert p.mode == "path" and p.follower is not first and not p.follower.done


@pytest.mark.parametrize("options", [{"follow": "paper"}, {"tie_break": "seeded"}])
def test_missions_with_each_form(options):
    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=2, estimator="cell_kalman",
                                   move_model="waypoint")
    a = run_episode(env, "pbacs", seed=1, **options)
    b = run_episode(env, "pbacs", seed=1, **options)
    assert a.found and a.valid and a.mission_time_s == b.mission_time_s  # same seed, same mission
