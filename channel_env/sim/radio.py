"""Simulated range-limited radio: uFldNodeComms semantics over the project's one codec.

A logical message sent at time ``t`` by vehicle ``s`` reaches vehicle ``r`` iff their distance at
``t`` is <= ``comms_range_m`` (as uFldNodeComms decides at send time), the message survives the
per-message drop probability ``drop_prob``, and its encoded size is <= ``max_message_bytes``
(larger ones are dropped and counted). It arrives ``latency_s`` later as the codec's wire chunks
(``chunk_chars`` each at most), which the receiver reassembles; a garbled chunk is counted and
dropped. Counters per vehicle: messages and bytes sent, received, dropped (range, random, size,
blackout), garbled.

The drop is per *logical* message and receiver: a message sent as several wire chunks reaches a
receiver whole or not at all (never a partial reassembly). Faults (``faults``, a
:class:`~channel_env.sim.faults.FaultPlan`, or None): the range follows its schedule
(``comms_range_schedule``: the range at the send time decides), and a message or node report sent
while its link is blacked out (``link_blackouts``) is lost and counted as ``dropped_blackout``.

Arguments of :class:`RadioMedium`: ``names``, ``positions`` (callable ``t -> (n, 2)`` metres),
``rng`` (``np.random.Generator``), ``comms_range_m`` (default 5000, the paper's field setting),
``drop_prob`` (0), ``latency_s`` (0), ``max_message_bytes`` (None = unlimited),
``chunk_chars`` (1000), ``faults`` (None).
"""

from __future__ import annotations

import collections
import heapq
import math

import numpy as np

from channel_env.onboard import codec
from channel_env.onboard.radio import Radio

_COUNTERS = ("messages_sent", "bytes_sent", "messages_received", "bytes_received", "dropped_range",
             "dropped_random", "dropped_size", "dropped_blackout", "garbled", "node_reports_sent", "node_report_bytes")


class SimRadio(Radio):
    """One vehicle's endpoint on a :class:`RadioMedium`."""

    def __init__(self, medium: RadioMedium, index: int):
        self.medium = medium
        self.index = index
        self.name = medium.names[index]
        self.inbox: list[tuple] = []  # (t_arrive, t_sent, raw chunk or (Message, wire bytes))
        self.ready: dict[str, collections.deque] = collections.defaultdict(collections.deque)
        self.reassembler = codec.Reassembler()
        self.counts = dict.fromkeys(_COUNTERS, 0)
        self.heard: dict[str, tuple[float, float, float, int]] = {}
        self.heard_version = 0

    def send(self, payload: bytes, topic: str, dest: str | None = None) -> bool:
        return self.medium.send(self.index, payload, topic, dest)

    def receive(self, topic: str) -> list[codec.Message]:
        self.medium.deliver(self.index)
        return self.take(topic)

    def wake_at(self, t: float) -> None:
        t = self.finite_time(t)
        if t > self.medium.now() + 1e-12:
            heapq.heappush(self.medium.wakes, (t, self.index))

    def now(self) -> float:
        return self.medium.now()

    def send_node_report(self, x_m: float, y_m: float, heading: int) -> None:
        self.medium.node_report(self.index, float(x_m), float(y_m), int(heading))

    def node_reports(self) -> dict[str, tuple[float, float, float, int]]:
        return self.heard

    def feed_raw(self, chunk: str, t: float) -> None:
        """Inject a raw wire chunk (tests of garbled traffic; the bridge path)."""
        self.inbox.append((t, t, chunk))


