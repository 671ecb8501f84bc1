"""PBACS (agents.pbacs): missions on test-straight and small random maps, and its pieces by hand."""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from agents import POLICIES, make_team, run_episode
from agents import channel_paths as pp
from agents import pbacs_bidding as bid
from agents.pbacs import PBACSPolicy
from channel_env.onboard import MapGeometry

STRAIGHT = "test-straight"


def make_env(scenario=STRAIGHT, n=3, **cfg):
    cfg.setdefault("estimator", "cell_kalman")
    cfg.setdefault("illegal_action", "raise")  # a scripted policy that picks a masked move is a bug
    return channel_env.parallel_env(scenario=scenario, n_vehicles=n, **cfg)


def run_team(env, seed=0, **options):
    """A manual mission loop: the team, and each step's held paths (vehicle -> flat cells or None)."""
    u = env.unwrapped
    assert u.config["illegal_action"] == "raise", "build the env with illegal_action='raise'"
    obs, infos = env.reset(seed=seed)
    team = make_team(env, POLICIES["pbacs"], np.random.SeedSequence([seed, 0x5EED]), **options)
    held = []
    while env.agents:
        obs, _, _, _, infos = env.step(team.actions(obs, infos, u.mission_time_s))
        held.append({a: p.held_path for a, p in team.policies.items()})
    return team, held


def two_channel_map():
    d = np.full((15, 10), 12.0)
    d[:, 2] = 23.0
    d[:, 7] = 23.0
    return channel_env.Bathymetry(d, 20.0, name="two-channels")


# --------------------------------------------------------------------------- missions
@pytest.mark.parametrize("n", [1, 3])
def test_finds_the_straight_channel(n):
    r = run_episode(make_env(n=n), "pbacs", seed=0)
    assert r.found and r.valid and not r.timed_out


@pytest.mark.parametrize("scenario", [STRAIGHT, "two"])
def test_no_two_vehicles_hold_the_same_path(scenario):
    env = make_env(two_channel_map() if scenario == "two" else scenario, n=3)
    team, held = run_team(env, seed=1)
    assert env.unwrapped.episode_summary().valid
    for step in held:
        paths = [p for p in step.values() if p is not None]
        assert len(paths) == len(set(paths))
    assert any(p is not None for step in held for p in step.values())
    assert all(p.illegal_fixes == 0 for p in team.policies.values())


def test_conflicts_resolved_without_shared_paths_on_a_random_map():
    env = make_env("random:7", n=3, max_time_s=800.0)
    team, held = run_team(env, seed=0)
    assert env.unwrapped.episode_summary().valid
    assert any(e[1] == "lost" for p in team.policies.values() for e in p.events)  # bidding was exercised
    for step in held:
        paths = [p for p in step.values() if p is not None]
        assert len(paths) == len(set(paths))


def test_links_cut_each_vehicle_finishes_alone():
    env = make_env(n=3, comms_range_m=0.0)
    team, _ = run_team(env, seed=0)
    s = env.unwrapped.episode_summary()
    assert s.found and s.valid
    for p in team.policies.values():
        assert not p.book.latest  # heard nobody
        kinds = [e[1] for e in p.events]
        assert "swept" in kinds and "won" in kinds  # bid alone and won its own path


@pytest.mark.parametrize("seed", [1, 2, 5])
def test_random_maps_no_crash_no_illegal_move(seed):
    for n in (1, 3):
        env = make_env(f"random:{seed}", n=n, max_time_s=400.0)
        team, held = run_team(env, seed=seed)
        # the mission ran to its end (a channel, or exactly the 400 s limit), every step recorded, every
        # move legal (the env was built with illegal_action="raise") and no policy-side fix needed
        s = env.unwrapped.episode_summary()
        assert s.found or s.mission_time_s == pytest.approx(400.0)
        assert len(held) > 10
        assert all(p.illegal_fixes == 0 for p in team.policies.values())


def test_hysteresis_vertices_option_runs():
    r = run_episode(make_env(n=2), "pbacs", seed=3, hysteresis="vertices", release_after_windows=1)
    assert r.found and r.valid
    with pytest.raises(ValueError):
        run_episode(make_env(n=1), "pbacs", seed=0, hysteresis="bogus")


