"""The batched kernel pieces the env and the vector core share (issue 21): each equals its one-at-a-time
meaning, computed here independently.

* ``gate_batches`` (the outlier gate over many vehicles' batches) against a plain per-cell gate written
  here from the documented rule (median and MAD of the cell's batch readings plus its last 8 accepted);
* ``ObservationBuilder.build_many`` (K vehicles at once, cached slots) against fresh one-vehicle builders;
* ``ActionFeatures.build_many`` (the v1 per-action block of K vehicles, their route searches in one
  compiled call) against each vehicle's block built alone, over several rounds of visits;
* ``grid.connects_many`` against ``scipy.ndimage.label`` layer by layer;
* ``advance_many`` (missions in lockstep, their intakes and channel tests batched) against each mission
  advanced alone, and ``channel_tests_many`` keeping a replaced ``channel_test``.
"""

from __future__ import annotations

import collections

import numpy as np
import pytest
from scipy import ndimage

from channel_env import grid
from channel_env.channel_search import ChannelSearchEnv
from channel_env.observation import ObservationBuilder
from channel_env.onboard.autonomy import channel_tests_many
from channel_env.onboard.outlier_gate import OutlierGate, gate_batches
from channel_env.sim.mission import advance_many
from tests.conftest import make_env, straight_map


class _PlainGate:
    """The documented rule, one cell at a time (np.median, a deque of the last 8 accepted)."""

    def __init__(self, sd, k):
        self.sd, self.k, self.recent = max(sd, 0.5), k, collections.defaultdict(lambda: collections.deque(maxlen=8))
        self.rejected = 0

    def __call__(self, cells, depth):
        keep = np.ones(len(cells), dtype=bool)
        for cell in dict.fromkeys(cells.tolist()):
            sel = np.flatnonzero(cells == cell)
            ref = np.concatenate([list(self.recent[cell]), depth[sel]])
            if ref.size >= 3:
                med = np.median(ref)
                lim = max(self.k * self.sd, self.k * 1.4826 * np.median(np.abs(ref - med)))
                keep[sel] = np.abs(depth[sel] - med) <= lim
            self.recent[cell].extend(depth[sel][keep[sel]].tolist())
        self.rejected += int((~keep).sum())
        return keep


def test_gate_batches_equals_the_plain_gate_per_vehicle_and_batch():
    rng = np.random.default_rng(7)
    rejected = 0
    for _ in range(60):
        n_veh = int(rng.integers(1, 6))
        sd, k = float(rng.choice([0.2, 1.0, 2.0])), float(rng.choice([3.0, 5.0]))
        plain = [_PlainGate(sd, k) for _ in range(n_veh)]
        gates = [OutlierGate(sd, k, n_cells=int(rng.integers(0, 12))) for _ in range(n_veh)]
        for _ in range(8):
            who, cells, depths = [], [], []
            for v in range(n_veh):
                for _ in range(int(rng.integers(0, 3))):  # 0-2 batches per vehicle in one call
                    n = int(rng.integers(0, 30))
                    who.append(v)
                    cells.append(rng.integers(0, 10, n))
                    depths.append(20 + rng.normal(0, 1, n) + (rng.random(n) < 0.15) * rng.normal(0, 20, n))
            got = gate_batches([gates[v] for v in who], cells, depths)
            for v, c, d, keep in zip(who, cells, depths, got):
                want = plain[v](c, d)
                np.testing.assert_array_equal(keep, want)
                rejected += int((~want).sum())
        for g, p in zip(gates, plain):
            assert g.recent == {c: list(v) for c, v in p.recent.items() if v}
            assert g.rejected == p.rejected
    assert rejected > 50  # the cases do gate


def test_gate_rejected_counts_and_recent_order():
    g = OutlierGate(1.0, 5.0, n_cells=2)
    g(np.zeros(6, int), np.array([20.0, 20.1, 35.0, 19.9, 20.2, 20.0]))
    assert g.rejected == 1
    for v in np.arange(10.0):  # one at a time; the ring keeps the last 8 in order
        g(np.array([1]), np.array([v]))
    assert g.recent[1] == [2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]


class _View:
    def __init__(self, rng, shape, name, version):
        self.name, self.version, self.t_updated = name, version, float(rng.uniform(0, 300))
        self.mean = rng.uniform(0, 40, shape)
        self.var = 10 ** rng.uniform(-2, 4, shape)
        self.sample_count = rng.integers(0, 30, shape) * (rng.random(shape) < 0.4)
        self.n_samples = int(self.sample_count.sum())


def test_build_many_equals_one_vehicle_builders_and_slots_stay_apart():
    env = make_env(n_vehicles=2)
    env.reset(seed=0)
    geo = env.unwrapped.mission.geometry
    rows, cols = geo.shape
    rng = np.random.default_rng(1)
    shared = ObservationBuilder(geo, window=7, summary_cells=5, max_time_s=500.0)
    for rnd in range(4):
        K = int(rng.integers(1, 7))
        views = [_View(rng, geo.shape, f"v{j}", rnd * 10 + int(rng.integers(0, 2))) for j in range(K)]
        r, c = rng.integers(0, rows, K), rng.integers(0, cols, K)
        h, t, need = rng.integers(0, 8, K), float(rng.uniform(0, 600)), rng.random(K) < 0.5
        mates = [[(int(rng.integers(0, rows)), int(rng.integers(0, cols))) for _ in range(int(rng.integers(0, 4)))]
                 for _ in range(K)]
        got = shared.build_many(views, r, c, h, t, need, mates, keys=[("m", j) for j in range(K)])
        for j in range(K):
            alone = ObservationBuilder(geo, window=7, summary_cells=5, max_time_s=500.0)
            want = alone.build(views[j], int(r[j]), int(c[j]), int(h[j]), t, bool(need[j]), mates[j])
            np.testing.assert_allclose(got[j], want, atol=1e-6, rtol=0)
        if rnd == 1:
            shared.forget([("m", j) for j in range(K)])


