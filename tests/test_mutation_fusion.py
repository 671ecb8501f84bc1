"""MDKC's fusion on small maps against the closed form, and its round schedule, by hand.

Fast tests of :mod:`channel_env.onboard.fusion.kernel_precision` (banded, strips, nugget / dense),
:mod:`~channel_env.onboard.fusion.local_fusion` (rectangles, far field, the local fusion against the whole
map's) and :class:`~channel_env.onboard.fusion.mdkc.MDKC` (iterations, weights, staleness, cut-off
rounds, lost teammates, garbled messages) for the mutation run (``docs/mutation.md``). The reference is
the textbook fusion ``P_j = D_j^1/2 C D_j^1/2``, ``P_new = inv(inv(P_0) + sum_j inv(mu_j P_j))``,
``z_new = z_0 + P_new sum_j inv(mu_j P_j) (z_j - z_0)``, written out here with ``np.linalg.inv``."""

from __future__ import annotations

import math

import numpy as np
import pytest

import channel_env
from channel_env.onboard import MapGeometry, codec, payloads
from channel_env.onboard.fusion import local_fusion as lf
from channel_env.onboard.fusion.kernel_precision import KernelPrecision, kernel_precision
from channel_env.onboard.fusion.mdkc import MDKC, TOPIC


def _corr(shape, h, ks, min_eig=1e-3):
    rows, cols = shape
    rr, cc = np.divmod(np.arange(rows * cols), cols)
    d2 = ((rr[:, None] - rr[None]) ** 2 + (cc[:, None] - cc[None]) ** 2) * h * h
    C = np.exp(-ks * d2)
    lam = np.linalg.eigvalsh(C).min()
    s = max(0.0, (min_eig - lam) / (1 - min_eig))
    return (C + s * np.eye(len(C))) / (1 + s), s


def _fuse(C, z, var, w):
    P = [np.sqrt(v)[:, None] * C * np.sqrt(v)[None, :] / wj for v, wj in zip(var, w)]
    Pi = [np.linalg.inv(p) for p in P]
    Pn = np.linalg.inv(sum(Pi))
    return z[0] + Pn @ sum(Pi[j] @ (z[j] - z[0]) for j in range(1, len(z))), np.diag(Pn)


def _inputs(m, k=3, seed=0):
    rng = np.random.default_rng(seed)
    z = rng.normal(15.0, 4.0, (k, m))
    v = np.where(rng.random((k, m)) < 0.4, 10 ** rng.uniform(-2, -0.5, (k, m)), 1.0)
    return z, v, np.array([1.0] + [1.0 / (j + 1) for j in range(1, k)])


@pytest.mark.parametrize("shape, h, kw", [((6, 5), 20.0, {}), ((5, 7), 20.0, {}), ((18, 16), 20.0, {"strip_cells": 15}),
                                          ((16, 18), 20.0, {"strip_cells": 15}), ((5, 6), 5.0, {}),
                                          ((6, 6), 20.0, {"min_eigenvalue": 0.0}), ((8, 3), 10.0, {})])
