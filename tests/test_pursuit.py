"""Channel pursuit (agents.pursuit): its pieces by hand, missions through the decentralization proxy and
the benchmark, claims that keep vehicles apart; the confident channel test (channel_env.onboard)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import channel_env
from agents import POLICIES, make_team, run_episode
from agents import pursuit_belief as pb
from channel_env import grid
from channel_env.onboard import MapGeometry
from channel_env.onboard.autonomy import passable_cells

STRAIGHT = "test-straight"


def make_env(scenario=STRAIGHT, n=2, **cfg):
    cfg.setdefault("estimator", "cell_kalman")
    cfg.setdefault("illegal_action", "raise")  # a scripted policy that picks a masked move is a bug
    return channel_env.parallel_env(scenario=scenario, n_vehicles=n, **cfg)


def geometry(rows=6, cols=5, thr=20.0):
    nav = np.ones((rows, cols), dtype=bool)
    start = np.zeros_like(nav)
    start[0] = True
    goal = np.zeros_like(nav)
    goal[-1] = True
    return MapGeometry((rows, cols), 10.0, nav, start, goal, thr)


# --------------------------------------------------------------------------- cheapest path
def test_cheapest_path_avoids_a_costly_cell_and_counts_every_cell_once():
    g = geometry()
    cost = np.zeros(g.shape)
    cost[:, 2] = 1.0
    cost[3, 1:4] = 50.0  # a wall with a gap at column 0 and 4
    path, total = grid.cheapest_path(cost, g.navigable, g.start_mask, g.goal_mask, step_cost=0.0)
    assert grid.is_valid_path(path, g.navigable, g.start_mask, g.goal_mask)
    assert all(cost[c] < 50 for c in path)  # through a gap, never the wall
    assert total == pytest.approx(sum(cost[c] for c in path))
    # the start cell's own cost counts (it would be free if only edge ends were charged)
    cost2 = np.full(g.shape, 5.0)
    cost2[:, 0] = 0.0
    cost2[0, 0] = 9.0
    path2, total2 = grid.cheapest_path(cost2, g.navigable, g.start_mask, g.goal_mask)
    assert path2[0] != (0, 0) and total2 == pytest.approx(sum(cost2[c] for c in path2))


def test_cheapest_path_zero_costs_is_a_shortest_path_and_errors_are_clear():
    g = geometry()
    path, total = grid.cheapest_path(np.zeros(g.shape), g.navigable, g.start_mask, g.goal_mask, step_cost=1.0)
    ref = grid.shortest_path(g.navigable, g.start_mask, g.goal_mask)
    assert grid.path_length_cells(path) == pytest.approx(grid.path_length_cells(ref)) == pytest.approx(total)
    blocked = g.navigable.copy()
    blocked[2] = False
    assert grid.cheapest_path(np.zeros(g.shape), blocked, g.start_mask, g.goal_mask) is None
    with pytest.raises(ValueError, match=">= 0"):
        grid.cheapest_path(-np.ones(g.shape), g.navigable, g.start_mask, g.goal_mask)
    with pytest.raises(ValueError, match="shape"):
        grid.cheapest_path(np.zeros((2, 2)), g.navigable, g.start_mask, g.goal_mask)


# --------------------------------------------------------------------------- P(deep)
def test_deep_probability_measured_and_extrapolated():
    g = geometry(rows=12, cols=12)
    mean = np.zeros(g.shape)
    var = np.ones(g.shape)
    mean[1:4, 4], var[1:4, 4] = 25.0, 0.01   # measured deep
    mean[8, 1:4], var[8, 1:4] = 8.0, 0.01    # measured shallow
    p, measured = pb.deep_probability(mean, var, g, measured_var=0.5)
    assert measured.sum() == 6
    assert p[2, 4] > 0.999 and p[8, 2] < 1e-6           # the posterior decides measured cells
    assert p[4, 4] > 0.8 and p[0, 4] > 0.8               # next to deep: likely deep (not the zero prior's 0)
    assert p[9, 2] < 0.2 and p[7, 2] < 0.2               # next to shallow: likely shallow
    assert p[11, 11] == pytest.approx(0.5, abs=0.05)     # far from everything: the neutral prior


def test_along_cells_extrapolates_along_the_start_to_goal_axis():
    # one measured deep cell: with along_cells the cells before and after it toward the goal edge
    # (rows, in this geometry) inherit more of its depth than the cells beside it; isotropic otherwise
    g = geometry(rows=12, cols=12)
    mean = np.zeros(g.shape)
    var = np.ones(g.shape)
    mean[5, 5], var[5, 5] = 26.0, 0.01
    iso, _ = pb.deep_probability(mean, var, g, measured_var=0.5)
    p, _ = pb.deep_probability(mean, var, g, measured_var=0.5, along_cells=3.0)
    assert iso[7, 5] == pytest.approx(iso[5, 7])
    assert p[7, 5] > p[5, 7] + 0.05 and p[7, 5] > iso[7, 5] + 0.05
    assert p[5, 7] == pytest.approx(iso[5, 7], abs=0.02)   # across: the same width as before
    assert pb.extrapolation_sigma(g, 1.5, None) == (1.5, 1.5)
    assert pb.extrapolation_sigma(g, 1.5, 3.0) == (3.0, 1.5)
    side = MapGeometry((6, 5), 10.0, g.navigable[:6, :5], np.eye(6, 5, dtype=bool) * 0 + (np.arange(5) == 0),
                       np.zeros((6, 5), dtype=bool) | (np.arange(5) == 4), 20.0)
    assert pb.extrapolation_sigma(side, 1.5, 3.0) == (1.5, 3.0)  # start and goal edges left and right


def test_open_cells_never_confirm_by_extrapolation():
    # A cell next to deep ones has P > confidence by extrapolation, but only a measurement confirms it:
    # counting it as confirmed made every vehicle idle beside an untested channel.
    g = geometry(rows=5, cols=3)
    mean = np.zeros(g.shape)
    var = np.ones(g.shape)
    for r in (0, 1, 3, 4):
        mean[r, 1], var[r, 1] = 30.0, 0.01
    p, measured = pb.deep_probability(mean, var, g, measured_var=0.5, ext_sd_ft=0.5)
    path = [(r, 1) for r in range(5)]
    assert p[2, 1] > 0.95 and not measured[2, 1]
    assert pb.open_cells(path, p, measured, set(), 0.95) == [(2, 1)]
    assert pb.open_cells(path, p, measured, {(2, 1)}, 0.95) == []  # visited, awaiting its epoch


def test_split_is_contiguous_and_sends_each_vehicle_to_its_near_run():
    cells = [(r, 0) for r in range(12)]
    out = pb.split(cells, {"a": (11, 0), "b": (0, 0), "c": (6, 0)})
    assert out["b"] == cells[:4] and out["c"] == cells[4:8] and out["a"] == cells[8:]
    assert pb.split(cells[:1], {"a": (0, 0), "b": (5, 5)}) == {"a": cells[:1], "b": []}


def test_within_horizon_keeps_open_cells_near_data():
    path = [(r, 3) for r in range(12)]
    anchor = [r in (6,) for r in range(12)]
    cells = path[1:]
    # within 2 steps of the start (row 0) or of the anchor (row 6)
    assert pb.within_horizon(path, cells, anchor, 2) == [(1, 3), (2, 3), (4, 3), (5, 3), (6, 3), (7, 3), (8, 3)]
    assert pb.within_horizon(path, cells, [False] * 12, 11) == cells
    assert pb.within_horizon(path, [], anchor, 3) == []


def test_claim_round_trip():
    cells = [(0, 3), (5, 7), (9, 1)]
    data = pb.encode_claim(cells, 123.5, cols=10, n_cells=100)
    assert pb.decode_claim(data, cols=10) == (cells, 123.5)
    assert len(data) < 60


# --------------------------------------------------------------------------- missions
@pytest.mark.parametrize("n", [1, 3])
def test_pursuit_through_the_decentralization_proxy(n):
    """Built through the proxy that raises on ground truth and on other vehicles' views and radios."""
    from tests.test_lawnmower import run_decentralized

    s = run_decentralized(make_env(n=n), "pursuit", seed=3)
    assert s.found and s.valid and not s.timed_out