class RadioMedium:
    """All vehicles' radios; see the module docstring."""

    def __init__(self, names, positions, rng: np.random.Generator, *, clock, comms_range_m=5000.0,
                 drop_prob=0.0, latency_s=0.0, max_message_bytes=None, chunk_chars=1000,
                 max_separation_m: float | None = None, faults=None):
        self.names = list(names)
        self._positions = positions
        self._clock = clock
        self.rng = rng
        self.comms_range_m = float(comms_range_m)
        self.drop_prob = float(drop_prob)
        self.latency_s = float(latency_s)
        self.max_message_bytes = None if max_message_bytes is None else int(max_message_bytes)
        self.chunk_chars = int(chunk_chars)
        self.radios = [SimRadio(self, i) for i in range(len(self.names))]
        self.alive = np.ones(len(self.names), dtype=bool)
        self._index = {n: i for i, n in enumerate(self.names)}
        self._msg_id = [0] * len(self.names)
        self.wakes: list[tuple[float, int]] = []
        # Vehicles never leave the grid: when the range covers its diagonal, every pair is linked
        # (an exact shortcut that skips the distance computation).
        self.max_separation_m = max_separation_m
        self.faults = faults
        self.always_linked = self._covers(self.comms_range_m) and (faults is None or faults.range_times.size == 0)

    def _covers(self, range_m: float) -> bool:
        return self.max_separation_m is not None and range_m >= float(self.max_separation_m)

    def range_at(self, t: float) -> float:
        """The link range at time ``t`` (``comms_range_m`` unless a schedule changes it)."""
        return self.comms_range_m if self.faults is None else self.faults.range_at(t)

    def _cut(self, t: float):
        return None if self.faults is None else self.faults.cut(t)

    def now(self) -> float:
        return float(self._clock())

    def in_range(self, t: float | None = None) -> np.ndarray:
        """Boolean (n, n) link matrix at time ``t`` (diagonal False; removed vehicles unlinked)."""
        t = self.now() if t is None else t
        rng_m = self.range_at(t)
        if self.always_linked or self._covers(rng_m):
            g = np.ones((len(self.names), len(self.names)), dtype=bool)
        else:
            p = np.asarray(self._positions(t), dtype=float)
            g = ((p[:, None, :] - p[None, :, :]) ** 2).sum(-1) <= rng_m ** 2
        np.fill_diagonal(g, False)
        g &= self.alive[:, None] & self.alive[None, :]
        return g

    def send(self, i: int, payload: bytes, topic: str, dest: str | None) -> bool:
        if dest is not None and dest not in self._index:
            raise ValueError(f"unknown destination {dest!r}; vehicles are {self.names}")
        src = self.radios[i]
        if not self.alive[i]:
            return False
        mid = self._msg_id[i]
        self._msg_id[i] += 1
        nbytes = codec.encoded_bytes(self.names[i], topic, payload, mid, dest, self.chunk_chars)  # its chunks' bytes
        if self.max_message_bytes is not None and nbytes > self.max_message_bytes:
            src.counts["dropped_size"] += 1
            return False
        src.counts["messages_sent"] += 1
        src.counts["bytes_sent"] += nbytes
        t = self.now()
        links = self.in_range(t)[i]
        cut = self._cut(t)
        targets = range(len(self.names)) if dest is None else [self._index[dest]]
        for j in targets:
            if j == i:
                continue
            if cut is not None and cut[i, j] and self.alive[j]:
                src.counts["dropped_blackout"] += 1
                continue
            if not links[j]:
                src.counts["dropped_range"] += 1
                continue
            if self.drop_prob > 0 and self.rng.random() < self.drop_prob:
                src.counts["dropped_random"] += 1
                continue
            # The chunks go on the wire (and are counted: codec.encoded_bytes is the length of codec.encode's
            # chunks); the receiver's reassembler would rebuild exactly this message from them
            # (tests/test_sensing_and_radio.py checks the codec round trip), so the simulator hands it
            # over decoded instead of encoding it and parsing the same chunks once per receiver.
            msg = codec.Message(self.names[i], codec.BROADCAST if dest is None else dest, topic, payload, mid, t,
                                t + self.latency_s)
            self.radios[j].inbox.append((t + self.latency_s, t, (msg, nbytes)))
        return True

    def node_report(self, i: int, x: float, y: float, heading: int) -> None:
        """A NODE_REPORT from vehicle ``i``: every live teammate in range (and not dropped) hears it.

        Counted apart from codec messages, at the length of the MOOS NODE_REPORT string it stands for.
        """
        if not self.alive[i]:
            return
        t = self.now()
        src = self.radios[i]
        hdg = heading * 45.0
        report = f"NAME={self.names[i]},X={x:.2f},Y={y:.2f},HDG={hdg:.1f},SPD=0,TIME={t:.2f}"
        src.counts["node_reports_sent"] += 1
        src.counts["node_report_bytes"] += len(report)
        rng_m = self.range_at(t)
        if self.always_linked or self._covers(rng_m):
            near = range(len(self.names))
        else:
            p = self._positions(t)
            near = np.flatnonzero(((p - p[i]) ** 2).sum(axis=1) <= rng_m ** 2)
        cut = self._cut(t)
        rep = (t + self.latency_s, x, y, heading)
        for j in near:
            if j == i or not self.alive[j] or (cut is not None and cut[i, j]):
                continue
            if self.drop_prob > 0 and self.rng.random() < self.drop_prob:
                continue
            r = self.radios[j]
            r.heard[self.names[i]] = rep
            r.heard_version += 1

    def deliver(self, j: int) -> None:
        """Move every chunk due by now into receiver ``j``'s reassembled queues."""
        r = self.radios[j]
        if not r.inbox:
            return
        now = self.now() + 1e-12
        due = [e for e in r.inbox if e[0] <= now]
        if not due:
            return
        r.inbox = [e for e in r.inbox if e[0] > now]
        for t_arr, t_sent, item in due:
            if isinstance(item, tuple):  # a message from a simulated teammate, already encoded once
                msg, nbytes = item
                r.counts["bytes_received"] += nbytes
            else:  # a raw wire chunk (feed_raw: the bridge path, garbled-traffic tests)
                r.counts["bytes_received"] += len(item)
                try:
                    msg = r.reassembler.feed(item, t_arr, t_sent)
                except codec.CodecError:
                    r.counts["garbled"] += 1
                    continue
            if msg is not None:
                if msg.dest not in (codec.BROADCAST, r.name):
                    continue
                r.counts["messages_received"] += 1
                r.ready[msg.topic].append(msg)

    def next_wake(self) -> float:
        """Earliest pending ``wake_at`` time (inf when none)."""
        return self.wakes[0][0] if self.wakes else math.inf

    def pop_wakes(self, t: float) -> list[int]:
        """Remove and return the vehicles whose wake time is <= ``t``."""
        out = []
        while self.wakes and self.wakes[0][0] <= t + 1e-9:
            out.append(heapq.heappop(self.wakes)[1])
        return out

    def totals(self) -> dict[str, int]:
        return {k: sum(r.counts[k] for r in self.radios) for k in _COUNTERS}
