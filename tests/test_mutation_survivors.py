"""Tests for the mutants that survived the mutation run (docs/mutation.md): the codec's edges and the
fault plan's, each a bug a user would pay for (a message id 0 dropped, a chunk past the count
accepted, two senders' chunks mixed, a failure or a range change applied early or not at all, a
blacked-out vehicle still heard, a navigation jitter that is ignored or biased)."""

from __future__ import annotations

import numpy as np
import pytest

import channel_env.config  # noqa: F401  (test_faults' _plan uses it)
from channel_env.onboard import codec
from channel_env.onboard.codec import CodecError, Reassembler, encode, parse_chunk
from tests.test_faults import _medium, _plan


def _one(chunks, t=5.0, t_sent=4.0):
    r = Reassembler()
    out = [r.feed(c, t, t_sent) for c in chunks]
    assert all(m is None for m in out[:-1])
    return out[-1]


# --------------------------------------------------------------------------- codec
def test_message_id_zero_round_trips_with_its_times():
    m = _one(encode("usv_0", "map", b"hello", 0))
    assert (m.src, m.dest, m.topic, m.payload, m.msg_id) == ("usv_0", "all", "map", b"hello", 0)
    assert (m.t_sent, m.t_received) == (4.0, 5.0)


def test_a_chunk_index_at_or_past_its_count_is_garbled():
    (good,) = encode("usv_0", "map", b"hello", 7)
    head, pos, crc, piece = good.rsplit("|", 3)
    assert pos == "0/1"
    for bad in ("1/1", "2/1", "-1/1"):
        with pytest.raises(CodecError, match="garbled chunk index"):
            parse_chunk(f"{head}|{bad}|{crc}|{piece}")
    with pytest.raises(CodecError, match="garbled chunk body"):
        parse_chunk(f"{head}|{pos}|{crc[:7]}|{piece}")  # a 7-digit CRC, a valid body


def test_interleaved_chunks_of_two_senders_reassemble_apart():
    a = encode("usv_0", "map", bytes(range(200)), 3, chunk_chars=60)
    b = encode("usv_1", "map", bytes(range(200, 0, -1)), 3, chunk_chars=60)
    assert len(a) > 2 and len(b) > 2
    r = Reassembler()
    done = [m for pair in zip(a, b) for m in (r.feed(pair[0]), r.feed(pair[1])) if m is not None]
    assert {m.src: m.payload for m in done} == {"usv_0": bytes(range(200)), "usv_1": bytes(range(200, 0, -1))}


@pytest.mark.parametrize("field", ["crc", "count", "topic"])
def test_a_chunk_that_disagrees_with_its_siblings_is_refused(field):
    first, second = encode("usv_0", "map", bytes(100), 9, chunk_chars=80)[:2]
    p = second.split("|")
    p[{"crc": 6, "count": 5, "topic": 3}[field]] = {"crc": "0badc0de", "count": "1/9", "topic": "other"}[field]
    r = Reassembler()
    assert r.feed(first) is None
    with pytest.raises(CodecError, match="does not match its other chunks"):
        r.feed("|".join(p))
    assert r.pending == 0


def test_codec_errors_name_the_problem_and_quote_the_chunk():
    with pytest.raises(CodecError, match="^chunk must be str, got int$"):
        parse_chunk(12)
    long = "XX1|" + "a" * 100
    with pytest.raises(CodecError) as e:
        parse_chunk(long)
    assert str(e.value).startswith("garbled chunk (expected 8 '|' fields starting CE1)")
    assert str(e.value).endswith(repr(long[:60]))
    (good,) = encode("usv_0", "map", b"x" * 40, 1)
    f = good.split("|")
    for k, what in ((1, "source"), (2, "destination"), (3, "topic")):
        bad = f.copy()
        bad[k] = "no spaces"
        with pytest.raises(CodecError, match=f"^{what} 'no spaces' is not a name"):
            parse_chunk("|".join(bad))
    bad = f.copy()
    bad[4] = "one"
    with pytest.raises(CodecError) as e:
        parse_chunk("|".join(bad))
    assert str(e.value) == f"garbled chunk header (msg id / index): {'|'.join(bad)[:60]!r}"
    bad = f.copy()
    bad[5] = "3/2"
    with pytest.raises(CodecError) as e:
        parse_chunk("|".join(bad))
    assert str(e.value) == f"garbled chunk index '3/2' in {'|'.join(bad)[:60]!r}"
    bad = f.copy()
    bad[7] = "not base64!"
    with pytest.raises(CodecError) as e:
        parse_chunk("|".join(bad))
    assert str(e.value) == f"garbled chunk body in {'|'.join(bad)[:60]!r}"
    r = Reassembler()
    with pytest.raises(CodecError, match="^message 1 from usv_0: payload is not valid base64"):
        r.feed("|".join([*f[:7], "QQ="]))
    first, second = encode("usv_0", "map", bytes(100), 9, chunk_chars=80)[:2]
    r.feed(first)
    with pytest.raises(CodecError, match=r"^chunk 1/\d+ of message 9 from usv_0 does not match its other chunks$"):
        r.feed(second.replace("|map|", "|other|"))
    assert codec.BROADCAST == "all"


