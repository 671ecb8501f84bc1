"""Tests for the mutants of the second mutation run (docs/mutation.md) that the fast test files let
through: ``share_soundings``' receive path (a garbled message's counter, a message of more than
a thousand soundings, duplicates counted across messages, an estimator that bins no cells) and
``cell_kalman``'s sounding path by position. Each fails on its mutant (checked by hand)."""

from __future__ import annotations

import numpy as np
import pytest

from channel_env.onboard import MapGeometry, codec, payloads
from channel_env.onboard.estimators import make_estimator
from channel_env.onboard.fusion.share_soundings import TOPIC, ShareSoundings
from tests.conftest import straight_map

_KINDS = {"seq0": "i8", "t": "f4", "x": "f4", "y": "f4", "depth": "f4", "cell": "u4"}


class _Inbox:
    """A radio stand-in that delivers the given messages at the next receive."""

    def __init__(self, msgs=()):
        self.msgs = list(msgs)

    def receive(self, topic):
        assert topic == TOPIC
        out, self.msgs = self.msgs, []
        return out


def _geometry():
    return MapGeometry.from_bathymetry(straight_map())


def _msg(fields, k=0, src="usv_1"):
    return codec.Message(src, "all", TOPIC, payloads.pack(fields, _KINDS), k)


def _soundings(g, seq0, cells, depth=20.0):
    xy = g.centers_xy[cells]
    n = len(cells)
    return {"seq0": seq0, "t": np.arange(n, dtype=float), "x": xy[:, 0], "y": xy[:, 1],
            "depth": np.full(n, depth), "cell": np.asarray(cells)}


def test_a_first_message_with_mismatched_lengths_counts_one_garbled():
    g = _geometry()
    short_t = {**_soundings(g, 0, [0, 1]), "t": np.ones(1)}  # one time for two soundings
    inbox = _Inbox([_msg(short_t)])
    fusion = ShareSoundings("usv_0", g, inbox, make_estimator("cell_kalman", g), n_vehicles=2)
    fusion.receive_phase(1.0)
    assert fusion.stats["garbled"] == 1 and fusion.stats["soundings_received"] == 0
    inbox.msgs = [_msg({**_soundings(g, 2, [0]), "cell": np.array([g.n_cells])}, 1)]  # a cell off the map
    fusion.receive_phase(2.0)
    assert fusion.stats["garbled"] == 2


def test_a_message_of_thousands_of_soundings_is_applied_whole_and_once():
    g = _geometry()
    n = 3000
    cells = np.arange(n) % g.n_cells
    inbox = _Inbox([_msg(_soundings(g, 0, cells))])
    est = make_estimator("cell_kalman", g)
    fusion = ShareSoundings("usv_0", g, inbox, est, n_vehicles=2)
    fusion.receive_phase(1.0)
    assert fusion.stats["soundings_received"] == n and fusion.stats["duplicates"] == 0
    np.testing.assert_array_equal(est.count, np.bincount(cells, minlength=g.n_cells))
    # the same ids again, then half new and half old: duplicates add up across messages
    inbox.msgs = [_msg(_soundings(g, 0, cells[:10]), 1), _msg(_soundings(g, n - 5, cells[:10]), 2)]
    fusion.receive_phase(2.0)
    assert fusion.stats["duplicates"] == 15 and fusion.stats["soundings_received"] == n + 5
    assert fusion.stats["messages_used"] == 3


def test_an_estimator_that_bins_no_cells_gets_each_new_soundings_time_position_and_depth():
    g = _geometry()

    class Recorder:
        bins_cells = False
        prior = (np.zeros(g.n_cells), np.ones(g.n_cells))

        def __init__(self):
            self.calls = []

        def add(self, t, xy, depth_ft):
            self.calls.append((t, xy, depth_ft))

        def estimate(self, t):
            return None

    rec = Recorder()
    f = _soundings(g, 0, [3, 7, 11], depth=21.5)
    f["t"] = np.array([1.5, 2.5, 3.5])
    inbox = _Inbox([_msg(f), _msg({**f, "seq0": 2}, 1)])  # the second repeats id 2 and adds 3, 4
    fusion = ShareSoundings("usv_0", g, inbox, rec, n_vehicles=2)
    fusion.receive_phase(1.0)
    assert len(rec.calls) == 2
    t, xy, d = rec.calls[0]
    np.testing.assert_array_equal(t, [1.5, 2.5, 3.5])
    np.testing.assert_allclose(xy, g.centers_xy[[3, 7, 11]].astype(np.float32))
    assert xy.shape == (3, 2) and xy.dtype == float and d.dtype == float
    np.testing.assert_array_equal(d, [21.5] * 3)
    t, xy, d = rec.calls[1]
    np.testing.assert_array_equal(t, [2.5, 3.5])
    np.testing.assert_allclose(xy, g.centers_xy[[7, 11]].astype(np.float32))
    assert fusion.stats["duplicates"] == 1 and fusion.stats["soundings_received"] == 5
    assert fusion.sounded[[3, 7, 11]].all() and fusion.sounded.sum() == 3


