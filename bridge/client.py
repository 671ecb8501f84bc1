"""A synchronous MOOS client in pure Python: handshake, register, notify, mail.

``MOOSClient(name, host, port, time_warp=1.0)``; :meth:`~MOOSClient.connect`, then
:meth:`~MOOSClient.register` / :meth:`~MOOSClient.notify` (queued) and :meth:`~MOOSClient.exchange`,
which sends the outbox as one packet (or, when it is empty, one NULL message: the DB does not
answer a packet with no message) and reads the DB's one reply packet, returning the mail in it.
It writes exactly what core-moos' ``CMOOSCommClient`` writes (``tests/test_bridge_client.py`` runs it
against the recorded frames of a real MOOSDB).

Time: every message is stamped with MOOSTime, ``time.time() * time_warp`` (the helm ignores mail more
than 60 s from its own clock). :attr:`~MOOSClient.db_time` is the DB's clock from its last reply.

Connection loss (a socket error, a closed connection, a garbled reply, or no reply within
``timeout_s``): the client reconnects with exponential backoff (``backoff_s`` doubling up to
``max_backoff_s``; ``max_retries`` None = forever), registers its variables again and re-sends the
outbox. A poison ``K`` reply (the name is taken) at the first connection raises :class:`MOOSNameTaken`
and is never retried; on a reconnect it is retried ``NAME_TAKEN_TRIES`` times with the backoff, since
the DB may not have seen our old socket close yet (a 5 s timeout on a loaded machine once ended a
simulated Heron so), then raised.
:func:`connect_retrying` is the first connection of any client (this one, the pymoos backend): a
MOOSDB that is not up yet (pAntler may start the bridge first) is tried again with the same backoff,
each try logged, until it answers (or ``max_wait_s``); Ctrl-C stops it (KeyboardInterrupt).
"""

from __future__ import annotations

import logging
import math
import socket
import time

from bridge import wire

log = logging.getLogger("bridge.moos")


class MOOSError(RuntimeError):
    """The MOOSDB could not be reached or refused the client."""


class MOOSNameTaken(MOOSError):
    """The DB answered the handshake with 'K': another client already has this name (fatal)."""