# --------------------------------------------------------------------------- fault plan
def test_a_failure_is_due_at_its_time_not_before():
    plan = _plan(vehicle_failures={"usv_1": 600.0})
    assert plan.due(599.5) == [] and plan.due(599.99) == []
    assert plan.due(600.0) == [1] and plan.next_failure() == np.inf


def test_a_one_step_range_schedule_applies_from_its_time():
    plan = _plan(comms_range_m=50.0, comms_range_schedule=[[100, 150]])
    assert [plan.range_at(t) for t in (0.0, 99.9, 100.0, 500.0)] == [50.0, 50.0, 150.0, 150.0]


def test_a_blacked_out_vehicle_neither_sends_nor_receives():
    med, clock = _medium(faults=_plan(link_blackouts=[[30, 40, "usv_2"]]))
    clock["t"] = 35.0
    med.send(2, b"x", "t", None)
    for j in range(3):
        med.deliver(j)
    assert med.totals()["messages_received"] == 0 and med.radios[2].counts["dropped_blackout"] == 2
    med.radios[2].send_node_report(400.0, 0.0, 0)
    assert "usv_2" not in med.radios[0].node_reports() and "usv_2" not in med.radios[1].node_reports()


def test_navigation_jitter_is_unbiased_with_the_configured_spread():
    plan = _plan(nav_jitter_std_m=0.5)
    xy = np.zeros((20000, 2))
    d = plan.attributed_xy(xy, np.random.default_rng(1)) - xy
    assert abs(d.mean()) < 0.02 and d.std() == pytest.approx(0.5, rel=0.03)
    assert plan.attributed_xy(xy[:3], np.random.default_rng(1)).shape == (3, 2)
    still = xy[:3] + 1.0
    assert _plan(nav_jitter_std_m=0.0).attributed_xy(still, np.random.default_rng(1)) is still


# --------------------------------------------------------------------------- geometry and wake-ups
def test_xy_to_flat_maps_every_cell_centre_to_its_index_and_outside_to_minus_one():
    from channel_env.onboard import MapGeometry
    from tests.conftest import straight_map

    g = MapGeometry.from_bathymetry(straight_map(rotation_deg=20.0))
    xy = g.centers_xy
    np.testing.assert_array_equal(g.xy_to_flat(xy[:, 0], xy[:, 1]), np.arange(g.n_cells))
    far = xy[0] + 1e4
    assert g.xy_to_flat(np.array([far[0]]), np.array([far[1]])).tolist() == [-1]
    assert [g.point_to_flat(*xy[k]) for k in range(0, g.n_cells, 7)] == list(range(0, g.n_cells, 7))


def test_wake_at_schedules_a_future_time_only_and_names_a_bad_one():
    med, clock = _medium()
    clock["t"] = 10.0
    med.radios[0].wake_at(10.0)  # now: nothing to wake for
    assert med.next_wake() == np.inf
    med.radios[0].wake_at(10.5)
    med.radios[1].wake_at(12.0)
    assert med.next_wake() == 10.5 and med.pop_wakes(11.0) == [0] and med.next_wake() == 12.0
    with pytest.raises(ValueError, match="^wake_at needs a finite time, got nan$"):
        med.radios[0].wake_at(float("nan"))


def test_share_soundings_counts_each_garbled_message_once():
    from channel_env.onboard import MapGeometry, payloads
    from channel_env.onboard.estimators import make_estimator
    from channel_env.onboard.fusion.share_soundings import TOPIC, ShareSoundings
    from tests.conftest import straight_map

    class Inbox:
        def __init__(self, msgs):
            self.msgs = msgs

        def receive(self, topic):
            assert topic == TOPIC
            out, self.msgs = self.msgs, []
            return out

    g = MapGeometry.from_bathymetry(straight_map())
    good = {"seq0": 0, "t": np.ones(2), "x": np.ones(2), "y": -np.ones(2), "depth": np.full(2, 20.0),
            "cell": np.array([0, 1])}
    kinds = {"seq0": "i8", "t": "f4", "x": "f4", "y": "f4", "depth": "f4", "cell": "u4"}
    bad_cell = payloads.pack({**good, "cell": np.array([0, g.n_cells])}, kinds)  # a cell off the map
    short_t = payloads.pack({**good, "t": np.ones(1)}, kinds)  # one time for two soundings
    msgs = [codec.Message("usv_1", "all", TOPIC, p, k) for k, p in
            enumerate([b"not a payload", payloads.pack(good, kinds), bad_cell, b"\x00" * 7, short_t])]
    fusion = ShareSoundings("usv_0", g, Inbox(msgs), make_estimator("cell_kalman", g), n_vehicles=2)
    fusion.receive_phase(1.0)
    assert fusion.stats["garbled"] == 4 and fusion.stats["duplicates"] == 0


def test_prune_forgets_partial_messages_older_than_the_age_only():
    r = Reassembler()
    old = encode("usv_0", "map", bytes(100), 1, chunk_chars=80)
    new = encode("usv_1", "map", bytes(100), 1, chunk_chars=80)
    r.feed(old[0], t=10.0)
    r.feed(new[0], t=50.0)
    assert r.pending == 2 and r.prune(60.0, max_age_s=30.0) == 1 and r.pending == 1
    assert r.prune(80.0, max_age_s=30.0) == 0  # 30 s old: not older than the age
    m = [r.feed(c, t=55.0) for c in new[1:]][-1]
    assert m is not None and m.src == "usv_1"