def test_pursuit_with_a_horizon_splits_only_cells_near_data():
    env = make_env(n=3)
    u = env.unwrapped
    obs, infos = env.reset(seed=2)
    team = make_team(env, POLICIES["pursuit"], np.random.SeedSequence([2, 0x5EED]), horizon_cells=3, sweep=False,
                     open_cost=0.0)  # with open_cost the first candidate may run through visited start cells
    far = 0
    while env.agents:
        obs, _, _, _, infos = env.step(team.actions(obs, infos, u.mission_time_s))
        for p in team.policies.values():
            if p.run and p.candidate_path and p.run[0] in p.candidate_path:
                idx = [p.candidate_path.index(c) for c in p.run if c in p.candidate_path]
                far += max(idx) > 3 and u.mission.t < 41.0  # before the first epoch only the start anchors
    assert u.mission.valid() and not u.mission.truncated
    assert far == 0


def test_two_channels_claims_keep_runs_apart():
    d = np.full((15, 10), 12.0)
    d[:, 2] = 23.0
    d[:, 7] = 23.0
    env = make_env(channel_env.Bathymetry(d, 20.0, name="two-channels"), n=3)
    u = env.unwrapped
    obs, infos = env.reset(seed=1)
    team = make_team(env, POLICIES["pursuit"], np.random.SeedSequence([1, 0x5EED]))
    overlaps = plans = 0
    while env.agents:
        obs, _, _, _, infos = env.step(team.actions(obs, infos, u.mission_time_s))
        runs = [(p.run_epoch_t, set(p.run)) for p in team.policies.values() if p.mode == "pursue"]
        plans += sum(bool(r) for _, r in runs)
        # runs planned on the same map epoch never share a cell
        overlaps += sum(len(a & b) for i, (ta, a) in enumerate(runs) for tb, b in runs[i + 1:] if ta == tb)
    assert u.episode_summary().valid
    assert plans > 0 and overlaps == 0  # a shared run would mean the claims / the split failed
    assert all(p.illegal_fixes == 0 for p in team.policies.values())


