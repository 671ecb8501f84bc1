import numpy as np
import pytest

import channel_env
from channel_env.onboard import payloads
from channel_env.onboard.fusion.kernel_precision import dense_fuse, kernel_precision
from channel_env.onboard.fusion.mdkc import MDKC
from channel_env.onboard.geometry import MapGeometry
from channel_env.sim.radio import RadioMedium
from tests.conftest import fusion_inputs, simulator


def _geo(shape=(9, 6), rot=20.0):
    nav = np.ones(shape, bool)
    s = np.zeros(shape, bool)
    s[0] = True
    gl = np.zeros(shape, bool)
    gl[-1] = True
    return MapGeometry(shape, 20.0, nav, s, gl, 20.0, rotation_deg=rot)


class FixedEstimator:
    ks = 0.005

    def __init__(self, geometry, z, v):
        self.geometry, self.z, self.v = geometry, np.asarray(z, float), np.asarray(v, float)
        m = geometry.n_cells
        self.prior = (np.zeros(m), np.ones(m))

    def estimate(self, t):
        return self.z.copy(), self.v.copy()


class World:
    def __init__(self, geo, zs, vs, pos, comms_range_m=5000.0):
        self.t = 0.0
        self.pos = np.asarray(pos, float)
        names = [f"usv_{i}" for i in range(len(zs))]
        self.medium = RadioMedium(names, lambda t: self.pos, np.random.default_rng(0), clock=lambda: self.t,
                                  comms_range_m=comms_range_m)
        self.f = [MDKC(n, geo, self.medium.radios[i], FixedEstimator(geo, zs[i], vs[i]), n_vehicles=len(zs))
                  for i, n in enumerate(names)]

    def step(self):
        self.t = min(f.next_event_time() for f in self.f)
        for f in self.f:
            f.send_phase(self.t)
        return [f.receive_phase(self.t) for f in self.f]


@pytest.mark.parametrize("ks", [0.005, 0.0065])
def test_structured_fusion_matches_dense(ks):
    g = _geo((12, 7))
    rng = np.random.default_rng(1)
    xy = g.centers_xy
    C = np.exp(-ks * ((xy[:, None] - xy[None]) ** 2).sum(-1))
    z = rng.normal(12, 4, (4, g.n_cells))
    v = np.exp(rng.uniform(np.log(0.004), 0, (4, g.n_cells)))
    w = np.array([1, 1 / 3, 1 / 2, 1.0])
    z1, v1 = kernel_precision(g.shape, 20.0, ks).fuse(z, v, w, rtol=1e-8)
    z2, v2 = dense_fuse(C, z, v, w)
    assert np.abs(z1 - z2).max() <= 1e-4
    assert np.abs(v1 / v2 - 1).max() <= 1e-4


def test_spread_shrinks_by_factor_three_per_iteration():
    g = _geo()
    rng = np.random.default_rng(2)
    m = g.n_cells
    zs = rng.normal(10, 3, (4, m))
    vs = np.tile(np.exp(rng.uniform(-4, 0, m)), (4, 1))
    w = World(g, zs, vs, np.zeros((4, 2)))
    for _ in range(4):                     # round 1: mu = 1 at iteration 0
        w.step()
    spreads = []
    for _ in range(4):                     # round 2: mu = 3 carried from round 1
        zcur = np.array([f._z for f in w.f]) if spreads else zs
        spreads.append(np.abs(zcur - zcur.mean(0)).max())
        w.step()
    zfin = np.array([f.mean for f in w.f])
    final = np.abs(zfin - zfin.mean(0)).max()
    s0 = np.abs(zs - zs.mean(0)).max()
    assert final <= s0 / 81 * (1 + 1e-6)
    assert np.allclose(zfin.mean(0), zs.mean(0), atol=1e-6)
    ratios = np.array(spreads[1:] + [final]) / np.array(spreads)
    assert np.allclose(ratios, 1 / 3, rtol=1e-5)


def test_line_graph_unbiased():
    g = _geo((6, 5))
    m = g.n_cells
    zs = np.array([np.full(m, a) for a in (0.0, 0.0, 12.0)])
    vs = np.full((3, m), 0.05)
    # a line: 0 - 1 - 2 (0 and 2 out of each other's range)
    w = World(g, zs, vs, [[0, 0], [900, 0], [1800, 0]], comms_range_m=1000.0)
    for f in w.f:
        f.n_iterations = 12
    for _ in range(24):
        w.step()
    zfin = np.array([f.mean for f in w.f])
    assert np.abs(zfin - 4.0).max() < 0.05          # the unweighted average, not the hub's view