class MOOSClient:
    """See the module docstring."""

    #: reconnect tries that may meet a 'K' (the DB still holding our old connection) before it is fatal
    NAME_TAKEN_TRIES = 6

    def __init__(self, name: str, host: str = "localhost", port: int = 9000, *, time_warp: float = 1.0,
                 timeout_s: float = 5.0, backoff_s: float = 0.5, max_backoff_s: float = 10.0,
                 max_retries: int | None = None, clock=time.time, sleep=time.sleep):
        if not name or any(c.isspace() for c in name):
            raise ValueError(f"MOOS client name must be a non-empty word, got {name!r}")
        if not (math.isfinite(time_warp) and time_warp > 0):
            raise ValueError(f"time_warp must be a positive number, got {time_warp!r}")
        self.name, self.host, self.port = name, host, int(port)
        self.time_warp = float(time_warp)
        self.timeout_s, self.backoff_s, self.max_backoff_s = float(timeout_s), float(backoff_s), float(max_backoff_s)
        self.max_retries = max_retries
        self._clock, self._sleep = clock, sleep
        self._sock: socket.socket | None = None
        self._subs: dict[str, float] = {}
        self._outbox: list[wire.MOOSMessage] = []
        self._next_id = 0
        self.db_time = math.nan
        self.skew = 0.0
        self.reconnects = 0
        self.stats = {"packets_sent": 0, "bytes_sent": 0, "packets_received": 0, "bytes_received": 0}

    # ----------------------------------------------------------------- time
    def moos_time(self) -> float:
        """MOOSTime: wall-clock seconds times the time warp."""
        return self._clock() * self.time_warp

    # ----------------------------------------------------------------- connection
    @property
    def connected(self) -> bool:
        return self._sock is not None

    def connect(self) -> None:
        """Open the socket and do the handshake; raises MOOSNameTaken on 'K', MOOSError otherwise."""
        self.close()
        try:
            s = socket.create_connection((self.host, self.port), timeout=self.timeout_s)
        except OSError as e:
            raise MOOSError(f"cannot reach MOOSDB at {self.host}:{self.port} ({e})") from None
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        try:
            s.sendall(wire.handshake_bytes(self.name, self.moos_time()))
            reply = wire.decode_packet(wire.read_packet(s))
        except (OSError, ConnectionError, wire.WireError) as e:
            s.close()
            raise MOOSError(f"MOOSDB at {self.host}:{self.port} broke off the handshake ({e})") from None
        first = reply[0] if reply else None
        if first is not None and first.type == wire.POISON:
            s.close()
            raise MOOSNameTaken(f"MOOSDB at {self.host}:{self.port} refused the name {self.name!r}: "
                                f"{first.text or 'name taken'}; is another bridge for this vehicle running?")
        if first is None or first.type != wire.WELCOME:
            s.close()
            raise MOOSError(f"MOOSDB at {self.host}:{self.port} answered the handshake with "
                            f"{first.type if first else 'nothing'!r}, not a welcome")
        self.skew = first.dval
        self._sock = s
        if self._subs:
            self._outbox[:0] = [self._register_msg(k, v) for k, v in self._subs.items()]

    def close(self) -> None:
        if self._sock is not None:
            try:
                self._sock.close()
            finally:
                self._sock = None

    def _reconnect(self, why: str) -> None:
        self.close()
        delay, tries = self.backoff_s, 0
        while True:
            tries += 1
            log.warning("%s: MOOSDB connection lost (%s); reconnecting (try %d)", self.name, why, tries)
            try:
                self.connect()
                self.reconnects += 1
                return
            except MOOSNameTaken as e:
                # Our own old connection may still hold the name: a DB frees it only once it sees that
                # socket closed. A few tries, then it is another client's (fatal).
                if tries >= self.NAME_TAKEN_TRIES:
                    raise
                why = str(e)
            except MOOSError as e:
                why = str(e)
                if self.max_retries is not None and tries >= self.max_retries:
                    raise MOOSError(f"{self.name}: gave up after {tries} reconnect tries: {why}") from None
            self._sleep(delay)
            delay = min(2 * delay, self.max_backoff_s)

    # ----------------------------------------------------------------- outbox
    def _take_id(self) -> int:
        i = self._next_id
        self._next_id += 1
        return i

    def _register_msg(self, key: str, interval: float) -> wire.MOOSMessage:
        return wire.MOOSMessage(wire.REGISTER, wire.DOUBLE, key, float(interval), "", self.moos_time(),
                                self.name, id=self._take_id())

    def register(self, key: str, interval: float = 0.0) -> None:
        """Subscribe to ``key`` (every change when ``interval`` is 0); queued for the next exchange."""
        if not key:
            raise ValueError("cannot register an empty variable name")
        self._subs[key] = float(interval)
        self._outbox.append(self._register_msg(key, interval))

    def notify(self, key: str, value, t: float | None = None) -> None:
        """Post ``key = value`` (float, str or bytes), stamped ``t`` (default MOOSTime now)."""
        if not key:
            raise ValueError("cannot post an empty variable name")
        self._outbox.append(wire.notify(key, value, self.moos_time() if t is None else float(t), self.name,
                                        self._take_id()))

    @property
    def pending(self) -> int:
        return len(self._outbox)

    # ----------------------------------------------------------------- the sync loop
    def exchange(self) -> list[wire.MOOSMessage]:
        """Send the outbox (or one NULL), read one reply, return its mail (the leading NULL dropped)."""
        if self._sock is None:
            self._reconnect("not connected")
        out = self._outbox or [wire.MOOSMessage(wire.NULL, wire.DOUBLE, "", -1.0, "", -1.0, self.name)]
        data = wire.encode_packet(out)
        try:
            self._sock.sendall(data)
            raw = wire.read_packet(self._sock)
            reply = wire.decode_packet(raw)
        except (OSError, ConnectionError, wire.WireError) as e:
            self._reconnect(str(e) or type(e).__name__)
            return []
        self._outbox = []
        self.stats["packets_sent"] += 1
        self.stats["bytes_sent"] += len(data)
        self.stats["packets_received"] += 1
        self.stats["bytes_received"] += len(raw)
        mail = []
        for m in reply:
            if m.type == wire.NULL:
                self.db_time = m.dval
            elif m.type == wire.POISON:
                self.close()
                raise MOOSNameTaken(f"MOOSDB poisoned {self.name!r}: {m.text}")
            elif m.type == wire.NOTIFY:
                mail.append(m)
        return mail


def connect_retrying(client, *, backoff_s: float = 0.5, max_backoff_s: float = 10.0, max_wait_s: float | None = None,
                     sleep=None, monotonic=time.monotonic, what: str = "") -> int:
    """``client.connect()`` until it succeeds (see the module docstring); returns the number of failed
    tries. Raises MOOSNameTaken at once, MOOSError when ``max_wait_s`` (wall seconds) has passed."""
    delay, tries, w0 = float(backoff_s), 0, monotonic()
    sleep = sleep or time.sleep
    while True:
        try:
            client.connect()
            if tries:
                log.warning("%s: MOOSDB answered after %d failed tries", what or "client", tries)
            return tries
        except MOOSNameTaken:
            raise
        except MOOSError as e:
            tries += 1
            if max_wait_s is not None and monotonic() - w0 + delay > max_wait_s:
                raise MOOSError(f"{e}; gave up after {tries} tries in {monotonic() - w0:.1f} s") from None
            log.warning("%s: %s; is the MOOSDB up? trying again in %.1f s (try %d; Ctrl-C stops)",
                        what or "client", e, delay, tries)
        sleep(delay)
        delay = min(2 * delay, max_backoff_s)
