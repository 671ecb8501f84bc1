"""The pure-Python MOOS client against the DB replies recorded from a real MOOSDB (fixtures 04, 08)."""

import socket
import threading

import pytest
from bridge_fixtures import frames, masked

from bridge import wire
from bridge.client import MOOSClient, MOOSError, MOOSNameTaken


class ScriptedDB:
    """Accepts connections; answers the handshake and each client packet with the next scripted reply
    (hex of recorded db->client frames); records everything the client sends. ``close_after`` packets
    per connection, the connection is dropped (a lost DB)."""

    def __init__(self, replies, *, close_after=None, poison=None, poison_conns=None):
        self.replies, self.close_after, self.poison = list(replies), close_after, poison
        self.poison_conns = poison_conns              # the connections (0, 1, ...) poisoned; None: all
        self.sent: list[list[bytes]] = []
        self.srv = socket.socket()
        self.srv.bind(("127.0.0.1", 0))
        self.srv.listen(4)
        self.port = self.srv.getsockname()[1]
        self.t = threading.Thread(target=self._run, daemon=True)
        self.t.start()

    def _run(self):
        k = 0
        while True:
            try:
                s, _ = self.srv.accept()
            except OSError:
                return
            got = []
            self.sent.append(got)
            try:
                got.append(wire.read_exact(s, 32) + wire.read_packet(s))
                if self.poison and (self.poison_conns is None or len(self.sent) - 1 in self.poison_conns):
                    s.sendall(bytes.fromhex(self.poison))
                    s.close()
                    continue
                s.sendall(bytes.fromhex(self.replies[0]))
                n = 0
                while self.close_after is None or n < self.close_after:
                    got.append(wire.read_packet(s))
                    k += 1
                    s.sendall(bytes.fromhex(self.replies[min(k, len(self.replies) - 1)]))
                    n += 1
                s.close()
            except (OSError, ConnectionError):
                s.close()

    def stop(self):
        self.srv.close()


def _conn_frames(name, conn):
    return [f for f in frames(name) if f["conn"] == conn]


def test_client_writes_what_cmooscommclient_writes_and_reads_the_mail():
    sub = _conn_frames("04", 1)                # fx_sub: handshake, NULL, 4 REGISTERs, NULLs ... mail
    c2d = [bytes.fromhex(f["hex"]) for f in sub if f["dir"] == "client->db"]
    d2c = [f["hex"] for f in sub if f["dir"] == "db->client"]
    mail_reply = next(f["hex"] for f in frames("04") if f["dir"] == "db->client" and f["conn"] == 1
                      and f["decoded"]["message_count"] == 5)
    db = ScriptedDB(d2c[:2] + [d2c[2], mail_reply])
    try:
        c = MOOSClient("fx_sub", "127.0.0.1", db.port)
        c.connect()
        assert c.skew == pytest.approx(frames("04")[2]["decoded"]["messages"][0]["double_value"])
        assert c.exchange() == []                               # nothing queued: one NULL goes out
        for k in ("NAV_X", "NAV_Y", "NAV_HEADING", "WPT_UPDATE"):
            c.register(k)
        assert c.exchange() == []
        mail = c.exchange()
        c.close()
    finally:
        db.stop()
    sent = db.sent[0]
    # handshake: protocol string + 'i' packet; only the time stamp varies
    assert sent[0][:32] == c2d[0]
    assert [masked(m) for m in wire.decode_packet(sent[0][32:])] == \
        [masked(m) for m in wire.decode_packet(c2d[1])]
    assert sent[1] == c2d[2]                   # the C++ NULL (time -1): byte for byte
    assert [masked(m) for m in wire.decode_packet(sent[2])] == [masked(m) for m in wire.decode_packet(c2d[3])]
    assert len(sent[2]) == len(c2d[3])
    assert [(m.key, m.value) for m in mail] == [("NAV_X", 12.5), ("NAV_Y", -40.25), ("NAV_HEADING", 135.0),
                                                ("WPT_UPDATE", "points=pts={10,-20:30,-40}#speed=2.4")]
    assert c.db_time > 1.7e9                   # the leading NULL's DB clock


