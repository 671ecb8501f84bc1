"""The one route search over (cell, heading) states, against a brute force over action sequences."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from channel_env.grid import HEADING_STEP
from channel_env.kinematics import MoveTable
from channel_env.routes import RouteGraph

K = 6  # brute force: every action sequence of up to K moves (each move costs >= 1 cell)


def small_masks():
    rng = np.random.default_rng(7)
    out = [np.ones((3, 4), bool), np.ones((4, 3), bool)]
    while len(out) < 5:
        m = rng.random((4, 5)) > 0.25
        mt = MoveTable(m)
        if (mt.mask[m].sum(axis=-1) > 0).all():  # every navigable pose can move
            out.append(m)
    return out


def brute_force(moves, start):
    """{state: least cost} over every action sequence of up to K moves from ``start`` (r, c, h)."""
    rows, cols = moves.shape
    best = {start: 0.0}
    for n in range(1, K + 1):
        for seq in itertools.product(range(3), repeat=n):
            r, c, h = start
            cost = 0.0
            for a in seq:
                if not moves.mask[r, c, h, a]:
                    break
                r, c, h = moves.apply(r, c, h, a)
                cost += HEADING_STEP[h]
            else:
                if cost < best.get((r, c, h), np.inf):
                    best[(r, c, h)] = cost
    return best


@pytest.mark.parametrize("k", range(5))
def test_search_matches_brute_force(k):
    # Breaks if a move, its length, a forced turn or the state numbering of the graph is wrong, or if
    # a search (forward, backward, route extraction) returns anything but the least cost.
    nav = small_masks()[k]
    moves = MoveTable(nav)
    g = RouteGraph(moves)
    rng = np.random.default_rng(k)
    poses = [(r, c, h) for r, c in np.argwhere(nav) for h in range(8) if moves.mask[r, c, h].any()]
    for i in rng.choice(len(poses), size=4, replace=False):
        start = tuple(int(v) for v in poses[i])
        want = brute_force(moves, start)
        dist = g.distances_from([g.state(*start)])[0]
        for s in range(g.n):
            got = dist[s]
            bf = want.get(g.pose(s), np.inf)
            if got <= K - 1e-9 or bf <= K:  # within the brute force's horizon both are exact
                assert got == pytest.approx(bf), (start, g.pose(s))
        # cost_to_go is the same search backwards: distance from start to a goal set
        goals = rng.choice(g.n, size=3, replace=False)
        offsets = rng.random(3)
        ctg = g.cost_to_go(goals, offsets)
        bf_ctg = min(want.get(g.pose(s), np.inf) + o for s, o in zip(goals, offsets))
        if bf_ctg <= K:
            assert ctg[g.state(*start)] == pytest.approx(bf_ctg)
        # route: replaying its actions reaches a goal, at the least route + extra
        got = g.route(g.state(*start), goals, offsets)
        bf_route = min((want.get(g.pose(s), np.inf) + o for s, o in zip(goals, offsets)
                        if s != g.state(*start)), default=np.inf)
        if bf_route <= K:
            acts, cost = got
            assert cost == pytest.approx(bf_route)
            pose, length = start, 0.0
            for a in acts:
                pose = moves.apply(*pose, a)
                length += HEADING_STEP[pose[2]]
            end = g.state(*pose)
            assert end in set(goals.tolist())
            assert length + offsets[list(goals).index(end)] == pytest.approx(bf_route)


def test_best_action_follows_cost_to_go_to_the_goal():
    nav = np.ones((5, 5), bool)
    moves = MoveTable(nav)
    g = RouteGraph.for_moves(moves)
    assert RouteGraph.for_moves(moves) is g  # shared per MoveTable
    goal = g.cell_states((4, 4))
    ctg = g.cost_to_go(goal)
    pose, total = (0, 0, 4), 0.0
    for _ in range(30):
        if g.state(*pose) in set(goal.tolist()):
            break
        a, cost = g.best_action(*pose, ctg)
        pose = moves.apply(*pose, a)
        total += HEADING_STEP[pose[2]]
    assert pose[:2] == (4, 4)
    assert total == pytest.approx(ctg[g.state(0, 0, 4)])


def test_route_edge_cases():
    moves = MoveTable(np.ones((3, 3), bool))
    g = RouteGraph(moves)
    s = g.state(1, 1, 0)
    assert g.route(s, [s]) is None  # the start is never a goal: a route has at least one move
    with pytest.raises(ValueError, match=">= 0"):
        g.route(s, [g.state(0, 1, 0)], [-1.0])
    with pytest.raises(ValueError, match="not one move"):
        g.action_to(s, g.state(2, 2, 0))
    # first_limit too small for the goal: the search widens and stays exact
    far = g.route(g.state(0, 0, 4), g.cell_states((2, 2)), first_limit=0.5)
    assert far is not None and far[1] == pytest.approx(2 * np.sqrt(2))  # ahead-left to (1, 1), ahead
    assert far[0] == [0, 1]


def test_path_length_and_validity_share_the_step_rule():
    from channel_env import grid

    assert grid.path_length_cells([(0, 0), (1, 1), (1, 2)]) == pytest.approx(1 + np.sqrt(2))
    assert grid.path_length_cells([(3, 3)]) == 0.0
    for bad in ([(0, 0), (2, 0)], [(0, 0), (0, 0)], [(0, 0), (1, 1), (3, 2)]):
        with pytest.raises(ValueError, match="not between 8-neighbouring cells"):
            grid.path_length_cells(bad)  # it used to measure [(0, 0), (2, 0)] as 1.414
        nav = np.ones((4, 4), bool)
        assert not grid.is_valid_path(bad, nav, nav, nav)
    # the diagonal rule: both end cells navigable is enough (the corner cells may be no-data)
    nav = np.array([[1, 0], [0, 1]], bool)
    ok = grid.neighbour_masks(nav)
    assert ok[3][0, 0] and ok[7][1, 1] and not ok[2][0, 0] and not ok[4][0, 0]
    assert grid.is_valid_path([(0, 0), (1, 1)], nav, nav, nav)


def _random_graph(table: str, seed: int, shape: tuple[int, int]):
    """A random 80 %-navigable grid's route graph, heading or waypoint moves: ``(rng, nav, graph)``."""
    from channel_env.kinematics import WaypointMoveTable

    rng = np.random.default_rng(seed)
    nav = rng.random(shape) > 0.2
    moves = MoveTable(nav) if table == "heading" else WaypointMoveTable(nav, cell_time_s=2.0)
    return rng, nav, RouteGraph(moves)