def test_cell_kalman_adds_soundings_by_position_and_ignores_those_off_the_map():
    g = _geometry()
    est = make_estimator("cell_kalman", g, noise_var_ft2=4.0, prior_var_ft2=25.0)
    c = g.centers_xy
    xy = np.array([c[5], c[5] + 3.0, c[12], [-1e4, -1e4]])  # two in cell 5, one in 12, one off the map
    est.add(np.zeros(4), xy, np.array([10.0, 14.0, 30.0, 99.0]))
    est.add(np.ones(1), c[12], np.array([32.0]))  # one sounding as a bare (x, y) pair
    mean, var = est.estimate(2.0)
    v5 = 1.0 / (1 / 25.0 + 2 / 4.0)
    v12 = 1.0 / (1 / 25.0 + 2 / 4.0)
    assert mean[5] == pytest.approx(v5 * 24.0 / 4.0) and var[5] == pytest.approx(v5)
    assert mean[12] == pytest.approx(v12 * 62.0 / 4.0) and var[12] == pytest.approx(v12)
    others = np.ones(g.n_cells, bool)
    others[[5, 12]] = False
    assert (mean[others] == 0).all() and (var[others] == 25.0).all()


def test_soundings_wait_for_the_share_time_and_go_out_once_with_their_ids():
    g = _geometry()

    class Outbox(_Inbox):
        def __init__(self):
            super().__init__()
            self.sent = []

        def send(self, payload, topic):
            self.sent.append((payload, topic))

    radio = Outbox()
    fusion = ShareSoundings("usv_0", g, radio, make_estimator("cell_kalman", g), n_vehicles=2,
                            share_period_s=10.0, map_period_s=40.0)
    xy = g.centers_xy[[2, 3, 4]]
    fusion.on_own_soundings(np.array([1.0, 2.0, 3.0]), xy, np.array([20.0, 21.0, 22.5]))
    fusion.send_phase(5.0)  # before the share time: nothing goes out
    assert radio.sent == [] and fusion.next_event_time() == 10.0
    fusion.send_phase(10.0)
    assert len(radio.sent) == 1 and radio.sent[0][1] == TOPIC and fusion.next_event_time() == 20.0
    f = payloads.unpack(radio.sent[0][0])
    assert f["seq0"][0] == 0 and list(f["cell"]) == [2, 3, 4] and list(f["depth"]) == [20.0, 21.0, 22.5]
    np.testing.assert_allclose(np.stack([f["x"], f["y"]], 1), xy.astype(np.float32))
    # the documented wire types: 18 bytes a sounding
    assert {k: v.dtype.str for k, v in f.items()} == {"seq0": "<i8", "t": "<f4", "x": "<f4", "y": "<f4",
                                                      "depth": "<f4", "cell": "<u4"}
    for k, t_ in enumerate([11.0, 21.0]):
        fusion.on_own_soundings(np.array([t_]), xy[:1], np.array([22.0]))
        fusion.send_phase(20.0 + 10 * k)
    assert [payloads.unpack(p)["seq0"][0] for p, _ in radio.sent] == [0, 3, 4]


def test_receive_phase_publishes_an_epoch_at_map_times_only():
    g = _geometry()
    fusion = ShareSoundings("usv_0", g, _Inbox(), make_estimator("cell_kalman", g), n_vehicles=2,
                            map_period_s=40.0)
    assert fusion.receive_phase(39.0) is False and fusion.stats["epochs"] == 0
    assert fusion.receive_phase(40.0) is True and fusion.stats["epochs"] == 1
    assert fusion._next_map == 80.0 and fusion.receive_phase(41.0) is False
    assert fusion.receive_phase(80.0) is True and fusion.stats["epochs"] == 2