# --------------------------------------------------------------------------- pieces
def geometry(rows=15, cols=10):
    nav = np.ones((rows, cols), bool)
    start = np.zeros_like(nav)
    start[0] = True
    goal = np.zeros_like(nav)
    goal[-1] = True
    return MapGeometry((rows, cols), 20.0, nav, start, goal, 20.0)


def test_sweep_lines_for_1_to_4_vehicles():
    g = geometry()
    rows_of = lambda n: [sorted({r for r, _ in line}) for line in pp.sweep_lines(g, n)]  # noqa: E731
    assert rows_of(1) == [[0]]
    assert rows_of(2) == [[0], [14]]
    assert rows_of(3) == [[0], [14], [7]]
    assert rows_of(4) == [[0], [14], [5], [9]]
    for line in pp.sweep_lines(g, 4):
        assert [c for _, c in line] == list(range(10))


def test_obstacle_map_and_variance_threshold():
    g = geometry(6, 8)
    mean = np.full((6, 8), 25.0)
    var = np.full((6, 8), 10.0)
    var[0, 0] = 1.0                   # s_min
    var[5, 7] = 101.0                 # s_max
    mean[2, 3], var[2, 3] = 12.0, 2.0  # shallow and certain: obstacle
    mean[2, 4], var[2, 4] = 12.0, 50.0  # shallow but uncertain: free
    mean[3, 3], var[3, 3] = 12.0, 34.0  # at s_th exactly: not below, free
    obst, s_th = pp.obstacle_map(mean, var, g, other_paths=[(4 * 8 + 1, 4 * 8 + 2)])
    assert s_th == pytest.approx(1.0 + 0.33 * 100.0)
    expect = np.zeros((6, 8), bool)
    expect[2, 3] = True
    expect[0, [0, 1, 6, 7]] = True    # the two end cells at each side of the start edge
    expect[5, [0, 1, 6, 7]] = True    # ... and of the goal edge
    expect[4, [1, 2]] = True          # a teammate's path
    assert (obst == expect).all()
    path = pp.candidate_path(obst, g)
    assert path[0][0] == 0 and path[-1][0] == 5 and not pp.crosses(path, obst)


def test_direction_rule():
    path = [(r, 3) for r in range(10)]
    var = np.full((10, 8), 0.1)
    s_th = 1.0
    var[9, 3] = 5.0                                   # goal end unexplored
    assert pp.choose_direction(path, 4, var, s_th) == 1
    var[9, 3], var[0, 3] = 0.1, 5.0                   # start end unexplored
    assert pp.choose_direction(path, 4, var, s_th) == -1
    var[0, 3] = 0.1                                   # both explored: discounted variance
    var[3, 3] = 0.9                                   # next cell backward: 0.9 + 0.1 (0.5 + 0.25 + ...)
    var[6, 3] = 1.0                                   # two cells ahead: discounted by 0.5
    back = pp.discounted_variance(path, 4, -1, var)
    fwd = pp.discounted_variance(path, 4, 1, var)
    assert back == pytest.approx(0.9 + 0.1 * (0.5 + 0.25 + 0.125))
    assert fwd == pytest.approx(0.1 + 1.0 * 0.5 + 0.1 * (0.25 + 0.125 + 0.0625))
    assert pp.choose_direction(path, 4, var, s_th) == (1 if fwd > back else -1) == -1
    legs = pp.traversal(path, 4, -1)
    assert legs == [path[:5][::-1], path[5:]]


def test_cost_is_distance_to_nearest_segment():
    path = [(0, 0), (1, 1), (2, 1), (3, 1)]
    assert pp.path_cost((2, 4), path, 20.0) == pytest.approx(60.0)
    assert pp.path_cost((0, 1), path, 1.0) == pytest.approx(np.sqrt(0.5))
    assert pp.closest_vertex((2, 4), path) == 2
    assert pp.polyline_length(path) == pytest.approx(2 + np.sqrt(2))
    assert pp.n_vertices(path) == 3