@pytest.mark.parametrize("table", ["heading", "waypoint"])
def test_cost_to_go_within_a_limit_gives_the_unlimited_costs_cut_at_it(table):
    # Breaks if the search stops before the limit (costs inside it missed or longer) or keeps states
    # beyond it.
    from scipy.sparse.csgraph import dijkstra

    rng, nav, g = _random_graph(table, 3, (40, 36))
    for cells, limit in ((((5, 7), (6, 9), (8, 8)), 7.5), (((30, 30),), 4.0), (((20, 2), (21, 3)), 9.0)):
        goals = np.concatenate([g.cell_states(c) for c in cells])
        offsets = rng.random(goals.size) * 2
        got = g.cost_to_go(goals, offsets, limit)
        # the whole graph, searched without a limit, then cut at it
        want = np.full(g.n, np.inf)
        for gi, o in zip(goals, offsets):
            d = dijkstra(g._forward.T.tocsr(), directed=True, indices=int(gi)) + o
            want = np.minimum(want, d)
        want[want + g.EPS > limit] = np.inf
        assert np.array_equal(np.isinf(got), np.isinf(want))
        fin = np.isfinite(want)
        assert fin.sum() > 50
        np.testing.assert_allclose(got[fin], want[fin], rtol=0, atol=1e-9)