@pytest.mark.parametrize("chunk", [1024, 4])
def test_action_features_build_many_equals_each_vehicle_alone(chunk, monkeypatch):
    # Breaks if a vehicle's features pick up another's belief, open cells, teammates or search results
    # (the [K, A] gathers, the flat open-cell and search lists), if not-deciding rows are not zero, or if
    # the chunks (CHUNK vehicles a pass) are put back out of order.
    from types import SimpleNamespace

    from channel_env import action_features
    from channel_env.action_features import ActionFeatures
    from channel_env.kinematics import make_moves

    monkeypatch.setattr(action_features, "CHUNK", chunk)

    env = make_env(straight_map(15, 10, channel=(4,)), n_vehicles=1)
    env.reset(seed=0)
    geo = env.unwrapped.mission.geometry
    rows, cols = geo.shape
    moves = make_moves(geo.navigable)
    rng = np.random.default_rng(4)
    views = []
    for j in range(6):
        sounded = rng.random((rows, cols)) < 0.4
        mean = np.where(sounded, geo.threshold_ft + rng.normal(0, 6, (rows, cols)), 0.0)
        var = np.where(sounded, rng.uniform(0.01, 0.3, (rows, cols)), 1.0)
        views.append(SimpleNamespace(name=f"v{j}", version=1, mean=mean, var=var, sounded=sounded))
    batched, alone = ActionFeatures(geo), [ActionFeatures(geo) for _ in views]
    nav = np.argwhere(geo.navigable)
    for rnd in range(5):
        K = len(views)
        r, c = nav[rng.integers(0, len(nav), K)].T
        h = rng.integers(0, 8, K)
        mates = [[tuple(int(v) for v in nav[rng.integers(0, len(nav))]) for _ in range(int(rng.integers(0, 3)))]
                 for _ in range(K)]
        need = rng.random(K) < 0.7
        t = [100.0 * rnd + j for j in range(K)]
        got = batched.build_many(views, [moves] * K, r, c, h, t, mates, need)
        assert got.shape == (K, 3 * 16 + 4)
        for j in range(K):
            want = alone[j].build(views[j], moves, int(r[j]), int(c[j]), int(h[j]), t[j], mates[j], bool(need[j]))
            assert np.array_equal(got[j], want), (rnd, j)
            if not need[j]:
                assert not got[j].any()
        assert got[need].any()


def test_connects_many_equals_labelling_each_layer():
    rng = np.random.default_rng(2)
    for _ in range(200):
        R, C = (int(v) for v in rng.integers(1, 9, 2))
        K = int(rng.integers(1, 6))
        p = rng.random((K, R, C)) < rng.random()
        start, goal = np.zeros((R, C), bool), np.zeros((R, C), bool)
        start[0], goal[-1] = True, True
        want = []
        for k in range(K):
            lab, _ = ndimage.label(p[k], structure=np.ones((3, 3), bool))
            want.append(bool((set(lab[start & p[k]].tolist()) & set(lab[goal & p[k]].tolist())) - {0}))
        assert grid.connects_many(p, start, goal).tolist() == want
        assert [grid.connects(p[k], start, goal) for k in range(K)] == want


@pytest.mark.parametrize("cfg", [{"n_vehicles": 3, "map_period_s": 20.0},
                                 {"n_vehicles": 2, "sonar_outlier_prob": 0.1, "drop_prob": 0.3, "latency_s": 3.0,
                                  "comms_range_m": 120.0, "map_period_s": 10.0}])
def test_advance_many_equals_each_mission_alone(cfg):
    def run(together):
        envs = [ChannelSearchEnv(scenario=straight_map(), estimator="cell_kalman", max_time_s=300.0, **cfg)
                for _ in range(4)]
        for b, e in enumerate(envs):
            e.reset(seed=b)
        rngs = [np.random.default_rng(b) for b in range(4)]
        trace = []
        for _ in range(25):
            live = [e for e in envs if not e.mission.done]
            if not live:
                break
            t0 = [e._step_move({a: int(r.integers(0, 3)) for a in e.agents}) for e, r in zip(envs, rngs)
                  if not e.mission.done]
            if together:
                advance_many([e.mission for e in live])
            else:
                for e in live:
                    e.mission.advance()
            for e, t in zip(live, t0):
                obs, rew, *_ = e._step_result(t)
                trace.append((e.mission.t, sorted(rew.items()), [o["observation"].copy() for o in obs.values()],
                              [ob.version for ob in e.mission.onboard], e.mission.channel))
        return trace

    a, b = run(True), run(False)
    assert len(a) == len(b) > 40
    for x, y in zip(a, b):
        assert x[:2] == y[:2] and x[3:] == y[3:]
        for u, v in zip(x[2], y[2]):
            np.testing.assert_array_equal(u, v)


def test_channel_tests_many_keeps_a_replaced_channel_test():
    env = make_env(n_vehicles=2)
    env.reset(seed=0)
    a, b = env.unwrapped.mission.onboard
    a.channel_test = lambda threshold_ft=None: [(0, 1), (1, 1)]
    channel_tests_many([a, b])
    assert a.channel == [(0, 1), (1, 1)] and b.channel is None  # b's belief: nothing sounded yet
