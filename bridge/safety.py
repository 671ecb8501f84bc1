"""Safety and the mission log: waypoint fence, stale-data watch, value checks, log, resume, replay.

* :func:`inside_polygon` - the fence: the bridge never posts a waypoint outside the survey polygon
  (it holds instead and says so).
* :class:`Staleness` - navigation or sonar older than the configured age (MOOS seconds) means hold.
* :func:`finite` - garbled or non-finite values are logged and ignored, never used; :func:`clip` -
  what is logged of a bad value is at most ``CLIP_CHARS`` characters, saying how long it was.
* :func:`b64` / :func:`unb64` - float32 arrays as base64 text (the log's map epochs, ``CHANNEL_MAP``).
* :class:`MissionLog` - every sounding, decision, map epoch, hold and channel appended to a JSON
  Lines file and flushed at once (decisions and epochs also fsync'd), so a crash loses nothing;
  :func:`read_log` gives what a restarted bridge resumes from (its own soundings, its last target,
  a found channel). A new mission never appends to an old one's log: :func:`set_aside` renames the
  old file first (``NAME.1.jsonl``, ``NAME.2.jsonl``, ...), so nothing is lost.
* :func:`replay` - logs of a fleet played back as frames of the env's renderer
  (:class:`channel_env.rendering.Renderer`).

Log records (``"k"`` the kind, ``"t"`` mission seconds): ``start`` (vehicle, mission, seed, t0),
``s`` (sounding: x, y, depth_ft, conf), ``decide`` (cell, heading, action, target [r, c, h], waypoint
[x, y], ``t_post``: the mission time the waypoint went out, after the policy's computation; ``policy``:
the policy's state after it, :meth:`agents.base.VehiclePolicy.state_dict`), ``policy`` (``policy``: the
policy's state after a step in which it sent a message), ``skipped`` (rounds: fusion rounds dropped,
missed by a period or more), ``epoch``
(version, mean and var as base64 float32), ``hold`` / ``resume`` (reason), ``ignored`` (what, why,
count: ``ignored`` or ``out_of_range``), ``channel`` (cells, by), ``end`` (reason).
"""

from __future__ import annotations

import base64
import json
import logging
import math
import os
from pathlib import Path

import numpy as np

log = logging.getLogger("bridge.safety")


