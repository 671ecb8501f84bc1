"""Sonar, radio, codec and the onboard belief (cell_kalman + share_soundings)."""

from __future__ import annotations

import ast
import pathlib

import numpy as np
import pytest

import channel_env
from channel_env.onboard import codec, payloads
from channel_env.sim.radio import RadioMedium
from channel_env.sim.sonar import Sonar
from tests.conftest import make_env, random_actions, simulator, straight_map


# ----------------------------------------------------------------- sonar
def test_sonar_ticks_on_a_global_10hz_clock():
    s = Sonar()
    np.testing.assert_allclose(s.sample_times(0.0, 0.35), [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(s.sample_times(8.3333, 8.6), [8.4, 8.5])
    assert s.sample_times(1.0, 1.0).size == 0
    # Consecutive moves share the clock without gaps or duplicates.
    a, b = s.sample_times(0.0, 8.3333333), s.sample_times(8.3333333, 16.6666667)
    np.testing.assert_allclose(np.diff(np.concatenate([a, b])), 0.1)


def test_sonar_noise_dropout_and_outliers():
    rng = np.random.default_rng(0)
    t = np.arange(20000) / 10
    d, c = Sonar(noise_std_ft=1.0).read(t, np.full(t.size, 20.0), rng)
    assert abs(d.mean() - 20.0) < 0.03 and abs(d.std() - 1.0) < 0.02 and (c == 100).all()
    d, c = Sonar(noise_std_ft=0.0, dropout_prob=0.25).read(t, np.full(t.size, 20.0), rng)
    lost = c == 0
    assert abs(lost.mean() - 0.25) < 0.02 and (d[lost] == -1).all() and (d[~lost] == 20.0).all()
    d, c = Sonar(noise_std_ft=0.0, outlier_prob=0.1, outlier_std_ft=10.0).read(t, np.full(t.size, 20.0), rng)
    assert abs((d != 20.0).mean() - 0.1) < 0.02 and (c == 100).all()


def test_readings_along_a_track_are_the_cells_under_it():
    env = make_env(n_vehicles=1, sonar_noise_std_ft=0.0, map_period_s=1e6)
    env.reset(seed=0, options={"start_poses": [(0, 2, 4)]})
    for _ in range(3):
        env.step({"usv_0": 1})
    view = env.unwrapped.onboard("usv_0")
    counts = view.sample_count
    # 3 moves of 8.33 s = 250 readings: the first half move in row 0, then rows 1-2, half a move in row 3.
    assert counts.sum() == 250
    col = counts[:4, 2]
    assert abs(col[0] - 42) <= 1 and abs(col[1] - 83.5) <= 1 and abs(col[2] - 83.5) <= 1 and abs(col[3] - 41) <= 1
    assert counts[:, [0, 1, 3, 4, 5, 6, 7, 8, 9]].sum() == 0


# ----------------------------------------------------------------- codec
def test_codec_round_trip_and_chunk_limit():
    rng = np.random.default_rng(1)
    payload = rng.bytes(5000)
    chunks = codec.encode("usv_0", "mdkc", payload, 7, chunk_chars=1000)
    assert len(chunks) > 5 and all(len(c) <= 1000 for c in chunks)
    assert all("," not in c and '"' not in c and "#" not in c for c in chunks)
    r = codec.Reassembler()
    out = [r.feed(c) for c in reversed(chunks)]
    msg = out[-1]
    assert all(o is None for o in out[:-1]) and msg.payload == payload and msg.src == "usv_0"
    assert msg.topic == "mdkc" and msg.msg_id == 7 and msg.dest == "all"


@pytest.mark.parametrize("garbled", [
    "hello", "CE1|usv_0|all|t|1|0/1|zzzzzzzz|AAAA", "CE1|usv 0|all|t|1|0/1|00000000|AAAA",
    "CE1|usv_0|all|t|x|0/1|00000000|AAAA", "CE1|usv_0|all|t|1|3/2|00000000|AAAA",
    "CE1|usv_0|all|t|1|0/1|00000000|AA*A",
])
def test_garbled_chunks_raise_a_codec_error(garbled):
    with pytest.raises(codec.CodecError):
        codec.Reassembler().feed(garbled)


def test_corrupted_payload_fails_its_crc():
    (chunk,) = codec.encode("a", "t", b"hello world", 1)
    head, body = chunk.rsplit("|", 1)
    bad = head + "|" + ("B" if body[0] != "B" else "C") + body[1:]
    with pytest.raises(codec.CodecError, match="CRC"):
        codec.Reassembler().feed(bad)


def test_payload_pack_round_trip_and_errors():
    data = payloads.pack({"z": np.arange(5.0), "n": 3}, {"z": "f4", "n": "i4"})
    out = payloads.unpack(data)
    np.testing.assert_array_equal(out["z"], np.arange(5.0, dtype=np.float32))
    assert out["n"][0] == 3
    with pytest.raises(codec.CodecError, match="truncated"):
        payloads.unpack(data[:-3])
    with pytest.raises(codec.CodecError, match="CP1"):
        payloads.unpack(b"XYZ" + data[3:])


# ----------------------------------------------------------------- radio
def _medium(pos, t=0.0, **kw):
    return RadioMedium(["a", "b", "c"], lambda _t: np.asarray(pos, float), np.random.default_rng(0),
                       clock=lambda: t, **kw)


def test_delivery_iff_in_range_at_send_time():
    m = _medium([[0, 0], [99, 0], [101, 0]], comms_range_m=100.0)
    assert m.radios[0].send(b"hi", "x")
    assert [x.payload for x in m.radios[1].receive("x")] == [b"hi"]
    assert m.radios[2].receive("x") == []
    assert m.radios[1].receive("x") == []  # each message once
    assert m.radios[0].counts["dropped_range"] == 1


def test_directed_messages_and_unknown_destination():
    m = _medium([[0, 0], [1, 0], [2, 0]])
    m.radios[0].send(b"only-c", "x", dest="c")
    assert m.radios[1].receive("x") == [] and m.radios[2].receive("x")[0].payload == b"only-c"
    with pytest.raises(ValueError, match="unknown destination"):
        m.radios[0].send(b"x", "x", dest="zz")


def test_drop_probability_latency_and_size_limit():
    m = _medium([[0, 0], [1, 0], [2, 0]], drop_prob=0.3)
    for _ in range(1000):
        m.radios[0].send(b"x", "x")
    got = len(m.radios[1].receive("x"))
    assert 620 < got < 780
    clock = {"t": 0.0}
    m = RadioMedium(["a", "b"], lambda _t: np.zeros((2, 2)), np.random.default_rng(0), clock=lambda: clock["t"],
                    latency_s=1.5, max_message_bytes=200)
    m.radios[0].send(b"x", "x")
    assert m.radios[1].receive("x") == []
    clock["t"] = 1.5
    assert len(m.radios[1].receive("x")) == 1
    assert not m.radios[0].send(b"y" * 500, "x")
    assert m.radios[0].counts["dropped_size"] == 1


def test_garbled_wire_traffic_is_counted_and_dropped():
    m = _medium([[0, 0], [1, 0], [2, 0]])
    m.radios[1].feed_raw("CE1|garbage", 0.0)
    m.radios[0].send(b"ok", "x")
    assert [x.payload for x in m.radios[1].receive("x")] == [b"ok"]
    assert m.radios[1].counts["garbled"] == 1


def test_bytes_counted_are_the_wire_chunks():
    m = _medium([[0, 0], [1, 0], [2, 0]], chunk_chars=200)
    payload = bytes(1000)
    m.radios[0].send(payload, "x")
    chunks = codec.encode("a", "x", payload, 0, chunk_chars=200)
    assert m.radios[0].counts["bytes_sent"] == codec.wire_bytes(chunks)


# ----------------------------------------------------------------- onboard belief
def test_cell_kalman_converges_to_the_sample_mean():
    env = make_env(n_vehicles=1, map_period_s=1e6)
    env.reset(seed=0, options={"start_poses": [(0, 4, 4)]})
    for _ in range(6):
        env.step({"usv_0": 1})
    est = simulator(env).onboard[0].estimator
    mean, var = est.estimate(50.0)
    n = est.count
    measured = n > 0
    assert measured.sum() == 7
    np.testing.assert_allclose(mean[measured], est.total[measured] / n[measured], rtol=2e-4)
    assert (mean[~measured] == 0).all() and (var[~measured] == 1e4).all()
    np.testing.assert_allclose(var[measured], 1.0 / (1e-4 + n[measured]), rtol=1e-12)


def test_teammates_soundings_reach_the_belief_once():
    env = make_env(n_vehicles=2, map_period_s=40.0, sonar_noise_std_ft=0.0)
    env.reset(seed=0, options={"start_poses": [(0, 1, 4), (0, 8, 4)]})
    while env.unwrapped.mission_time_s < 45.0:
        env.step({"usv_0": 1, "usv_1": 1})
    m = simulator(env)
    v0, v1 = env.unwrapped.onboard("usv_0"), env.unwrapped.onboard("usv_1")
    assert v0.version == v1.version == 1
    # Both beliefs hold both tracks, and the same numbers.
    assert v0.mean[2, 8] == pytest.approx(12.0, abs=1e-3) and v1.mean[2, 1] == pytest.approx(12.0, abs=1e-3)
    np.testing.assert_allclose(v0.mean, v1.mean, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(v0.var, v1.var, rtol=1e-12)
    # 40 s x 10 Hz = 400 readings per vehicle before the epoch, none counted twice.
    measured = v0.var < 1.0
    noise_var = 1e-6  # sonar_noise_std_ft=0 is floored at 1e-3 ft for the filter
    assert int(np.round(((1.0 / v0.var[measured] - 1e-4) * noise_var).sum())) == 2 * 400
    # A duplicate delivery is ignored.
    est1 = m.onboard[1].estimator
    before = est1.count.sum()
    queued = sum(len(q[0]) for q in m.onboard[0].fusion._queue)  # readings since the 40 s share
    m.onboard[0].fusion._queue.append((np.array([1.0]), np.array([[30.0, -30.0]]), np.array([5.0]), np.array([11])))
    m.onboard[0].fusion._seq -= 1  # resend sequence number 799: already applied by the receiver
    m.onboard[0].fusion._next_share = m.t
    m.onboard[0].send_phase(m.t)
    m.onboard[1].fusion.receive_phase(m.t)
    assert est1.count.sum() == before + queued
    assert m.onboard[1].fusion.stats["duplicates"] == 1


def test_belief_view_is_read_only_and_versions_advance():
    env = make_env(n_vehicles=1, map_period_s=40.0)
    env.reset(seed=0)
    view = env.unwrapped.onboard("usv_0")
    with pytest.raises(ValueError):
        view.mean[0, 0] = 99.0
    with pytest.raises(AttributeError):
        view.mean = None
    versions = []
    rng = np.random.default_rng(0)
    obs = env.reset(seed=0)[0]
    view = env.unwrapped.onboard("usv_0")
    while env.agents and env.unwrapped.mission_time_s < 130:
        obs, *_ = env.step(random_actions(env, obs, rng))
        versions.append((env.unwrapped.mission_time_s, view.version))
    assert [v for t, v in versions if t < 40] == [0] * len([t for t, _ in versions if t < 40])
    assert versions[-1][1] == 3 and view.t_updated == 120.0


def test_node_reports_fill_the_teammate_channel():
    env = make_env(n_vehicles=2, comms_range_m=5000.0)
    obs, _ = env.reset(seed=0, options={"start_poses": [(0, 1, 4), (0, 4, 4)]})
    view0 = env.unwrapped.onboard("usv_0")
    assert set(view0.teammates) == {"usv_1"}
    split = channel_env.observation.split_observation(obs["usv_0"]["observation"], env.unwrapped.config)
    assert split["window"][6, 5, 8] == 1.0 and split["window"][6].sum() == 1.0
    env = make_env(n_vehicles=2, comms_range_m=10.0)
    obs, _ = env.reset(seed=0, options={"start_poses": [(0, 1, 4), (0, 4, 4)]})
    assert env.unwrapped.onboard("usv_0").teammates == {}
    assert channel_env.observation.split_observation(obs["usv_0"]["observation"], env.unwrapped.config)["window"][6].sum() == 0


def test_onboard_package_imports_nothing_from_the_simulator():
    root = pathlib.Path(channel_env.__file__).parent / "onboard"
    for path in root.rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                mods = [node.module]
            elif isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            else:
                continue
            for mod in mods:
                assert not mod.startswith(("pettingzoo", "gymnasium", "channel_env.sim", "channel_env.channel_search",
                                           "channel_env.maps", "channel_env.bathymetry")), (path, mod)


def test_message_and_byte_counts_reach_the_final_infos():
    env = make_env(straight_map(), n_vehicles=3, max_time_s=200.0)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    while env.agents:
        obs, _, _, _, infos = env.step(random_actions(env, obs, rng))
    for a in env.possible_agents:
        assert infos[a]["messages"] == env.unwrapped.radio(a).counts["messages_sent"] > 0
        assert infos[a]["bytes"] == env.unwrapped.radio(a).counts["bytes_sent"] > 0


def test_encoded_bytes_is_the_length_of_the_encoded_chunks():
    # The simulator counts a message's bytes with codec.encoded_bytes instead of encoding it. Breaks on a
    # wrong base64 length, chunk count (one chunk more or less at a boundary), index digits past 9 or 99
    # chunks, or header length (names, broadcast destination, message id).
    rng = np.random.default_rng(2)
    cases = [(src, topic, dest, int(n), int(mid), int(cc))
             for src, topic, dest in (("usv_0", "soundings", None), ("a", "mdkc", "usv_12"))
             for n in (0, 1, 2, 3, 4, 5, 100, 731, 732, 733, 5000, 40000)
             for mid in (0, 9, 10, 123456)
             for cc in (60, 200, 1000)]
    for src, topic, dest, n, mid, cc in cases:
        payload = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        want = codec.wire_bytes(codec.encode(src, topic, payload, mid, dest, cc))
        assert codec.encoded_bytes(src, topic, payload, mid, dest, cc) == want, (src, dest, n, mid, cc)
    with pytest.raises(codec.CodecError, match="msg_id"):
        codec.encoded_bytes("a", "t", b"x", -1)
    with pytest.raises(codec.CodecError, match="too small"):
        codec.encoded_bytes("a", "t", b"x", 0, chunk_chars=20)