def test_receive_phase_asks_the_estimator_at_the_map_time_and_keeps_its_estimate():
    g = _geometry()

    class Clocked:
        bins_cells = True
        prior = (np.zeros(g.n_cells), np.ones(g.n_cells))

        def __init__(self):
            self.asked = []

        def estimate(self, t):
            self.asked.append(t)
            return np.full(g.n_cells, t), np.full(g.n_cells, 2.0)

    est = Clocked()
    fusion = ShareSoundings("usv_0", g, _Inbox(), est, n_vehicles=2, map_period_s=40.0)
    fusion.receive_phase(40.0)
    assert est.asked == [40.0] and (fusion.mean == 40.0).all() and (fusion.var == 2.0).all()


def test_share_soundings_arguments_and_what_it_queues():
    g = _geometry()
    rng = np.random.default_rng(1)
    f = ShareSoundings("usv_3", g, _Inbox(), make_estimator("cell_kalman", g), n_vehicles=2, rng=rng,
                       map_period_s=30.0)
    assert f.owner == "usv_3" and f.rng is rng and f.share_period_s == 30.0 and f.map_period_s == 30.0
    assert ShareSoundings("usv_0", g, _Inbox(), f.estimator, share_period_s=0.5, map_period_s=0.5).map_period_s == 0.5
    for bad in (0, -1.0, float("inf"), float("nan"), "10"):
        with pytest.raises(ValueError, match=rf"^map_period_s must be a positive number of seconds, got {bad!r}$"):
            ShareSoundings("usv_0", g, _Inbox(), make_estimator("cell_kalman", g), share_period_s=10.0,
                          map_period_s=bad)
    with pytest.raises(ValueError, match=r"^share_period_s must be a positive number of seconds, got 0$"):
        ShareSoundings("usv_0", g, _Inbox(), make_estimator("cell_kalman", g), share_period_s=0)
    with pytest.raises(TypeError, match="bogus"):
        ShareSoundings("usv_0", g, _Inbox(), make_estimator("cell_kalman", g), bogus=1)
    xy = g.centers_xy[[1, 2]]
    alone = ShareSoundings("usv_0", g, _Inbox(), make_estimator("cell_kalman", g))  # one vehicle by default
    alone.on_own_soundings(np.ones(2), xy, np.ones(2))
    f.on_own_soundings(np.zeros(0), np.zeros((0, 2)), np.zeros(0))
    assert alone._queue == [] and f._queue == []  # alone: nothing to share; no soundings: nothing queued
    f.on_own_soundings(np.ones(2), xy, np.ones(2), cells=np.array([7, 9]))  # the caller's cells win
    f.on_own_soundings(np.ones(2), xy, np.ones(2))
    assert [list(q[3]) for q in f._queue] == [[7, 9], [1, 2]]


def test_skip_to_drops_the_rounds_before_the_time_and_counts_them():
    g = _geometry()
    fusion = ShareSoundings("usv_0", g, _Inbox(), make_estimator("cell_kalman", g), n_vehicles=2,
                            share_period_s=15.0, map_period_s=40.0)
    assert fusion.skip_to(95.0) == 2  # the map rounds of 40 s and 80 s
    assert (fusion._next_map, fusion._next_share) == (120.0, 105.0) and fusion.next_event_time() == 105.0
    assert fusion.skip_to(120.0) == 0  # a round at the time itself is kept
    assert fusion._next_map == 120.0 and fusion._next_share == 120.0
    assert fusion.skip_to(10.0) == 0 and fusion._next_map == 120.0  # never backwards
    assert fusion.skip_to(200.0 + 1e-12) == 2 and fusion._next_map == 200.0  # within the tolerance