def inside_polygon(xy, poly) -> np.ndarray:
    """Even-odd point-in-polygon test; ``xy`` (n, 2) or (2,), ``poly`` (m, 2). Points on an edge count
    as inside."""
    p = np.atleast_2d(np.asarray(xy, float))
    q = np.asarray(poly, float)
    x, y = p[:, 0:1], p[:, 1:2]
    x0, y0 = q[:, 0][None, :], q[:, 1][None, :]
    x1, y1 = np.roll(q[:, 0], -1)[None, :], np.roll(q[:, 1], -1)[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = ((y0 > y) != (y1 > y)) & (x < (x1 - x0) * (y - y0) / (y1 - y0) + x0)
        inside = cross.sum(axis=1) % 2 == 1
        # On an edge: collinear and within the segment's box.
        cr = (x1 - x0) * (y - y0) - (y1 - y0) * (x - x0)
        seg = np.hypot(x1 - x0, y1 - y0)
        on = (np.abs(cr) <= 1e-9 * np.maximum(seg, 1.0)) & (x >= np.minimum(x0, x1) - 1e-9) & \
             (x <= np.maximum(x0, x1) + 1e-9) & (y >= np.minimum(y0, y1) - 1e-9) & (y <= np.maximum(y0, y1) + 1e-9)
    return inside | on.any(axis=1)


def finite(*values) -> bool:
    """True when every value is a finite real number."""
    try:
        return all(math.isfinite(float(v)) for v in values)
    except (TypeError, ValueError):
        return False


CLIP_CHARS = 120


def clip(text, n: int = CLIP_CHARS) -> str:
    """``text`` (any value: its ``str``) cut to ``n`` characters, with how many it had."""
    s = str(text)
    return s if len(s) <= n else f"{s[:n]}... ({len(s):,} characters)"


class Staleness:
    """Last-seen MOOS times of the watched inputs; :meth:`stale` names the ones too old,
    :meth:`ages` gives ``{name: age_s}`` of the same ones (inf: never seen)."""

    def __init__(self, max_age: dict[str, float]):
        self.max_age = dict(max_age)
        self.last = dict.fromkeys(self.max_age, -math.inf)

    def seen(self, what: str, t: float) -> None:
        if t > self.last[what]:
            self.last[what] = t

    def ages(self, now: float) -> dict[str, float]:
        return {w: now - self.last[w] for w, a in self.max_age.items() if now - self.last[w] > a}

    def stale(self, now: float) -> list[str]:
        return [f"{w} {'never seen' if self.last[w] == -math.inf else f'{now - self.last[w]:.1f} s old'}"
                for w, a in self.max_age.items() if now - self.last[w] > a]


def b64(a) -> str:
    """A float array as base64 of little-endian float32."""
    return base64.b64encode(np.asarray(a, "<f4").tobytes()).decode("ascii")


def unb64(s: str, shape) -> np.ndarray:
    """The inverse of :func:`b64`, reshaped."""
    return np.frombuffer(base64.b64decode(s), "<f4").astype(float).reshape(shape)


class MissionLog:
    """Append-only JSON Lines log, flushed on every record (see the module docstring)."""

    SYNC_KINDS = ("decide", "policy", "epoch", "hold", "channel", "end", "start")

    def __init__(self, path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "a", encoding="utf-8")

    def write(self, kind: str, t: float, **fields) -> None:
        rec = {"k": kind, "t": round(float(t), 6), **fields}
        self._f.write(json.dumps(rec, separators=(",", ":"), allow_nan=False) + "\n")
        self._f.flush()
        if kind in self.SYNC_KINDS:
            os.fsync(self._f.fileno())

    def soundings(self, t, x, y, depth, conf) -> None:
        for a in zip(np.atleast_1d(t), np.atleast_1d(x), np.atleast_1d(y), np.atleast_1d(depth), np.atleast_1d(conf)):
            self.write("s", a[0], x=round(float(a[1]), 3), y=round(float(a[2]), 3), d=round(float(a[3]), 4),
                       c=round(float(a[4]), 2))

    def epoch(self, t, version, mean, var) -> None:
        self.write("epoch", t, version=int(version), mean=b64(mean), var=b64(var))

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()


def set_aside(path) -> Path | None:
    """Rename a non-empty log at ``path`` to the first free ``STEM.N.SUFFIX`` (N = 1, 2, ...) and return
    the new path; None when there is nothing to keep."""
    path = Path(path)
    if not path.exists() or path.stat().st_size == 0:
        return None
    n = 1
    while (kept := path.with_name(f"{path.stem}.{n}{path.suffix}")).exists():
        n += 1
    path.rename(kept)
    return kept


def read_log(path) -> dict:
    """What a log holds: ``records`` (all, in order; a torn last line is skipped), ``soundings``
    (arrays t, x, y, d, c), ``last_target`` ([r, c, h] or None), ``last_decide`` (its record),
    ``counts`` (decisions, ignored and out-of-range inputs, for a resumed status), ``last_epoch`` (the
    last map epoch's record or None), ``policy`` (the last policy state, of a ``decide`` or ``policy``
    record, or None), ``channel`` (cells or None),
    ``start`` (the first start record or None), ``t_last``."""
    recs = []
    path = Path(path)
    if path.exists():
        with open(path, encoding="utf-8") as f:
            for line in f:
                try:
                    recs.append(json.loads(line))
                except json.JSONDecodeError:
                    log.warning("%s: skipped a torn log line", path)
    s = [r for r in recs if r["k"] == "s"]
    snd = {k: np.array([r[k] for r in s], float) for k in ("t", "x", "y", "d", "c")}
    dec = [r for r in recs if r["k"] == "decide"]
    ch = [r for r in recs if r["k"] == "channel"]
    st = [r for r in recs if r["k"] == "start"]
    ign = [r.get("count", "ignored") for r in recs if r["k"] == "ignored"]
    ep = [r for r in recs if r["k"] == "epoch"]
    pol = [r["policy"] for r in recs if r["k"] in ("decide", "policy") and "policy" in r]
    return {"records": recs, "soundings": snd, "last_target": dec[-1]["target"] if dec else None,
            "last_epoch": ep[-1] if ep else None, "policy": pol[-1] if pol else None,
            "last_decide": dec[-1] if dec else None,
            "counts": {"decisions": len(dec), "ignored": ign.count("ignored"), "out_of_range": ign.count("out_of_range")},
            "channel": [tuple(c) for c in ch[-1]["cells"]] if ch else None, "start": st[0] if st else None,
            "t_last": recs[-1]["t"] if recs else None}


# ----------------------------------------------------------------------------- replay
class ReplayMission:
    """A fleet's mission rebuilt from its logs up to a time; :meth:`render_state` is what the renderer
    draws of it."""

    def __init__(self, bathy, names, threshold_ft, truth=None):
        self.bathy = truth if truth is not None else bathy
        self.names, self.n = list(names), len(names)
        self.threshold_ft = float(threshold_ft)
        self.mean = [np.zeros(bathy.shape) for _ in names]
        self.var = [np.ones(bathy.shape) for _ in names]
        self.version, self.t_updated = [0] * self.n, [0.0] * self.n
        self.h = np.full(self.n, 4, dtype=np.int64)
        self.track = [[] for _ in names]
        self.alive = np.ones(self.n, dtype=bool)
        self.channel, self.done, self.truncated, self.t = None, False, False, 0.0
        self._pos = np.full((self.n, 2), np.nan)
        self._truth = truth
        self._centers = bathy.cell_centers_xy

    def positions(self):
        return self._pos

    def valid(self) -> bool:
        if self.channel is None:
            return False
        return bool(self._truth.is_valid_channel(self.channel, self.threshold_ft)) if self._truth is not None else True

    def render_state(self, vehicle: int = 0):
        """The :class:`channel_env.render_state.RenderState` now, drawing ``vehicle``'s belief (no radio
        links: the logs do not hold them)."""
        from channel_env.render_state import RenderState

        k = int(vehicle)
        return RenderState(
            bathy=self.bathy, threshold_ft=self.threshold_ft, names=tuple(self.names), vehicle=k, t=self.t,
            positions_xy_m=self._pos, headings=self.h, alive=self.alive,
            tracks=tuple(np.asarray(t, dtype=float).reshape(-1, 2) for t in self.track),
            links=np.zeros((self.n, self.n), dtype=bool), channel=None if self.channel is None else tuple(self.channel),
            valid=self.valid(), done=self.done, truncated=self.truncated, belief_mean=self.mean[k],
            belief_var=self.var[k], belief_version=self.version[k], belief_updated_s=self.t_updated[k],
            prior_var_ft2=float(np.nanmax(self.var[k])), episode=self)

    def apply(self, i: int, rec: dict) -> None:
        self.t = max(self.t, rec["t"])
        k = rec["k"]
        if k == "decide":
            r, c = rec["cell"]
            self.track[i].append((r, c))
            self.h[i] = rec["target"][2]
            self._pos[i] = self._centers[r * self.bathy.shape[1] + c]
        elif k == "epoch":
            self.mean[i], self.var[i] = unb64(rec["mean"], self.bathy.shape), unb64(rec["var"], self.bathy.shape)
            self.version[i], self.t_updated[i] = rec["version"], rec["t"]
        elif k == "channel":
            self.channel = [tuple(c) for c in rec["cells"]]
            self.done = True
        elif k == "end" and rec.get("reason") == "max_time":
            self.done = self.truncated = True


def replay(logs: dict, survey_bathymetry, threshold_ft: float, *, truth=None, vehicle: int = 0,
           every_s: float = 60.0, render_mode: str = "rgb_array"):
    """Yield ``(t, frame)`` renderer frames of a fleet's logs (``{name: path}``), one per ``every_s``
    mission seconds and one at the end."""
    from channel_env.rendering import Renderer

    names = list(logs)
    m = ReplayMission(survey_bathymetry, names, threshold_ft, truth)
    events = sorted(((r["t"], i, j, r) for i, n in enumerate(names)
                     for j, r in enumerate(read_log(logs[n])["records"]) if r["k"] != "s"),
                    key=lambda e: (e[0], e[1], e[2]))
    renderer = Renderer(render_mode)
    next_t = 0.0
    try:
        for t, i, _, r in events:
            if t > next_t and m.t > 0:
                yield m.t, renderer.draw(m.render_state(vehicle))
                next_t = t + every_s
            m.apply(i, r)
        yield m.t, renderer.draw(m.render_state(vehicle))
    finally:
        renderer.close()