def test_pursuit_options_are_checked():
    env = make_env(n=1)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="confidence"):
        make_team(env, POLICIES["pursuit"], np.random.SeedSequence(0), confidence=1.5)
    with pytest.raises(TypeError, match="nope"):
        make_team(env, POLICIES["pursuit"], np.random.SeedSequence(0), nope=1)
    with pytest.raises(ValueError, match="sweep"):
        make_team(env, POLICIES["pursuit"], np.random.SeedSequence(0), sweep="yes")
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="horizon_cells"):
            make_team(env, POLICIES["pursuit"], np.random.SeedSequence(0), horizon_cells=bad)
    for key, bad in (("along_cells", 0.0), ("open_cost", -1.0), ("open_cost", float("nan"))):
        with pytest.raises(ValueError, match=key):
            make_team(env, POLICIES["pursuit"], np.random.SeedSequence(0), **{key: bad})


def test_open_cost_prefers_the_path_through_sounded_cells():
    # Lane 1 is sounded and confirmed deep, lane 2 beside it unsounded below row 1 but extrapolated a
    # little likelier: without open_cost the candidate takes lane 2 (every cell of it to visit), with it
    # the candidate keeps to the sounded lane (nothing left to visit there: no turn-back for a lane switch).
    env = make_env(n=1)
    env.reset(seed=0)
    paths = {}
    for cost in (0.0, 1.0):
        team = make_team(env, POLICIES["pursuit"], np.random.SeedSequence(0), sweep=False, open_cost=cost)
        pol = next(iter(team.policies.values()))
        g = pol.ctx.geometry
        p = np.full(g.shape, 1e-4)
        measured = np.ones(g.shape, dtype=bool)
        p[:, 1], p[:, 2] = 0.96, 0.999
        measured[2:, 2] = False
        pol._belief = lambda p=p, m=measured: (p, m)
        pol._plan(0.0)
        paths[cost] = pol.candidate_path
    assert any(c[1] == 2 and c[0] >= 2 for c in paths[0.0])
    assert all(measured[c] for c in paths[1.0])


def test_pursuit_runs_under_the_benchmark(tmp_path):
    from baselines import benchmark

    args = ["--protocol", "quick", "--scenarios", STRAIGHT, "--policies", "pursuit", "--vehicles", "2",
            "--runs", "1", "--env", "estimator=cell_kalman", "--env", "max_time_s=2000", "--no-progress",
            "--no-profile", "--workers", "1", "--out", str(tmp_path)]
    assert benchmark.main(args) == 0
    with open(tmp_path / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["policy"] for r in rows] == ["pursuit"]
    assert rows[0]["valid"] == "True" and rows[0]["timed_out"] == "False"
    assert "| Pursuit (ours) | 2 | 1 |" in (tmp_path / "report.md").read_text()  # its row in the report


# --------------------------------------------------------------------------- confident channel test
def test_confident_rule_needs_the_margin():
    nav = np.ones((1, 4), dtype=bool)
    mean = np.array([[20.1, 20.1, 23.0, 19.0]])
    var = np.array([[1.0, 0.001, 1.0, 0.001]])
    assert passable_cells(mean, var, nav, 20.0, "mean").tolist() == [[True, True, True, False]]
    # 20.1 - 20 = 0.1 < 1.645 * 1 fails; 0.1 >= 1.645 * 0.032 passes; 3 >= 1.645 passes
    assert passable_cells(mean, var, nav, 20.0, "confident", 0.95).tolist() == [[False, True, True, False]]
    assert passable_cells(mean, var, nav, 20.0, "confident", 0.99).tolist() == [[False, True, True, False]]
    assert passable_cells(mean, np.full((1, 4), 4.0), nav, 20.0, "confident", 0.95).tolist() == \
        [[False, False, False, False]]


def test_confident_channel_test_in_the_env():
    with pytest.raises(ValueError, match="channel_test"):
        make_env(channel_test="strict")
    with pytest.raises(ValueError, match="channel_confidence"):
        make_env(channel_confidence=0.3)
    env = make_env(n=2, channel_test="confident", channel_confidence=0.99)
    r = run_episode(env, "pursuit", seed=0)
    assert r.found and r.valid
    view = env.unwrapped.onboard(env.unwrapped.episode_summary().found_by)  # the finder's own belief
    ok = passable_cells(view.mean, view.var, view.geometry.navigable, view.geometry.threshold_ft, "confident", 0.99)
    assert all(ok[c] for c in r.channel)  # every declared cell passed the confident rule
