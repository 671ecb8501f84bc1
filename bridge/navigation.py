"""The vehicle's navigation track as the backseat keeps it: NAV_X / NAV_Y pairing and interpolation.

A vehicle driver posts NAV_X and NAV_Y in two ``Notify`` calls. With no time given, each call stamps
its message with its own ``MOOSTime()`` (core-moos ``CMOOSMsg``'s constructor: ``dfTime == -1`` means
now), so the two stamps differ: iM300 (pavlab-mit/moos-ivp-heron ``src/iM300/M300.cpp``) posts
``Notify("NAV_X", x, "GPRMC")`` then ``Notify("NAV_Y", y, "GPRMC")``. uSimMarine gives both one stamp
(``Notify(prefix+"_X", nav_x, m_curr_time)``). So X and Y are paired by nearest stamp.

:class:`NavPairer` keeps the last X and Y samples (their own tracks) and gives a fix ``(t, x, y)`` at
each new stamp of either where the other has a value within ``tol_s`` (interpolated between its
samples on both sides when it has them, else its nearest sample): the first fix comes with the first
X and Y, whatever their stamps. A fix is never older than the last one given.
``pair_fixes(xs, ys, last, tol_s)``: the same for one batch of mail (``{stamp: value}`` dicts) after a
previous fix ``last``. ``position_at(track, t)``: the position at time ``t`` interpolated along a
track (a list of ``(t, x, y)``), or None when ``t`` is more than 1 s outside it (a sounding is never
attributed to a guessed position).
"""

from __future__ import annotations

import bisect
import math

#: NAV_X and NAV_Y stamps further apart than this (MOOS seconds) are not one fix.
PAIR_TOLERANCE_S = 0.5


def _value_at(samples: list, t: float, tol: float):
    """The value of a sorted ``[(t, v)]`` track at ``t``: interpolated between the samples on both
    sides when both lie within ``2 tol`` of each other, else the nearest one within ``tol``."""
    if not samples:
        return None
    k = bisect.bisect_left(samples, (t, -math.inf))
    before = samples[k - 1] if k > 0 else None
    after = samples[k] if k < len(samples) else None
    if after is not None and after[0] == t:
        return after[1]
    if before is not None and after is not None and after[0] - before[0] <= 2 * tol:
        f = (t - before[0]) / (after[0] - before[0])
        return before[1] + f * (after[1] - before[1])
    near = min((s for s in (before, after) if s is not None), key=lambda s: abs(s[0] - t))
    return near[1] if abs(near[0] - t) <= tol else None


class NavPairer:
    """See the module docstring. ``keep``: samples kept per variable."""

    def __init__(self, tol_s: float = PAIR_TOLERANCE_S, keep: int = 64):
        if not (math.isfinite(tol_s) and tol_s >= 0):
            raise ValueError(f"tol_s must be a number >= 0, got {tol_s!r}")
        self.tol, self.keep = float(tol_s), int(keep)
        self.xs: list[tuple[float, float]] = []
        self.ys: list[tuple[float, float]] = []
        self.last_t = -math.inf

    def _add(self, track: list, values: dict) -> list[float]:
        new = []
        for t, v in values.items():
            if math.isfinite(t) and math.isfinite(v):
                bisect.insort(track, (float(t), float(v)))
                new.append(float(t))
        del track[:-self.keep]
        return new

    def add(self, xs: dict, ys: dict) -> list[tuple[float, float, float]]:
        """New NAV_X and NAV_Y samples (``{stamp: value}``) -> the new fixes, in time order."""
        stamps = sorted(set(self._add(self.xs, xs)) | set(self._add(self.ys, ys)))
        out = []
        for t in stamps:
            if t < self.last_t:
                continue
            x, y = _value_at(self.xs, t, self.tol), _value_at(self.ys, t, self.tol)
            if x is not None and y is not None:
                out.append((t, x, y))
                self.last_t = t
        return out


def pair_fixes(xs: dict, ys: dict, last: tuple | None, tol_s: float = PAIR_TOLERANCE_S) -> list:
    """One batch of NAV_X / NAV_Y (``{stamp: value}``) after the fix ``last`` (or None) -> new fixes."""
    p = NavPairer(tol_s)
    if last is not None:
        p.xs, p.ys, p.last_t = [(last[0], last[1])], [(last[0], last[2])], last[0]
    return p.add(xs, ys)


def position_at(track: list, t: float):
    if not track:
        return None
    ts = [p[0] for p in track]
    k = bisect.bisect_left(ts, t)
    if k <= 0:
        return track[0][1:] if abs(track[0][0] - t) < 1.0 else None
    if k >= len(ts):
        a = track[-1]
        return a[1:] if t - a[0] < 1.0 else None
    a, b = track[k - 1], track[k]
    f = (t - a[0]) / (b[0] - a[0]) if b[0] > a[0] else 1.0
    return a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])