def test_route_cost_and_follower_by_deepening_limits_equal_the_unlimited_search():
    # Breaks if a deepening level accepts an answer beyond its limit (a route the unlimited search beats)
    # or if route_cost returns a limited search's inf or longer cost.
    from agents.channel_paths import Follower, RoutePlanner

    rng = np.random.default_rng(5)
    nav = rng.random((70, 64)) > 0.15
    nav[30:34, 3:61] = False                               # a wall: routes across it leave the first limit
    moves = MoveTable(nav)
    planner = RoutePlanner(moves)
    poses = [(int(r), int(c), h) for r, c in np.argwhere(nav) for h in range(8) if moves.mask[r, c, h].any()]
    checked = 0
    for k in range(24):
        # half the cases across the wall (the first limit fails), half anywhere
        far = k % 2 == 0
        cand = [p for p in poses if not far or (24 <= p[0] < 30 and 20 < p[1] < 44)]
        r, c, h = cand[rng.integers(len(cand))]
        lo, hi = ((34, 40), (21, 44)) if far else ((0, 70), (0, 64))
        box = [tuple(int(v) for v in x) for x in np.argwhere(nav) if lo[0] <= x[0] < lo[1] and hi[0] <= x[1] < hi[1]]
        cells = [box[i] for i in rng.choice(len(box), 2, replace=False)]
        if (r, c) in cells:
            continue
        want = float(planner.chain_cost_to_go(cells, np.inf)[planner.state_index(r, c, h)])
        assert planner.route_cost((r, c, h), cells) == pytest.approx(want, abs=1e-9)
        # the follower's action: the one the unlimited chain search gives (ties to the same action)
        f = Follower(planner, [cells], "path", lookahead=2)
        a = f.action(r, c, h)
        win = f._window()
        span = np.hypot(win[0][0] - r, win[0][1] - c) + np.hypot(win[1][0] - win[0][0], win[1][1] - win[0][1])
        if planner.best_action(r, c, h, planner.chain_cost_to_go(win, 1.5 * span + 8.0))[0] is None:
            assert a == planner.best_action(r, c, h, planner.chain_cost_to_go(win, np.inf))[0]
            checked += 1
    assert checked >= 3


def test_chain_cost_to_go_within_a_limit_is_the_unlimited_cost_cut_at_it():
    # Breaks if either path of a limited chain search (the box, or the cached unlimited chain cut at the
    # limit) drops a cost within the limit or keeps one beyond it.
    from agents.channel_paths import RoutePlanner

    rng = np.random.default_rng(9)
    nav = rng.random((60, 50)) > 0.2
    cells = [(30, 25), (31, 27), (29, 28)]                   # close together: every limit has finite costs
    nav[28:33, 24:30] = True
    planner = RoutePlanner(MoveTable(nav))
    full = planner.chain_cost_to_go(cells, np.inf)
    for limit in (6.0, 12.5, 40.0, 90.0):
        assert planner.graph.box_fits(limit) == (limit < 12)
        got = planner.chain_cost_to_go(cells, limit)
        want = np.where(full <= limit, full, np.inf)
        assert np.isfinite(want).sum() > 5
        assert np.array_equal(np.isinf(got), np.isinf(want))
        np.testing.assert_allclose(got[np.isfinite(want)], want[np.isfinite(want)], rtol=0, atol=1e-9)


@pytest.mark.parametrize("table", ["heading", "waypoint"])
def test_cost_to_go_is_scipys_dijkstra_bit_for_bit_and_at_stops_early_with_the_same_values(table):
    # The compiled search against scipy's Dijkstra on the reversed graph with a super-source (the goals'
    # edges weighted offset + EPS): equal bit for bit (Dijkstra's labels are sums in one order), with and
    # without a limit; ``at`` (the search stopping once those states are settled) gives the same values.
    # Breaks on a bucket error (a state settled too early), a limit applied as < instead of <=, a lost
    # offset or EPS, or an early stop before a target is settled.
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    rng, nav, g = _random_graph(table, 11, (30, 26))
    n = g.n
    src, slot = np.nonzero(g.child >= 0)
    dst, w = g.child[src, slot], g.step[src, slot]
    rev = csr_matrix((w, (dst, src)), shape=(n, n))
    for trial in range(24):
        cells = rng.choice(np.flatnonzero(nav.ravel()), int(rng.integers(1, 30)), replace=False)
        goals = (cells[:, None] * 8 + np.arange(8)).ravel()
        offsets = rng.random(goals.size) * 3 if trial % 2 else np.zeros(goals.size)
        limit = (np.inf, 5.0, 12.0, 7.5)[trial % 4]
        data = np.concatenate([rev.data, np.full(n, 1e12)])
        data[rev.nnz + goals] = offsets + g.EPS
        graph = csr_matrix((data, np.concatenate([rev.indices, np.arange(n)]),
                            np.concatenate([rev.indptr, [rev.nnz + n]])), shape=(n + 1, n + 1))
        want = dijkstra(graph, directed=True, indices=n, limit=min(limit, g.LIMIT))[:n] - g.EPS
        got = g.cost_to_go(goals, offsets, limit)
        assert np.array_equal(got, want)
        assert np.isfinite(want).sum() > 20
        at = rng.choice(n, 3)
        assert np.array_equal(g.cost_to_go(goals, offsets, limit, at=at), want[at])
    assert np.array_equal(g.cost_to_go([], at=[1, 2]), [np.inf, np.inf])


