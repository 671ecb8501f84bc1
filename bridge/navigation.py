"""The vehicle's navigation track as the backseat keeps it: NAV_X / NAV_Y pairing and interpolation.

``pair_fixes(xs, ys, last)``: NAV_X and NAV_Y arrive as pairs with one MOOS time stamp (iM300, the
simulator); an unpaired one pairs with the other's latest value. Returns the new ``(t, x, y)`` fixes in
time order, finite and not older than ``last``. ``position_at(track, t)``: the position at mission
time ``t`` interpolated along the track (a list of ``(t, x, y)``), or None when ``t`` is more than 1 s
outside it (a sounding is never attributed to a guessed position).
"""

from __future__ import annotations

import bisect
import math


def pair_fixes(xs: dict, ys: dict, last: tuple | None) -> list[tuple[float, float, float]]:
    out = []
    for t in sorted(set(xs) | set(ys)):
        x = xs.get(t, last[1] if last else math.nan)
        y = ys.get(t, last[2] if last else math.nan)
        if math.isfinite(x) and math.isfinite(y) and (last is None or t >= last[0]):
            last = (t, x, y)
            out.append(last)
    return out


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