def test_the_structured_fusion_is_the_textbook_fusion(shape, h, kw):
    ks = 0.005
    kp = KernelPrecision(shape, h, ks, **kw)
    C, s = _corr(shape, h, ks, kw.get("min_eigenvalue", 1e-3))
    assert kp.nugget == pytest.approx(s, abs=1e-12) and kp.dense == (s > 0) and kp.m == shape[0] * shape[1]
    assert kp.transpose == (shape[1] > shape[0])
    np.testing.assert_allclose(kp.correlation(), C, atol=1e-12)
    z, v, w = _inputs(kp.m)
    zf, vf = kp.fuse(z, v, w)
    want_z, want_v = _fuse(C, z, v, w)
    np.testing.assert_allclose(zf, want_z, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(vf, want_v, rtol=1e-4)
    assert (vf <= v[0] + 1e-15).all() and (vf >= 1e-12).all()
    x = np.random.default_rng(1).normal(size=kp.m)
    np.testing.assert_allclose(kp.from_grid(kp.ci_mul(kp.to_grid(x))), np.linalg.solve(C, x), rtol=1e-6, atol=1e-8)
    if "strip_cells" in kw:
        assert len(kp.bands) > 1                                  # fused in overlapping strips


def test_kernel_precision_checks_and_caches():
    with pytest.raises(ValueError, match=r"min_eigenvalue must be in \[0, 1\), got 1.0"):
        KernelPrecision((4, 4), 20.0, 0.005, min_eigenvalue=1.0)
    with pytest.raises(ValueError, match=r"MDKC on 5 x 6 cells of 5 m: .*30 cells > dense_max_cells=29"):
        KernelPrecision((5, 6), 5.0, 0.005, dense_max_cells=29)
    a = kernel_precision((6, 5), 20.0, 0.005)
    assert kernel_precision((6, 5), 20.0, 0.005) is a and kernel_precision((6, 5), 20.0, 0.004) is not a
    kp = KernelPrecision((30, 20), 20.0, 0.005)
    assert kp.g == 2 and kp.nblk == 15 and kp.pad == 0 and kp.halo == 5    # the docstring's 20 m figures
    kp = KernelPrecision((31, 20), 20.0, 0.005)
    assert kp.nblk == 16 and kp.pad == 1


# --------------------------------------------------------------------------- local fusion
def test_rectangles_far_field_and_halo():
    act = np.zeros((40, 50), bool)
    act[0, 0] = True
    assert lf.rectangles(act, 2, quantum=8) == [(0, 8, 0, 8)]
    act[39, 49] = True
    assert sorted(lf.rectangles(act, 2, quantum=8)) == [(0, 8, 0, 8), (32, 40, 42, 50)]
    act[:] = False
    act[10, 10] = act[10, 16] = True                              # two boxes that overlap: merged
    # (8..13, 8..13) and (8..13, 14..19) grown to 8 x 8 overlap; merged and grown again
    assert lf.rectangles(act, 2, quantum=4) == [(7, 15, 6, 22)]
    act[:] = False
    act[20, 20:23] = True                                          # 1 x 3 cells, halo 1: 3 x 5, grown to 4 x 8
    assert lf.rectangles(act, 1, quantum=4) == [(19, 23, 18, 26)]
    var = np.ones((2, 100))
    var[1] = 0.5
    var[0, :10] = 0.01
    np.testing.assert_array_equal(lf.far_field(var), [1.0, 0.5])
    assert lf.fusion_halo(2.0) == 10 and lf.fusion_halo(20.0) == 6      # at least 6 cells


def test_the_local_fusion_is_the_whole_maps(monkeypatch):
    monkeypatch.setattr(lf, "MIN_CELLS", 0)
    shape = (64, 64)
    m = shape[0] * shape[1]
    kp = KernelPrecision(shape, 20.0, 0.005)
    rng = np.random.default_rng(2)
    z = np.full((3, m), 7.0)
    v = np.stack([np.ones(m), np.full(m, 0.5), np.ones(m)])
    for j, (r, c) in enumerate([(3, 3), (50, 50), (5, 5)]):     # patches of data in two corners
        cells = ((r + np.arange(3))[:, None] * shape[1] + (c + np.arange(3))[None]).ravel()
        z[j, cells] = rng.normal(20.0, 2.0, 9)
        v[j, cells] = 0.05
    w = np.array([1.0, 0.5, 1.0])
    halo = lf.fusion_halo(2.0)
    built = []

    def sub(s):
        built.append(tuple(s))
        return KernelPrecision(tuple(s), 20.0, 0.005)

    zl, vl = lf.fuse_local(kp, z, v, w, sub, halo)
    zw, vw = kp.fuse(z, v, w)
    assert built and all(r * c < m for r, c in built)                # rectangles, not the whole map
    np.testing.assert_allclose(zl, zw, atol=1e-9)
    np.testing.assert_allclose(vl, vw, rtol=1e-4)
    far = 1.0 / (1.0 / 1.0 + 0.5 / 0.5 + 1.0 / 1.0)                  # the closed form away from the data
    assert vl[shape[1] * 30 + 62] == pytest.approx(far) and vl[shape[1] * 62 + 2] == pytest.approx(far)
    # active almost everywhere: the whole map, exactly kp.fuse
    zb, vb = z.copy(), v.copy()
    zb[1] += rng.normal(0, 1, m)
    zf, vf = lf.fuse_local(kp, zb, vb, w, sub, halo)
    np.testing.assert_array_equal(zf, kp.fuse(zb, vb, w)[0])
    monkeypatch.setattr(lf, "MIN_CELLS", 10_000)
    zs, vs = lf.fuse_local(kp, z, v, w, sub, halo)                   # small maps: fused whole
    np.testing.assert_array_equal(zs, zw)


def test_the_rectangle_cache_is_bounded(monkeypatch):
    monkeypatch.setattr(lf, "_CACHE", type(lf._CACHE)())
    monkeypatch.setattr(lf, "CACHE_CELLS", 100)
    made = []

    class K:
        def __init__(self, m):
            self.m = m

    def build(m):
        made.append(m)
        return K(m)

    a = lf.cached("a", (6, 10), lambda: build(60))
    assert lf.cached("a", (6, 10), lambda: build(-1)) is a and made == [60]
    lf.cached("b", (3, 10), lambda: build(30))
    lf.cached("a", (6, 10), lambda: build(-1))                        # a is now the most recent
    lf.cached("c", (2, 10), lambda: build(20))                        # 110 cells > 100: b (the oldest) goes
    assert list(lf._CACHE) == ["a", "c"]
    lf.cached("d", (20, 10), lambda: build(200))                      # alone over the limit: kept alone
    assert list(lf._CACHE) == ["d"]


# --------------------------------------------------------------------------- MDKC rounds
class _Bus:
    """Radios of a few vehicles: a message sent reaches every other vehicle at once (unless muted)."""

    def __init__(self, names):
        self.names, self.boxes, self.muted, self.clock = names, {n: [] for n in names}, set(), 0.0

    def radio(self, name):
        bus = self

        class R:
            def send(self, payload, topic, dest=None):
                if name in bus.muted:
                    return False
                for n in bus.names:
                    if n != name:
                        bus.boxes[n].append(codec.Message(name, "all", topic, payload, 1, t_sent=bus.clock))
                return True

            def receive(self, topic):
                out = [mm for mm in bus.boxes[name] if mm.topic == topic]
                bus.boxes[name] = [mm for mm in bus.boxes[name] if mm.topic != topic]
                return out
        return R()


class _Est:
    """An estimator stand-in that returns a fixed estimate (or None)."""

    ks = 0.005

    def __init__(self, m, z=None, v=None):
        self.prior = (np.zeros(m), np.ones(m))
        self.z, self.v = z, v

    def estimate(self, t):
        return None if self.z is None else (self.z.copy(), self.v.copy())


def _geom(shape=(5, 6)):
    return MapGeometry.from_bathymetry(channel_env.Bathymetry(np.full(shape, 20.0), 20.0, name="mut-fusion"))


def _team(n=2, local=False, **kw):
    g = _geom()
    names = [f"usv_{i}" for i in range(n)]
    bus = _Bus(names)
    z, v, _ = _inputs(g.n_cells, k=n, seed=3)
    fs = [MDKC(nm, g, bus.radio(nm), _Est(g.n_cells, z[i], v[i]), n_vehicles=n, local=local, **kw)
          for i, nm in enumerate(names)]
    return g, bus, fs, z, v


def _step(bus, fs, t):
    bus.clock = t
    for f in fs:
        f.send_phase(t)
    return [f.receive_phase(t) for f in fs]


def _f4(a):
    return np.asarray(a, np.float32).astype(float)


def test_a_round_of_two_iterations_is_the_closed_form_twice():
    g, bus, (a, b), z, v = _team()
    C, _ = _corr(g.shape, 20.0, 0.005)
    assert a.n_iterations == 2 and a.next_event_time() == 40.0 and a.period_s == 40.0
    assert _step(bus, [a, b], 39.0) == [False, False] and a.stats["messages_sent"] == 0
    assert _step(bus, [a, b], 40.0) == [False, False]
    za1, va1 = _fuse(C, [z[0], _f4(z[1])], [v[0], _f4(v[1])], [1.0, 1.0])
    zb1, vb1 = _fuse(C, [z[1], _f4(z[0])], [v[1], _f4(v[0])], [1.0, 1.0])
    assert a.next_event_time() == 43.0
    assert _step(bus, [a, b], 43.0) == [True, True]
    za2, va2 = _fuse(C, [za1, _f4(zb1)], [va1, _f4(vb1)], [1.0, 1.0])  # b fused one neighbour: mu 1
    np.testing.assert_allclose(a.mean, za2, rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(a.var, va2, rtol=1e-4)
    assert a.stats["epochs"] == 1 and a.stats["fusions"] == 2 and a.stats["messages_used"] == 2
    assert a.stats["messages_sent"] == 2 and a.stats["bytes_payload"] == 2 * (74 + 8 * 30 + 4)
    assert a.next_event_time() == 80.0


def test_iterating_on_the_own_estimate_and_the_weights():
    g, bus, fs, z, v = _team(n=3, iterate_on="own", n_iterations=2)
    C, _ = _corr(g.shape, 20.0, 0.005)
    _step(bus, fs, 40.0)
    z1 = [_fuse(C, [z[i]] + [_f4(z[j]) for j in range(3) if j != i], [v[i]] + [_f4(v[j]) for j in range(3) if j != i],
                [1.0, 1.0, 1.0]) for i in range(3)]
    _step(bus, fs, 43.0)
    # iteration 1 fuses into the round's own estimate; each neighbour fused 2 estimates: weight 1/2
    want = _fuse(C, [z[0], _f4(z1[1][0]), _f4(z1[2][0])], [v[0], _f4(z1[1][1]), _f4(z1[2][1])], [1.0, 0.5, 0.5])
    np.testing.assert_allclose(fs[0].mean, want[0], rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(fs[0].var, want[1], rtol=1e-4)


def test_the_local_fusion_gives_the_same_round():
    _, bus, fs, *_ = _team(local=True)
    _, bus2, fs2, *_ = _team(local=False)
    for t in (40.0, 43.0):
        _step(bus, fs, t)
        _step(bus2, fs2, t)
    np.testing.assert_allclose(fs[0].mean, fs2[0].mean, atol=1e-9)


def test_cut_off_rounds_inflate_the_variance_and_a_lone_vehicle_does_not():
    g, bus, (a, b), z, v = _team(q=0.01)
    bus.muted = {"usv_1"}
    for rnd in (1, 2, 3):
        _step(bus, [a, b], 40.0 * rnd)
        _step(bus, [a, b], 40.0 * rnd + 3)
        np.testing.assert_allclose(a.mean, z[0])
        np.testing.assert_allclose(a.var, v[0] + 0.01 * (rnd - 1))
    bus.muted = set()
    _step(bus, [a, b], 160.0)
    _step(bus, [a, b], 163.0)
    assert a._cutoff_rounds == 0 and not np.allclose(a.var, v[0])
    lone = MDKC("usv_0", g, _Bus(["usv_0"]).radio("usv_0"), _Est(30, z[0], v[0]), n_vehicles=1, q=0.01)
    assert lone.n_iterations == 1
    for rnd in (1, 2):
        lone.send_phase(40.0 * rnd)
        assert lone.receive_phase(40.0 * rnd)
        np.testing.assert_array_equal(lone.var, v[0])
    assert lone.stats["messages_sent"] == 0


def test_stale_late_and_garbled_messages():
    g, bus, (a, b), z, v = _team(max_age_s=6.0)
    bus.clock = 40.0
    b.send_phase(40.0)                     # b's round-1 message, sent at 40 s
    bus.clock = 46.0
    a.send_phase(40.0)
    a.receive_phase(46.0 + 1e-10)          # 6 s old: fresh (within the tolerance)
    assert a.stats["messages_used"] == 1 and a.stats["stale"] == 0
    g, bus, (a, b), z, v = _team(max_age_s=6.0)
    bus.clock = 40.0
    b.send_phase(40.0)
    a.send_phase(40.0)
    a.receive_phase(46.01)
    assert a.stats["messages_used"] == 0 and a.stats["stale"] == 1
    g, bus, (a, b), z, v = _team()
    bus.boxes["usv_0"] += [codec.Message("usv_1", "all", TOPIC, b"junk", 1, t_sent=40.0),
                           codec.Message("usv_1", "all", TOPIC, payloads.pack(
                               {"round": 1, "it": 0, "mu": 1, "z": np.zeros(29), "var": np.ones(29),
                                "snd": np.zeros(4, np.uint8)}, {"round": "i4", "it": "i4", "mu": "i4", "z": "f4",
                                                                "var": "f4", "snd": "u1"}), 2, t_sent=40.0),
                           codec.Message("usv_1", "all", TOPIC, payloads.pack(
                               {"round": 1, "it": 0, "mu": 1, "z": np.zeros(30), "var": np.r_[np.ones(29), 0.0],
                                "snd": np.zeros(4, np.uint8)}, {"round": "i4", "it": "i4", "mu": "i4", "z": "f4",
                                                                "var": "f4", "snd": "u1"}), 3, t_sent=40.0)]
    bus.clock = 40.0
    a.send_phase(40.0)
    a.receive_phase(40.0)
    assert a.stats["garbled"] == 3 and a.stats["messages_used"] == 0


def test_a_teammates_sounded_cells_spread_with_its_messages():
    g, bus, (a, b), z, v = _team()
    b.mark_sounded(np.array([0, 9, 29]))
    _step(bus, [a, b], 40.0)
    assert np.flatnonzero(a.sounded).tolist() == [0, 9, 29] and not b.sounded[1]


def test_a_lost_teammate_costs_an_iteration():
    g, bus, (a, b), z, v = _team()
    _step(bus, [a, b], 40.0)
    _step(bus, [a, b], 43.0)                          # round 1: b heard
    bus.muted = {"usv_1"}
    for t0 in (80.0, 120.0):                          # rounds 2 and 3 silent: not yet lost
        assert _step(bus, [a, b], t0) == [False, False]
        assert _step(bus, [a, b], t0 + 3)[0]
    assert _step(bus, [a, b], 160.0)[0] is True       # round 4: b lost (4 - 1 > 2): one iteration
    assert a._n_it_round == 1
    g, bus, (a, b), z, v = _team(adapt_iterations=False)
    _step(bus, [a, b], 40.0)
    _step(bus, [a, b], 43.0)
    bus.muted = {"usv_1"}
    for t0 in (80.0, 120.0, 160.0):
        assert _step(bus, [a, b], t0)[0] is False
        assert _step(bus, [a, b], t0 + 3)[0] is True


def test_skipping_rounds_and_a_receive_without_send():
    g, bus, (a, b), z, v = _team()
    assert a.skip_to(39.0) == 0 and a.next_event_time() == 40.0
    assert a.skip_to(81.0) == 2 and a.next_event_time() == 120.0
    assert a.skip_to(120.0) == 0
    e = _Est(30)                                      # no estimate yet: the prior goes out
    f = MDKC("usv_0", g, _Bus(["usv_0"]).radio("usv_0"), e, n_vehicles=1)
    assert f.receive_phase(40.0)                      # the host skipped send_phase: taken at receive
    np.testing.assert_array_equal(f.mean, np.zeros(30))
    f.mean = np.full(30, 3.0)
    f.send_phase(200.0)
    assert f.receive_phase(200.0) and f.next_event_time() == 240.0   # rounds missed by a long step dropped


def test_iterations_and_options():
    g = _geom()
    e = _Est(30)
    r = _Bus(["a"]).radio("a")
    assert MDKC("a", g, r, e, n_vehicles=3).n_iterations == 3
    assert MDKC("a", g, r, e, n_vehicles=6).n_iterations == 4
    assert MDKC("a", g, r, e, n_vehicles=6, n_iterations="n_vehicles").n_iterations == 6
    assert MDKC("a", g, r, e, n_vehicles=6, n_iterations=np.int64(2)).n_iterations == 2
    assert MDKC("a", g, r, e, n_vehicles=2, round_period_s=10.0, iteration_gap_s=4.0, n_iterations=3).n_iterations == 3
    assert MDKC("a", g, r, e).ks == 0.005 and MDKC("a", g, r, e, ks=0.002).ks == 0.002
    for kw, msg in [({"round_period_s": 0}, "round_period_s must be a positive number of seconds, got 0"),
                    ({"iteration_gap_s": float("nan")}, "iteration_gap_s must be"),
                    ({"max_age_s": "6"}, "max_age_s must be"),
                    ({"iterate_on": "mine"}, "iterate_on must be 'consensus' or 'own', got 'mine'"),
                    ({"n_iterations": True}, "n_iterations must be None, 'n_vehicles' or a positive integer, got True"),
                    ({"n_iterations": 2.0}, "n_iterations must be None"),
                    ({"n_iterations": 0}, "0 iterations 3.0 s apart do not fit a 40.0 s round"),
                    ({"n_iterations": 5, "round_period_s": 12.0}, "5 iterations 3.0 s apart do not fit a 12.0 s round"),
                    ({"q": -0.1}, "q must be >= 0, got -0.1"),
                    ({"min_eigenvalue": 1.0}, r"min_eigenvalue must be a number in \[0, 1\), got 1.0"),
                    ({"dense_max_cells": 0}, "dense_max_cells must be a positive integer, got 0"),
                    ({"strip_cells": True}, "strip_cells must be a positive integer, got True"),
                    ({"strip_cells": 0}, "strip_cells must be a positive integer"),
                    ({"adapt_iterations": 1}, "adapt_iterations must be True or False, got 1"),
                    ({"local": "yes"}, "local must be True or False, got 'yes'")]:
        with pytest.raises(ValueError, match=msg):
            MDKC("a", g, r, e, n_vehicles=2, **kw)
    assert math.isclose(MDKC("a", g, r, e, n_vehicles=2, n_iterations=4, round_period_s=9.01).n_iterations, 4)


# --------------------------------------------------------------------------- the survivors' tests (docs/mutation.md)
def test_rectangles_join_diagonal_cells_span_the_width_and_merge_leftwards():
    act = np.zeros((40, 50), bool)
    act[10, 10] = act[11, 11] = True                              # diagonal neighbours: one object
    assert lf.rectangles(act, 2, quantum=4) == [(7, 15, 7, 15)]
    act[:] = False
    act[5, :] = True                                              # the whole width
    assert lf.rectangles(act, 2, quantum=8) == [(2, 10, 0, 50)]     # rows 3..7 grown to 8; columns clipped
    act[:] = False
    act[10, 30] = act[12, 24] = True                              # the second box (in label order) lies left
    assert lf.rectangles(act, 2, quantum=4) == [(6, 18, 20, 36)]     # (7, 15, 27, 35) and (9, 17, 21, 29)


def test_the_block_size_and_the_halos_fall_off_as_the_docstrings_say():
    from channel_env.onboard.fusion.kernel_precision import dense_fuse

    for ks in (0.005, 0.00125, 0.02):
        kp = KernelPrecision((30, 20), 20.0, ks)
        i = np.arange(30)
        Ai = np.linalg.inv(np.exp(-ks * 400.0 * (i[:, None] - i[None]) ** 2.0))
        rel = np.abs(Ai[15, 15:]) / Ai[15, 15]
        g = next(k for k in range(1, 14) if rel[k + 1] <= 3e-3)
        assert kp.g == (30 if 2 * g >= 30 else g)
    assert lf.fusion_halo(0.2) == 161 and lf.fusion_halo(1.0) == 19   # 0.2: never falls to 1e-8 in the probe
    C, _ = _corr((4, 5), 20.0, 0.005)
    z, v, w = _inputs(20)
    got = dense_fuse(C, z, v, w)
    want = _fuse(C, z, v, w)
    np.testing.assert_allclose(got[0], want[0], rtol=1e-10)
    np.testing.assert_allclose(got[1], want[1], rtol=1e-10)


def test_mdkc_defaults_and_its_fusion_time(monkeypatch):
    g, bus, (a, b), z, v = _team()
    assert a.dense_max_cells == 6000 and a.min_eigenvalue == 1e-3 and a.strip_cells == 32
    assert MDKC("a", g, _Bus(["a"]).radio("a"), _Est(30), n_vehicles=2, min_eigenvalue=0.0).min_eigenvalue == 0.0
    import channel_env.onboard.fusion.mdkc as mdkc_mod

    ticks = iter(np.arange(0.0, 100.0, 0.5))                    # each perf_counter call 0.5 s later
    monkeypatch.setattr(mdkc_mod.time, "perf_counter", lambda: float(next(ticks)))
    _step(bus, [a, b], 40.0)
    _step(bus, [a, b], 43.0)
    assert a.stats["fusions"] == 2 and a.stats["fusion_wall_s"] == pytest.approx(2 * 0.5)


def test_mdkc_fuses_locally_on_a_large_map(monkeypatch):
    monkeypatch.setattr(lf, "MIN_CELLS", 0)
    g = _geom((64, 64))                                          # two 32 x 32 rectangles: half the map
    m = g.n_cells
    z = np.zeros((2, m))
    v = np.ones((2, m))
    z[0, :5], v[0, :5] = 20.0, 0.05                              # data in the first row's corner
    z[1, -5:], v[1, -5:] = 21.0, 0.05                            # and in the last row's
    out = []
    for local in (True, False):
        bus = _Bus(["usv_0", "usv_1"])
        fs = [MDKC(nm, g, bus.radio(nm), _Est(m, z[i], v[i]), n_vehicles=2, local=local, n_iterations=1)
              for i, nm in enumerate(["usv_0", "usv_1"])]
        assert _step(bus, fs, 40.0) == [True, True]
        out.append(fs[0].mean.copy())
    np.testing.assert_allclose(out[0], out[1], atol=1e-8)       # measured 1.9e-9 ft at the cores' edge