def test_timestamps_honour_the_time_warp():
    c = MOOSClient("w", time_warp=10.0, clock=lambda: 1000.0)
    c.notify("X", 1.0)
    c.register("Y")
    assert c.moos_time() == 10000.0
    assert all(m.time == 10000.0 for m in c._outbox)
    assert [m.id for m in c._outbox] == [0, 1]   # ids shared by N and R, from 0 (fixtures README)


def test_poison_reply_is_fatal_with_a_clear_message_and_never_retried():
    k = next(f["hex"] for f in frames("08") if f["dir"] == "db->client" and f["decoded"]["messages"][0]["type"] == "K")
    db = ScriptedDB([], poison=k)
    sleeps = []
    try:
        c = MOOSClient("fx_twin", "127.0.0.1", db.port, sleep=sleeps.append)
        with pytest.raises(MOOSNameTaken, match="fx_twin.*already exists"):
            c.connect()
        with pytest.raises(MOOSNameTaken):
            c.exchange()                         # a reconnect tries a few times (its old socket?), then re-raises
    finally:
        db.stop()
    assert len(db.sent) == 1 + MOOSClient.NAME_TAKEN_TRIES and sleeps == [0.5, 1.0, 2.0, 4.0, 8.0]


def test_a_reconnect_that_meets_its_own_old_connection_still_holding_the_name_tries_again():
    # On a loaded machine a client's 5 s timeout fired, it reconnected at once, and the DB, not yet
    # aware the old socket was closed, answered 'K': the simulated Heron died with MOOSNameTaken.
    k = next(f["hex"] for f in frames("08") if f["dir"] == "db->client" and f["decoded"]["messages"][0]["type"] == "K")
    sub = _conn_frames("04", 1)
    d2c = [f["hex"] for f in sub if f["dir"] == "db->client"]
    db = ScriptedDB(d2c[:2], close_after=1, poison=k, poison_conns={1})
    sleeps = []
    try:
        c = MOOSClient("fx_sub", "127.0.0.1", db.port, sleep=sleeps.append, backoff_s=0.25)
        c.connect()
        c.exchange()                             # answered, then the DB drops the socket
        c.exchange()                             # fails: reconnect -> 'K' once -> backoff -> welcome
        assert c.connected and c.reconnects == 1 and sleeps == [0.25]
        c.close()
    finally:
        db.stop()


def test_reconnects_with_backoff_and_registers_again():
    sub = _conn_frames("04", 1)
    d2c = [f["hex"] for f in sub if f["dir"] == "db->client"]
    db = ScriptedDB(d2c[:2], close_after=1)      # each connection dies after one packet
    sleeps = []
    try:
        c = MOOSClient("fx_sub", "127.0.0.1", db.port, sleep=sleeps.append, backoff_s=0.25)
        c.connect()
        c.register("NAV_X")
        c.exchange()                             # answered, then the DB drops the socket
        c.notify("NAV_Y", 3.0)
        c.exchange()                             # fails: reconnect; outbox kept
        c.exchange()                             # the re-registration and the notify go out
        c.close()
    finally:
        db.stop()
    assert c.reconnects >= 1 and len(db.sent) >= 2
    again = [m for m in wire.decode_packet(db.sent[1][1])]
    assert [(m.type, m.key) for m in again] == [("R", "NAV_X"), ("N", "NAV_Y")]


def test_unreachable_db_gives_up_after_max_retries():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    sleeps = []
    c = MOOSClient("x", "127.0.0.1", port, max_retries=3, backoff_s=0.5, max_backoff_s=1.0, sleep=sleeps.append)
    with pytest.raises(MOOSError, match="gave up after 3"):
        c.exchange()
    assert sleeps == [0.5, 1.0]                  # exponential, capped