def test_cell_kalman_defaults_and_its_argument_checks():
    g = _geometry()
    rng = np.random.default_rng(3)
    est = make_estimator("cell_kalman", g, rng=rng)
    assert est.rng is rng and est.noise_var_ft2 == 1.0 and est.prior_var_ft2 == 1.0e4
    est.add_cells(np.array([4]), np.array([20.0]))
    mean, var = est.estimate(0.0)
    assert var[4] == pytest.approx(1.0 / (1e-4 + 1.0)) and mean[4] == pytest.approx(20.0 * var[4])
    assert make_estimator("cell_kalman", g, prior_var_ft2=0.5).prior_var_ft2 == 0.5
    with pytest.raises(ValueError, match=r"^prior_var_ft2 must be > 0, got 0$"):
        make_estimator("cell_kalman", g, prior_var_ft2=0)
    with pytest.raises(TypeError, match="unknown option.*'bogus'"):
        make_estimator("cell_kalman", g, bogus=1)


def test_payloads_default_types_every_code_and_the_errors():
    data = payloads.pack({"i": np.array([1, -2]), "b": np.array([True, False]), "f": 2.5, "e": np.zeros(0)})
    out = payloads.unpack(data)
    assert {k: v.dtype.str for k, v in out.items()} == {"i": "<i8", "b": "|u1", "f": "<f8", "e": "<f8"}
    assert list(out["i"]) == [1, -2] and list(out["b"]) == [1, 0] and list(out["f"]) == [2.5] and out["e"].size == 0
    codes = ["f4", "f8", "i4", "i8", "u1", "u2", "u4"]
    out = payloads.unpack(payloads.pack({c: np.array([3, 7]) for c in codes}, {c: c for c in codes}))
    assert list(out) == codes and all(list(v) == [3, 7] and v.dtype.str[1:] == c for c, v in out.items())
    assert len(payloads.pack({"ab": np.arange(3)}, {"ab": "u2"})) == 4 + 1 + 2 + 2 + 4 + 6
    with pytest.raises(codec.CodecError, match=r"^unknown dtype code 'f2' for field 'x'$"):
        payloads.pack({"x": 1.0}, {"x": "f2"})
    good = payloads.pack({"x": np.arange(2.0)})
    with pytest.raises(codec.CodecError, match="^payload does not start with the CP1 tag$"):
        payloads.unpack(b"CP2" + good[3:])
    with pytest.raises(codec.CodecError, match=r"^payload truncated inside field 'x'$"):
        payloads.unpack(good[:-1])
    with pytest.raises(codec.CodecError, match=r"^payload has 2 trailing bytes$"):
        payloads.unpack(good + b"\x00\x00")
    with pytest.raises(codec.CodecError, match=r"^payload field 'x' has unknown dtype code 'zz'$"):
        payloads.unpack(good.replace(b"f8", b"zz"))
    with pytest.raises(codec.CodecError, match=r"^malformed payload \("):
        payloads.unpack(good[:8])


def test_payloads_carry_up_to_255_fields_and_names_of_255_characters():
    many = {f"f{k}": np.array([k]) for k in range(200)}
    assert {k: list(v) for k, v in payloads.unpack(payloads.pack(many)).items()} == {k: list(v) for k, v in many.items()}
    long = "n" * 255
    assert list(payloads.unpack(payloads.pack({long: np.arange(2.0)}))[long]) == [0.0, 1.0]


def test_outlier_gate_median_limits_and_groups():
    from channel_env.onboard.outlier_gate import OutlierGate, _median

    rng = np.random.default_rng(0)
    for n in range(1, 10):
        a = rng.normal(size=n)
        assert _median(a) == pytest.approx(np.median(a))
    keep = OutlierGate(2.0, 5.0)(np.zeros(5, int), [10, 10, 10, 10, 18])  # floor k * sd = 10 ft
    assert keep.all()
    assert list(OutlierGate(1.0, 5.0)(np.zeros(3, int), [10, 10, 40])) == [True, True, False]  # 3 suffice
    assert OutlierGate(1.0, 5.0)(np.zeros(5, int), [10, 10, 10, 10, 15]).all()  # at the limit: kept
    # cells 0 and 1 interleaved: each has fewer than 3 readings, so nothing is gated
    assert OutlierGate(1.0, 5.0)(np.array([0, 1, 0]), [10, 50, 10]).all()
    keep = OutlierGate(1.0, 5.0)(np.array([0, 0, 1, 1, 1]), [10, 10, 40, 10, 10])  # cell 1 as one group
    assert list(keep) == [True, True, False, True, True]
    gate = OutlierGate(1.0, 5.0)
    for _ in range(12):
        gate(np.zeros(1, int), [10.0])
    assert len(gate.recent[0]) == 8
