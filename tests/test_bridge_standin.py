"""The in-test MOOSDB stand-in answers the recorded client frames of fixtures 01-10 with the recorded
DB replies (varying fields masked), and NodeComms routes node messages with a range limit."""

import collections
import select
import socket
import time

import pytest
from bridge_fixtures import FIXTURES, frames, masked

from bridge import wire
from bridge.standin_db import NodeComms, StandInDB

FILES = sorted(p.stem for p in FIXTURES.glob("*.jsonl"))


def _read_ready(s, timeout):
    r, _, _ = select.select([s], [], [], timeout)
    if not r:
        return None
    try:
        return wire.read_packet(s)
    except (ConnectionError, OSError):
        return b""


def _replay(name):
    fr = frames(name)
    db = StandInDB(hostname="vm")
    port = db.start()
    socks, asyn, got = {}, {}, collections.defaultdict(list)
    closed, sent = set(), collections.Counter()
    try:
        for f in fr:
            if f["dir"] != "client->db":
                continue
            c = f["conn"]
            if c not in socks:
                socks[c] = socket.create_connection(("127.0.0.1", port))
            raw = bytes.fromhex(f["hex"])
            try:
                socks[c].sendall(raw)
            except OSError:
                closed.add(c)
                continue
            if f["kind"] == "protocol_string":
                continue
            # The recording's frames are seconds apart; the stand-in serves each connection in its own
            # thread, so wait until this packet is handled before the next frame goes out on another
            # connection (else a NOTIFY may land after another client's fetch it preceded).
            sent[c] += 1
            db.handled(socks[c].getsockname()[1], sent[c])
            msgs = f["decoded"]["messages"]
            if msgs and msgs[0]["type"] == "i":
                asyn[c] = msgs[0]["key"] == "asynchronous"
                expect = 1
            elif not msgs:
                expect = 0                            # the DB does not answer an empty packet
            else:
                expect = 1 if (not asyn[c] or msgs[0]["type"] == "T") else 0
            for _ in range(expect):
                p = _read_ready(socks[c], 2.0)
                if p:
                    got[c].append(p)
                elif p == b"":
                    closed.add(c)
        # Unsolicited pushes to async clients: wait (up to 5 s, for a loaded machine) until each
        # connection holds as many packets as the recording, then 0.05 s more for any extra one
        # (an extra packet fails the comparison, as it should).
        want_n = collections.Counter(f["conn"] for f in fr if f["dir"] == "db->client")
        for c, s in socks.items():
            t_end = time.monotonic() + 5.0
            p = None
            while c not in closed and len(got[c]) < want_n[c] and time.monotonic() < t_end:
                p = _read_ready(s, max(0.0, t_end - time.monotonic()))
                if p:
                    got[c].append(p)
                elif p == b"":
                    closed.add(c)
            while c not in closed and (p := _read_ready(s, 0.05)):
                got[c].append(p)
            if p == b"":
                closed.add(c)
    finally:
        for s in socks.values():
            s.close()
        db.stop()
    return fr, got, closed


@pytest.mark.parametrize("name", FILES)
def test_standin_answers_like_the_recorded_moosdb(name):
    fr, got, _ = _replay(name)
    want = collections.defaultdict(list)
    for f in fr:
        if f["dir"] == "db->client":
            want[f["conn"]].append(bytes.fromhex(f["hex"]))

    def norm(ps):
        return sorted(repr([masked(m) for m in wire.decode_packet(p)]) for p in ps)

    conns = set(want) | set(got)
    for c in conns:
        assert norm(got[c]) == norm(want[c]), f"{name} connection {c}"


def test_standin_edge_cases_close_and_silence():
    _, got, closed = _replay("10")
    assert got[1] == [] and 1 in closed              # wrong protocol string: nothing, closed
    kinds = [[m.type for m in wire.decode_packet(p)] for p in got[3]]
    assert kinds == [["K"]] and 3 in closed          # name taken: one K, closed
    assert len(got[4]) == 2                          # W and one NULL; the empty packet got nothing


def test_node_comms_delivers_within_range_and_drops_beyond_and_too_long():
    dbs = {n: StandInDB() for n in ("abe", "ben", "cal")}
    nc = NodeComms(dbs, comms_range_m=100.0, max_msg_length=120)
    nc.pos.update(ben=(60.0, 80.0), cal=(-60.0, -80.5))   # ben 100 m from abe (in range), cal 100.4 m (out)
    dbs["abe"].post("NODE_REPORT_LOCAL", "NAME=abe,X=0,Y=0,HDG=0,TIME=1")
    assert "NAME=abe" in dbs["ben"].value("NODE_REPORT") and dbs["cal"].value("NODE_REPORT") is None
    dbs["abe"].post("NODE_MESSAGE_LOCAL", 'src_node=abe,dest_node=all,var_name=MSG,string_val="a,b"')
    assert dbs["ben"].value("MSG") == "a,b" and dbs["cal"].value("MSG") is None
    assert nc.stats["delivered"] == 1 and nc.stats["dropped_range"] == 1
    dbs["abe"].post("NODE_MESSAGE_LOCAL", "src_node=abe,dest_node=ben,var_name=MSG,string_val=" + "x" * 100)
    assert nc.stats["dropped_length"] == 1 and dbs["ben"].value("MSG") == "a,b"