@pytest.mark.parametrize("table", ["heading", "waypoint"])
def test_nearest_many_is_the_cost_to_go_of_each_set_at_each_state(table):
    # Breaks if a query reads another's set (which), if one search's labels leak into the next (stamps),
    # if a set is declared reached before its bucket is settled (a larger label of the same bucket kept),
    # if a state on a goal cell is not 0, or if -1 / an empty or unreachable set is not inf.
    rng, nav, g = _random_graph(table, 5, (24, 20))
    cells = np.flatnonzero(nav.ravel())
    sets = np.zeros((7, nav.size), dtype=bool)
    for m in range(6):
        sets[m, rng.choice(cells, int(rng.integers(1, 25)), replace=False)] = True
    at = rng.choice(g.n, 40)
    at[:3] = np.flatnonzero(sets[0])[:1] * 8 + np.arange(3)   # on a goal cell of set 0
    which = rng.integers(-1, 7, size=(at.size, 3))            # set 6 is empty
    which[:3, 0] = 0
    got = g.nearest_many(at, sets, which)
    assert got.shape == (at.size, 3) and (got[:3, 0] == 0).all()
    for q in range(at.size):
        for k in range(3):
            m = which[q, k]
            goals = (np.flatnonzero(sets[m])[:, None] * 8 + np.arange(8)).ravel() if m >= 0 else []
            want = g.cost_to_go(goals, at=[at[q]])[0]
            assert (np.isinf(got[q, k]) and np.isinf(want)) or abs(got[q, k] - want) <= 1e-9, (q, k)
    assert np.isfinite(got).sum() > 30 and np.isinf(got[which == -1]).all() and np.isinf(got[which == 6]).all()


def test_cost_to_go_rejects_states_outside_the_graph():
    # The compiled search does not check its indices: a state outside 0..S-1 must be a clear error first.
    rng, nav, g = _random_graph("heading", 6, (8, 7))
    with pytest.raises(ValueError, match="goal state -1 is outside"):
        g.cost_to_go([-1, 3])
    with pytest.raises(ValueError, match=f"at state {g.n} is outside"):
        g.cost_to_go([3], at=[g.n])
    sets = np.zeros((2, nav.size), dtype=bool)
    with pytest.raises(ValueError, match=f"at state {g.n + 5} is outside"):
        g.nearest_many([g.n + 5], sets, [[0]])
    with pytest.raises(ValueError, match="which must be"):
        g.nearest_many([3, 4], sets, [[0]])
    with pytest.raises(ValueError, match="cell_sets must be"):
        g.nearest_many([3], sets[:, 1:], [[0]])
    with pytest.raises(ValueError, match="set index outside"):
        g.nearest_many([3], sets, [[2]])


def test_least_cost_tree_is_scipys_dijkstra_predecessors_included_on_tie_heavy_graphs():
    # Breaks if the queue breaks ties between equal distances in another order than scipy's (then
    # equal-cost paths, and so candidate channels and pursuit's plans, change), if a label is replaced
    # by an equal one, or if a stale queue entry is expanded.
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    from channel_env.route_kernels import least_cost_tree

    rng = np.random.default_rng(7)
    ties = 0
    for trial in range(60):
        n = int(rng.integers(10, 150))
        m = n * int(rng.integers(2, 6))
        src, dst = rng.integers(0, n, m), rng.integers(0, n, m)
        w = rng.integers(1, 4, m).astype(float) * (0.5 if trial % 2 else 1.0)   # small integers: many ties
        keep = src != dst
        g = csr_matrix((w[keep], (src[keep], dst[keep])), shape=(n, n))
        g.sum_duplicates()
        s = int(rng.integers(0, n))
        want_d, want_p = dijkstra(g, directed=True, indices=s, return_predecessors=True)
        got_d, got_p = least_cost_tree(g.indptr.astype(np.int64), g.indices.astype(np.int64), g.data, s)
        assert np.array_equal(got_d, want_d) and np.array_equal(got_p, want_p), trial
        # nodes whose distance two predecessors give exactly: the ties the queue's order decides
        coo = g.tocoo()
        tight = np.isfinite(want_d[coo.row]) & (want_d[coo.row] + coo.data == want_d[coo.col])
        ties += int((np.bincount(coo.col[tight], minlength=n) > 1).sum())
    assert ties > 200