def test_cut_off_vehicle_keeps_estimate_then_rejoins():
    g = _geo((6, 5))
    m = g.n_cells
    zs = np.array([np.full(m, 5.0), np.full(m, 7.0), np.full(m, 30.0)])
    vs = np.full((3, m), 0.05)
    w = World(g, zs, vs, [[0, 0], [10, 0], [99999, 0]], comms_range_m=1000.0)
    variances = []
    for _ in range(3):
        for _ in range(3):
            w.step()
        assert np.allclose(w.f[2].mean, 30.0)
        variances.append(w.f[2].var.mean())
    assert variances[0] == pytest.approx(0.05)
    assert np.all(np.diff(variances) == pytest.approx(0.0005))
    w.pos[2] = [20, 0]
    for _ in range(3):
        w.step()
    assert w.f[2]._cutoff_rounds == 0
    assert np.abs(w.f[2].mean - 14.0).max() < 1.0
    assert w.f[2].var.mean() < 0.05


def test_message_format_and_bytes():
    g = _geo()
    w = World(g, np.zeros((2, g.n_cells)), np.ones((2, g.n_cells)), np.zeros((2, 2)))
    w.t = 40.0
    w.f[0].send_phase(40.0)
    msg = w.medium.radios[1].receive("mdkc")[0]
    f = payloads.unpack(msg.payload)
    assert msg.src == "usv_0" and f["z"].dtype == np.float32 and f["var"].size == g.n_cells
    assert int(f["round"][0]) == 1 and int(f["it"][0]) == 0 and int(f["mu"][0]) == 1
    assert len(msg.payload) == 74 + 8 * g.n_cells + (g.n_cells + 7) // 8
    assert f["snd"].dtype == np.uint8 and not np.unpackbits(f["snd"]).any()


def test_sounded_cells_spread_with_the_consensus_and_a_bad_bitmap_is_garbled():
    g = _geo()
    w = World(g, np.zeros((2, g.n_cells)), np.ones((2, g.n_cells)), np.zeros((2, 2)))
    w.f[0].mark_sounded([0, 5])
    w.f[1].mark_sounded([7])
    w.t = 40.0
    for f in w.f:
        f.send_phase(40.0)
    for f in w.f:
        f.receive_phase(40.0)
    for f in w.f:
        assert sorted(np.flatnonzero(f.sounded)) == [0, 5, 7]
    # a bitmap of the wrong length (or type) makes the message garbled, never a crash
    bad = payloads.pack({"round": 2, "it": 0, "mu": 1, "z": np.zeros(g.n_cells), "var": np.ones(g.n_cells),
                         "snd": np.zeros(3, np.uint8)}, {"round": "i4", "it": "i4", "mu": "i4", "z": "f4",
                                                        "var": "f4", "snd": "u1"})
    w.medium.radios[0].send(bad, "mdkc")
    w.f[1]._collect(80.0)
    assert w.f[1].stats["garbled"] == 1


def test_single_vehicle_publishes_own_estimate():
    g = _geo()
    w = World(g, [np.full(g.n_cells, 3.0)], [np.full(g.n_cells, 0.2)], np.zeros((1, 2)))
    assert w.f[0].next_event_time() == 40.0
    assert w.step() == [True]
    assert np.allclose(w.f[0].mean, 3.0) and np.allclose(w.f[0].var, 0.2)
    assert w.f[0].next_event_time() == 80.0


def test_cell_kalman_fused_with_the_kernel_correlation():
    """cell_kalman's option to fuse by MDKC (P = D^1/2 C D^1/2 with the RBF kernel) instead of sharing soundings."""
    import agents

    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=3, estimator="cell_kalman", fusion="mdkc")
    r = agents.run_episode(env, "lawnmower", seed=0)  # a policy that sends no messages of its own
    assert r.found and r.valid
    stats = env.unwrapped.onboard("usv_0").stats
    assert stats["fusions"] > 0 and stats["messages_used"] > 0
    # No raw soundings travel: the fusion is MDKC, and only its map messages are sent.
    assert simulator(env).onboard[0].fusion.name == "mdkc"
    assert stats["messages_sent"] == env.unwrapped.radio("usv_0").counts["messages_sent"]


