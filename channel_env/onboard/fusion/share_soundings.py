"""``share_soundings``: vehicles exchange raw accepted soundings, never re-fused estimates.

Every ``share_period_s`` (default: ``map_period_s``, so the readings of a period arrive just before
the map epoch that uses them) a vehicle broadcasts the soundings it accepted since its last
broadcast, each with an id (sender, sequence number); a receiver gives each id to its estimator
once (duplicates are ignored), so no reading is counted twice. Soundings are not relayed: a dropped
or out-of-range message is lost to that receiver, as in the field. Every ``map_period_s`` (default
40 s, the consensus period) the vehicle publishes its estimator's estimate as a new map epoch.
Share and map times are whole multiples of their periods; at a map time the share goes first.

Topic: ``soundings``. Payload (see :mod:`~channel_env.onboard.payloads`): ``seq0`` (i8), ``t``, ``x``,
``y``, ``depth`` (f4) and ``cell`` (u4, the flat cell index the sender assigned), 18 bytes a sounding;
the receiver uses the sender's cell, so a reading on a cell boundary counts in the same cell for all.

Arguments: ``share_period_s`` (float > 0, default ``map_period_s``), ``map_period_s`` (float > 0,
default 40).

A received sounding's cell counts as sounded (``sounded``, :mod:`~channel_env.onboard.fusion.base`).
"""

from __future__ import annotations

import math

import numpy as np

from channel_env.onboard import payloads
from channel_env.onboard.fusion.base import Fusion

TOPIC = "soundings"
_EPS = 1e-9


class ShareSoundings(Fusion):
    name = "share_soundings"

    def __init__(self, owner, geometry, radio, estimator, *, n_vehicles=1, rng=None,
                 share_period_s: float | None = None, map_period_s: float = 40.0, **options):
        if share_period_s is None:
            share_period_s = map_period_s
        super().__init__(owner, geometry, radio, estimator, n_vehicles=n_vehicles, rng=rng, **options)
        for k, v in (("share_period_s", share_period_s), ("map_period_s", map_period_s)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{k} must be a positive number of seconds, got {v!r}")
        self.share_period_s = float(share_period_s)
        self.map_period_s = float(map_period_s)
        self._next_share = self.share_period_s
        self._next_map = self.map_period_s
        self._queue: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._seq = 0
        self._applied: dict[str, np.ndarray] = {}
        self.stats.update(soundings_received=0, duplicates=0)

    def on_own_soundings(self, t, xy, depth_ft, cells=None):
        if self.n_vehicles > 1 and len(t):
            xy = np.asarray(xy, float)
            cells = self.geometry.xy_to_flat(xy[:, 0], xy[:, 1]) if cells is None else np.asarray(cells)
            self._queue.append((np.asarray(t, float), xy, np.asarray(depth_ft, float), cells))

    @property
    def period_s(self) -> float:
        return self.map_period_s

    def skip_to(self, t: float) -> int:
        def first_at_or_after(nxt, period):
            return max(nxt, math.ceil(float(t) / period - _EPS) * period)

        new_map = first_at_or_after(self._next_map, self.map_period_s)
        n = int(round((new_map - self._next_map) / self.map_period_s))
        self._next_map = new_map
        self._next_share = first_at_or_after(self._next_share, self.share_period_s)
        return n

    def next_event_time(self) -> float:
        return self._next_map if self.n_vehicles <= 1 else min(self._next_share, self._next_map)

    def send_phase(self, t: float) -> None:
        if self.n_vehicles <= 1 or t + _EPS < self._next_share:
            return
        while self._next_share <= t + _EPS:
            self._next_share += self.share_period_s
        if not self._queue:
            return
        tt = np.concatenate([q[0] for q in self._queue])
        xy = np.concatenate([q[1] for q in self._queue])
        dd = np.concatenate([q[2] for q in self._queue])
        cc = np.concatenate([q[3] for q in self._queue])
        self._queue.clear()
        msg = payloads.pack({"seq0": self._seq, "t": tt, "x": xy[:, 0], "y": xy[:, 1], "depth": dd, "cell": cc},
                            {"seq0": "i8", "t": "f4", "x": "f4", "y": "f4", "depth": "f4", "cell": "u4"})
        self._seq += len(tt)
        self.radio.send(msg, TOPIC)

    def receive_phase(self, t: float) -> bool:
        for m in self.radio.receive(TOPIC):
            self._apply(m)
        if t + _EPS < self._next_map:
            return False
        while self._next_map <= t + _EPS:
            self._next_map += self.map_period_s
        est = self.estimator.estimate(t)
        if est is not None:
            self.mean, self.var = est
        self.stats["epochs"] += 1
        return True

    def _apply(self, m) -> None:
        try:
            f = payloads.unpack(m.payload)
            seq0 = int(f["seq0"][0])
            t, x, y, d, cell = f["t"], f["x"], f["y"], f["depth"], f["cell"].astype(np.int64)
        except (KeyError, IndexError, ValueError):
            self.stats["garbled"] = self.stats.get("garbled", 0) + 1
            return
        n = len(d)
        if not (len(t) == len(x) == len(y) == len(cell) == n) or seq0 < 0 or (cell >= self.geometry.n_cells).any():
            self.stats["garbled"] = self.stats.get("garbled", 0) + 1
            return
        seen = self._applied.get(m.src, np.zeros(0, dtype=bool))
        if len(seen) < seq0 + n:
            seen = np.concatenate([seen, np.zeros(seq0 + n - len(seen) + 1024, dtype=bool)])
        new = ~seen[seq0:seq0 + n]
        seen[seq0:seq0 + n] = True
        self._applied[m.src] = seen
        self.stats["duplicates"] += int(n - new.sum())
        if new.any():
            if self.estimator.bins_cells:
                self.estimator.add_cells(cell[new], d[new].astype(float))
            else:
                self.estimator.add(t[new].astype(float), np.stack([x[new], y[new]], 1).astype(float),
                                   d[new].astype(float))
            self.stats["soundings_received"] += int(new.sum())
            self.mark_sounded(cell[new])
        self.stats["messages_used"] += 1
