"""Channel shapes: depth functions made of channels cut into smooth flats.

A :class:`Channel` is a centreline (a polyline in metres: ``X`` across from the left edge, ``Y``
along from the top/start edge; corners rounded by circular fillets), a half-width, a floor depth and
a role: ``"valid"`` (runs from beyond the start edge to beyond the goal edge), ``"dead-end"`` (its
centreline stops inside the field; the tip is rounded) or ``"blocked"`` (a sill across it).

:func:`depth_function` combines channels with a flats function into the ``f(s, t)`` that
:func:`~channel_env.maps.tilted.tilted_bathymetry` grids. The depth profile across a channel:

* floor, for points within ``half_width_m`` of the centreline: ``21 + (floor - 21) (1 - (d / a)^2)``,
  so every floor cell lies in [21, floor] feet (``floor`` at most 26);
* bank, for ``a < d < a + bank_m``: from 19 ft at the channel's edge down to the flats with a
  smoothstep;
* a sill (``sill_at`` along the centreline, a fraction of its length): floor points within
  ``sill_m`` of it are raised to 16.5-19 ft.

So no cell is ever between 19 and 21 ft: the deep mask at the 20 ft threshold is unambiguous, and
stays the same under +-1 ft of water-level change.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy.spatial import cKDTree

#: Depth of a channel's edge (ft): banks are at most this deep, floors at least ``FLOOR_MIN_FT``.
BANK_TOP_FT = 19.0
FLOOR_MIN_FT = 21.0
FLOOR_MAX_FT = 26.0
ROLES = ("valid", "dead-end", "blocked")


@dataclasses.dataclass(frozen=True)
class Channel:
    """One channel: centreline vertices ``(X, Y)`` in metres, see the module docstring."""

    points: tuple[tuple[float, float], ...]
    half_width_m: float
    floor_ft: float = 24.0
    role: str = "valid"
    bank_m: float = 60.0
    fillet_m: float = 0.0
    sill_at: float | None = None
    sill_m: float = 40.0
    floor_wave_ft: float = 1.5
    floor_wave_m: float = 300.0

    def __post_init__(self):
        if self.role not in ROLES:
            raise ValueError(f"channel role must be one of {ROLES}, got {self.role!r}")
        if len(self.points) < 2:
            raise ValueError("a channel centreline needs at least two points")
        if not FLOOR_MIN_FT <= self.floor_ft <= FLOOR_MAX_FT:
            raise ValueError(f"floor_ft must be in [{FLOOR_MIN_FT}, {FLOOR_MAX_FT}], got {self.floor_ft}")

    def mirrored(self, width_m: float) -> Channel:
        """The same channel reflected across the field (``X -> width_m - X``)."""
        return dataclasses.replace(self, points=tuple((width_m - x, y) for x, y in self.points))

    def centreline(self, step_m: float | None = None) -> np.ndarray:
        """Samples ``(n, 2)`` of the centreline with its corners filleted (default step: a fifth of
        the half-width; distances are measured to the segments between samples)."""
        return sample_polyline(self.points, self.fillet_m, step_m or self.half_width_m / 5)


def _fillet(p0, p1, p2, radius, step):
    """Arc replacing the corner at ``p1`` (between segments p0-p1 and p1-p2), or ``[p1]``."""
    a = np.asarray(p0, float) - p1
    b = np.asarray(p2, float) - p1
    la, lb = np.hypot(*a), np.hypot(*b)
    a, b = a / la, b / lb
    cos_phi = float(np.clip(a @ b, -1.0, 1.0))
    phi = math.acos(cos_phi)  # interior angle
    if radius <= 0 or phi > math.pi - 1e-6:
        return [np.asarray(p1, float)]
    tan_len = radius / math.tan(phi / 2)
    tan_len = min(tan_len, 0.49 * la, 0.49 * lb)
    r = tan_len * math.tan(phi / 2)
    q0 = p1 + a * tan_len
    q1 = p1 + b * tan_len
    bis = (a + b) / np.hypot(*(a + b))
    centre = p1 + bis * (r / math.sin(phi / 2))
    t0 = math.atan2(*(q0 - centre)[::-1])
    t1 = math.atan2(*(q1 - centre)[::-1])
    dt = (t1 - t0 + math.pi) % (2 * math.pi) - math.pi
    n = max(2, int(abs(dt) * r / step) + 1)
    ang = t0 + dt * np.linspace(0, 1, n)
    return list(centre + r * np.stack([np.cos(ang), np.sin(ang)], 1))


def sample_polyline(points: Sequence[tuple[float, float]], fillet_m: float = 0.0,
                    step_m: float = 2.0) -> np.ndarray:
    """Dense samples of a polyline, corners replaced by arcs of radius ``fillet_m``."""
    pts = [np.asarray(p, float) for p in points]
    verts = [pts[0]]
    for i in range(1, len(pts) - 1):
        verts.extend(_fillet(pts[i - 1], pts[i], pts[i + 1], fillet_m, step_m))
    verts.append(pts[-1])
    out = [verts[0]]
    for a, b in zip(verts[:-1], verts[1:], strict=True):
        n = max(1, int(math.ceil(np.hypot(*(b - a)) / step_m)))
        out.extend(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.asarray(out)


def _distance_and_arc(xy: np.ndarray, line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of points ``xy (n, 2)`` to the sampled polyline, and the arc position (fraction).

    The nearest sample (k-d tree) and its two adjacent segments give the distance.
    """
    seg = np.hypot(*np.diff(line, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    _, k = cKDTree(line).query(xy)
    best_d = np.full(len(xy), np.inf)
    best_u = np.zeros(len(xy))
    for j in (k - 1, k):  # segment j joins samples j and j + 1
        j = np.clip(j, 0, len(line) - 2)
        a, ab = line[j], line[j + 1] - line[j]
        tt = np.clip(((xy - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0.0, 1.0)
        d = np.hypot(*(a + tt[:, None] * ab - xy).T)
        better = d < best_d
        best_d = np.where(better, d, best_d)
        best_u = np.where(better, (arc[j] + tt * seg[j]) / arc[-1], best_u)
    return best_d, best_u


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def channel_depth(ch: Channel, xy: np.ndarray, flats: np.ndarray) -> np.ndarray:
    """Depth (ft) that channel ``ch`` makes at points ``xy`` over the given flats (NaN: no effect)."""
    d, u = _distance_and_arc(xy, ch.centreline())
    a = ch.half_width_m
    length = float(np.hypot(*np.diff(np.asarray(ch.points, float), axis=0).T).sum())
    wave = ch.floor_wave_ft * np.sin(2 * np.pi * u * length / ch.floor_wave_m)
    floor_c = np.clip(ch.floor_ft + wave, FLOOR_MIN_FT, FLOOR_MAX_FT)
    floor = FLOOR_MIN_FT + (floor_c - FLOOR_MIN_FT) * (1 - np.clip(d / a, 0, 1) ** 2)
    bank = BANK_TOP_FT - (BANK_TOP_FT - np.minimum(flats, BANK_TOP_FT)) * _smoothstep((d - a) / ch.bank_m)
    out = np.where(d <= a, floor, np.where(d < a + ch.bank_m, bank, np.nan))
    if ch.role == "blocked" and ch.sill_at is not None:
        along = np.abs(u - ch.sill_at) * length
        sill = 16.5 + 2.5 * _smoothstep(along / ch.sill_m)
        out = np.where((d <= a) & (along <= ch.sill_m), np.minimum(sill, BANK_TOP_FT), out)
    return out


def depth_function(channels: Sequence[Channel], flats: Callable[[np.ndarray, np.ndarray], np.ndarray],
                   width_m: float, length_m: float) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """``f(s, t)`` (feet) of channels over flats, for :func:`tilted_bathymetry`.

    ``flats(X, Y)`` takes metres and must stay within [6, 19] ft. Where channels overlap the deepest
    wins, except that a sill stays a sill (it is the shallowest point across its channel).
    """
    channels = tuple(channels)

    def f(s, t):
        s = np.asarray(s, float)
        t = np.asarray(t, float)
        x, y = s * width_m, t * length_m
        base = np.asarray(flats(x, y), float) * np.ones_like(x)
        xy = np.stack([x.ravel(), y.ravel()], 1)
        flat_base = base.ravel()
        depth = flat_base.copy()
        sill_mask = np.zeros(len(xy), dtype=bool)
        for ch in channels:
            cd = channel_depth(ch, xy, flat_base)
            if ch.role == "blocked" and ch.sill_at is not None:
                d, u = _distance_and_arc(xy, ch.centreline())
                length = float(np.hypot(*np.diff(np.asarray(ch.points, float), axis=0).T).sum())
                sill_mask |= (d <= ch.half_width_m) & (np.abs(u - ch.sill_at) * length <= ch.sill_m)
            depth = np.fmax(depth, cd)
        depth = np.where(sill_mask, np.minimum(depth, BANK_TOP_FT), depth)
        return depth.reshape(x.shape)

    return f