def test_iterations_per_round_follow_the_team_up_to_four():
    # The authors' rule (one iteration per vehicle) holds for 1-4 vehicles; beyond the paper's largest
    # team the default stays at 4 (a round's cost linear in the team; 16 iterations 3 s apart would
    # not fit a 40 s round). Breaks if the default stops being min(n_vehicles, 4).
    g = _geo((6, 5))
    m = g.n_cells
    medium = RadioMedium(["usv_0"], lambda t: np.zeros((1, 2)), np.random.default_rng(0), clock=lambda: 0.0)
    est = FixedEstimator(g, np.zeros(m), np.ones(m))

    def make(**kw):
        return MDKC("usv_0", g, medium.radios[0], est, **kw)

    assert [make(n_vehicles=n).n_iterations for n in (1, 2, 3, 4, 8, 16)] == [1, 2, 3, 4, 4, 4]
    assert make(n_vehicles=8, n_iterations="n_vehicles").n_iterations == 8
    assert make(n_vehicles=8, n_iterations=2).n_iterations == 2
    with pytest.raises(ValueError, match="do not fit a 40"):
        make(n_vehicles=16, n_iterations="n_vehicles")
    for bad in ("all", 2.5, True, 0):
        with pytest.raises(ValueError, match="n_iterations|iterations"):
            make(n_vehicles=2, n_iterations=bad)


def test_wide_grids_are_fused_in_overlapping_strips_to_the_same_tolerance():
    # A block axis wider than STRIP_CELLS is split into strips with a halo, so a fusion's cost grows
    # linearly with the grid's width; the variances must still match the dense fusion to 1e-4
    # (measured ~2e-5, the same as one band) and the means exactly (iterative refinement).
    from channel_env.onboard.fusion.kernel_precision import _strips

    kp = kernel_precision((36, 34), 20.0, 0.005)
    assert len(kp.bands) >= 2 and kp.halo >= 3
    cores = [(b.ilo, b.ihi) for b in kp.bands]
    assert cores[0][0] == 0 and cores[-1][1] == kp.bs
    assert all(a[1] == b[0] for a, b in zip(cores, cores[1:]))        # the cores tile the axis
    assert all(b.lo == max(0, b.ilo - kp.halo) and b.hi == min(kp.bs, b.ihi + kp.halo) for b in kp.bands)
    assert _strips(25, 32, 6) == [(0, 25, 0, 25)]                       # the paper's grid: one band
    z, v, w = fusion_inputs(np.random.default_rng(5), kp.m, 0.3, (-3, -1))
    z1, v1 = kp.fuse(z, v, w, rtol=1e-10)
    z2, v2 = dense_fuse(kp.correlation(), z, v, w)
    np.testing.assert_allclose(z1, z2, rtol=0, atol=1e-6)
    np.testing.assert_allclose(v1, v2, rtol=1e-4)


def _publish_times(w, t_end):
    """Step the world to ``t_end``; the times vehicle 0 published an epoch."""
    out = []
    while min(f.next_event_time() for f in w.f) <= t_end:
        if w.step()[0]:
            out.append(w.t)
    return out


@pytest.mark.parametrize("adapt", [True, False])
def test_a_lost_teammate_takes_its_iteration_with_it(adapt):
    g = _geo()
    w = World(g, np.zeros((3, g.n_cells)), np.ones((3, g.n_cells)), np.zeros((3, 2)))
    for f in w.f:
        f.adapt_iterations = adapt
    # rounds at 40, 80, 120: everyone heard, 3 iterations (published 6 s after the round starts)
    assert _publish_times(w, 130.0) == [46.0, 86.0, 126.0]
    assert w.f[0]._last_heard == {"usv_1": 3, "usv_2": 3}
    w.pos[2] = [99999.0, 0.0]             # usv_2 out of range from now on
    # last heard in round 3; rounds 4 and 5 silent; from round 6 (240 s) it is lost: 2 iterations
    assert _publish_times(w, 290.0) == ([166.0, 206.0, 243.0, 283.0] if adapt else [166.0, 206.0, 246.0, 286.0])
    w.pos[2] = [0.0, 0.0]                 # back in range: heard in round 8, so round 9 has 3 again
    assert _publish_times(w, 370.0) == ([323.0, 366.0] if adapt else [326.0, 366.0])
    with pytest.raises(ValueError, match="adapt_iterations"):
        MDKC("usv_0", g, w.medium.radios[0], w.f[0].estimator, n_vehicles=3, adapt_iterations="yes")