def test_bidding_conflict_goes_to_the_lower_cost():
    P = (3, 13, 23)
    me = bid.Proposal(1, P, 40.0, False)
    assert not bid.wins(me, [bid.Proposal(0, P, 20.0, False)])        # lower cost wins
    assert bid.wins(me, [bid.Proposal(2, P, 60.0, False)])
    assert bid.wins(me, [bid.Proposal(0, (4, 14, 24), 1.0, False)])  # a different path: no conflict
    assert bid.wins(me, [bid.Proposal(2, P, 40.0, False)])            # tie: lower index
    assert not bid.wins(me, [bid.Proposal(0, P, 40.0, False)])
    assert not bid.wins(me, [bid.Proposal(2, P, 99.0, True)])         # first proposal of a held path
    assert bid.wins(bid.Proposal(1, P, 40.0, True), [bid.Proposal(0, P, 1.0, False)])
    assert not bid.wins(bid.Proposal(1, P, 40.0, True), [bid.Proposal(0, P, 1.0, True)])
    assert not bid.wins(bid.Proposal(1, (), 0.0, False), [])


def test_message_roundtrip_is_small():
    raw = bid.encode(list(range(15)), 12.5, 7, 3, True, 150)
    assert len(raw) < 120
    p = bid.decode(raw, 2, 5.0)
    assert p.path == tuple(range(15)) and p.cost == 12.5 and p.held and p.epoch == 7 and p.round == 3


def test_silent_owner_is_released():
    book = bid.ProposalBook(release_after_windows=2)
    book.add(bid.Proposal(1, (5, 15, 25), 3.0, True, t_sent=1.0), window=1)
    assert book.obstacle_paths() == [(5, 15, 25)]
    assert book.release_silent(3) == []          # silent for one window
    assert book.release_silent(4) == [1]         # silent for two windows: released
    assert book.obstacle_paths() == [] and book.released == [(1, (5, 15, 25))]

    env = make_env(n=2)
    env.reset(seed=0)
    team = make_team(env, PBACSPolicy, np.random.SeedSequence(0), release_after_windows=1)
    p = team.policies["usv_0"]
    p.book.add(bid.Proposal(1, (4, 14, 24), 3.0, True, t_sent=0.0), window=p.epoch)
    assert p.obstacles()[0].reshape(-1)[14]
    p._new_epoch(0.0)
    assert p.obstacles()[0].reshape(-1)[14]      # heard in the window before: kept
    p._new_epoch(0.0)
    assert not p.obstacles()[0].reshape(-1)[14]  # one silent window: released
    assert ("released" in [e[1] for e in p.events])


def test_hysteresis_rule():
    env = make_env(n=1)
    env.reset(seed=0)
    p = make_team(env, PBACSPolicy, np.random.SeedSequence(0)).policies["usv_0"]
    cols = p.cols
    straight = pp.to_flat([(r, 3) for r in range(15)], cols)
    bent = pp.to_flat([(r, 3) for r in range(7)] + [(7, 4)] + [(r, 3) for r in range(8, 15)], cols)
    free = np.zeros((15, 10), bool)
    p.current = straight
    for _ in range(5):
        assert p._hysteresis(bent, free) == straight       # longer new path: keep
    assert p._hysteresis(bent, free) == bent               # kept 5 times: switch
    p.current, p.keeps = bent, 0
    assert p._hysteresis(straight, free) == straight       # shorter: switch
    blocked = free.copy()
    blocked[5, 3] = True
    p.current, p.keeps = straight, 0
    assert p._hysteresis(bent, blocked) == bent            # current crosses an obstacle: switch


def test_follower_moves_are_legal_and_cover_the_path():
    g = geometry()
    from channel_env.kinematics import MoveTable

    moves = MoveTable(g.navigable)
    planner = pp.RoutePlanner(moves)
    path = [(r, 6) for r in range(15)]
    f = pp.Follower(planner, pp.traversal(path, 7, 1))
    r, c, h = 7, 2, 0
    seen = {(r, c)}
    for _ in range(200):
        a = f.action(r, c, h)
        if a is None:
            break
        assert moves.mask[r, c, h, a]
        r, c, h = moves.apply(r, c, h, a)
        seen.add((r, c))
    assert f.done and set(path) <= seen


@pytest.mark.parametrize("n", [1, 3])
def test_pbacs_through_the_decentralization_proxy(n):
    """Built through the proxy that raises on ground truth and on other vehicles' views and radios, the
    PBACS team (sweep, bidding over the radio, path following, MDP fallback) still finds the channel."""
    from tests.test_lawnmower import run_decentralized
    s = run_decentralized(make_env(n=n), "pbacs", seed=3)
    assert s.found and s.valid
