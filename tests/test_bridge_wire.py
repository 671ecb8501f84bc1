"""The MOOS wire codec against the real MOOSDB traffic recorded in shared/fixtures/moos."""

import struct

import pytest
from bridge_fixtures import FIXTURES, frames, message_of

from bridge import wire

FILES = sorted(p.stem for p in FIXTURES.glob("*.jsonl"))


def test_fixtures_present():
    assert len(FILES) == 10


@pytest.mark.parametrize("name", FILES)
def test_every_recorded_packet_decodes_and_reencodes_byte_for_byte(name):
    n = 0
    for f in frames(name):
        raw = bytes.fromhex(f["hex"])
        if f["kind"] == "protocol_string":
            assert (raw == wire.PROTOCOL_STRING) == (f["decoded"]["ascii"] == "ELKS CAN'T DANCE 2/8/10")
            continue
        want = [message_of(d) for d in f["decoded"]["messages"]]
        assert wire.decode_packet(raw) == want            # a wrong field order / type breaks this
        assert wire.encode_packet(want) == raw            # a wrong length or padding breaks this
        n += 1
    assert n > 0


def test_handshake_bytes_match_the_cpp_client():
    f = frames("01")
    hs = wire.handshake_bytes("fx_sync_cpp", f[1]["decoded"]["messages"][0]["time"])
    assert hs == bytes.fromhex(f[0]["hex"]) + bytes.fromhex(f[1]["hex"])
    async_f = frames("03")
    m = async_f[1]["decoded"]["messages"][0]
    assert wire.handshake_bytes(m["string_value"], m["time"], asynchronous=True) == \
        bytes.fromhex(async_f[0]["hex"]) + bytes.fromhex(async_f[1]["hex"])


def test_notify_types_and_bad_values():
    assert wire.notify("A", 1.5, 3.0, "me", 0).data_type == "D"
    assert wire.notify("A", "x", 3.0, "me", 0).data_type == "S"
    assert wire.notify("A", b"\0\1", 3.0, "me", 0).data_type == "B"
    with pytest.raises(wire.WireError, match="bool"):
        wire.notify("A", True, 3.0, "me", 0)


@pytest.mark.parametrize("mutate, match", [
    (lambda b: b[:-3], "packet header says"),
    (lambda b: struct.pack("<i", len(b)) + struct.pack("<i", 2) + b[8:], "truncated|impossible"),
    (lambda b: b[:8] + b"\x01" + b[9:], "compressed"),
    (lambda b: b[:4 + 4 + 1 + 4 + 4 + 1] + b"Q" + b[4 + 4 + 1 + 4 + 4 + 2:], "data type"),
])
def test_garbled_packets_raise_naming_the_problem(mutate, match):
    raw = wire.encode_packet([wire.notify("NAV_X", 1.0, 2.0, "me", 0)])
    with pytest.raises(wire.WireError, match=match):
        wire.decode_packet(mutate(raw))
