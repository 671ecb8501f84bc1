"""Random maps for training and stress tests: :func:`random_bathymetry`.

Every draw comes from the ``numpy.random.Generator`` passed in (never the global state), so a seed
names one map (``make_scenario("random:SEED")``).

What a map is made of
---------------------
* Size: 10-60 cells a side (at most 3600 cells), cells of 5, 10, 20 or 25 m, tilted by -40 to 40
  degrees. With ``tiling="bbox"`` (or 25 % of the maps with ``tiling="mixed"``) the authors'
  bounding-box tiling, so cells outside the tilted field are NaN; its bounding box stays within 60
  cells a side.
* Flats 6-17 ft from a few random smooth waves, sometimes shoaling toward the banks; channels cut
  into them as in :mod:`channel_env.maps.shapes` (2-4 cells wide, floors 21-26 ft, banks up to
  19 ft, so no cell is between 19 and 21 ft); threshold 20 ft.
* Channels are parallel translates of one shape (straight and oblique, or with one bend) spaced so
  their deep cells never touch.

Target shares (a test over 100 seeds checks them, within +-10 points):

==============================================  ======
no valid channel (decoys only)                   15 %
one valid channel                                55 %
several valid channels (2: 20 %, 3: 10 %)        30 %
valid channels with one bend (``BEND_CELLS``)    40 %
at least one dead end                            35 %
a channel blocked by a sill                      25 %
==============================================  ======

"Several valid channels" counts the connected deep regions (8-connected, >= 20 ft) that join the
start and goal edges; "with a bend" means the map's true channel strays at least
:data:`BEND_CELLS` cells from the straight line between its ends (:func:`bend_cells`). A draw whose
built map does not show its drawn category is redrawn (from the same Generator).
"""

from __future__ import annotations

import math

import numpy as np

from channel_env.bathymetry import Bathymetry
from channel_env.maps.shapes import Channel, depth_function
from channel_env.maps.tilted import tilted_bathymetry

#: A true channel that strays this many cells from its chord has a bend.
BEND_CELLS = 5.0
MAX_SIDE = 60
MAX_CELLS = 3600
#: Probabilities of 0, 1, 2, 3 valid channels.
N_VALID_P = (0.15, 0.55, 0.20, 0.10)
#: Probability that the valid channels bend (maps with a channel): 0.47 * 0.85 = 40 % of maps.
BEND_P = 0.47
DEAD_END_P = 0.35
BLOCKED_P = 0.25
BBOX_P_MIXED = 0.25
_CELL_SIZES = (5.0, 10.0, 20.0, 25.0)
_GAP_CELLS = 3.0  # shallow cells between neighbouring channels' deep bands
_MAX_TRIES = 40


def bend_cells(path) -> float:
    """Largest distance (cells) of a cell path from the straight line between its end cells."""
    p = np.asarray(path, dtype=float)
    if len(p) < 3:
        return 0.0
    a, b = p[0], p[-1]
    ab = b - a
    n = np.hypot(*ab)
    if n == 0:
        return float(np.max(np.hypot(*(p - a).T)))
    return float(np.max(np.abs((p[:, 0] - a[0]) * ab[1] - (p[:, 1] - a[1]) * ab[0]) / n))


def deep_crossings(bathy: Bathymetry, threshold_ft: float | None = None) -> int:
    """Number of connected deep regions (8-connected) that join the start and goal edges."""
    from scipy import ndimage

    deep = bathy.deep_mask(threshold_ft)
    labels, _ = ndimage.label(deep, structure=np.ones((3, 3), dtype=bool))
    s = set(np.unique(labels[bathy.start_mask & deep]).tolist()) - {0}
    g = set(np.unique(labels[bathy.goal_mask & deep]).tolist()) - {0}
    return len(s & g)


def _flats(rng: np.random.Generator, w: float, h: float):
    base = rng.uniform(9.0, 13.0)
    waves = []
    for _ in range(int(rng.integers(2, 4))):
        lam = rng.uniform(0.3, 1.2) * max(w, h)
        ang = rng.uniform(0, 2 * np.pi)
        waves.append((rng.uniform(0.8, 2.5), math.cos(ang) / lam, math.sin(ang) / lam, rng.uniform(0, 2 * np.pi)))
    shore = rng.uniform(0.0, 5.0) if rng.random() < 0.6 else 0.0
    shore_w = rng.uniform(0.1, 0.25) * w

    def flats(x, y):
        v = base + sum(amp * np.sin(2 * np.pi * (kx * x + ky * y) + ph) for amp, kx, ky, ph in waves)
        edge = np.minimum(x, w - x)
        v = v - shore * (1 - np.clip(edge / shore_w, 0, 1)) ** 2
        return np.clip(v, 6.0, 17.0)

    return flats


def _category(rng: np.random.Generator) -> tuple[int, bool, int, int]:
    """``(n_valid, bent, n_dead_ends, n_blocked)`` drawn with the documented shares."""
    n_valid = int(rng.choice(4, p=N_VALID_P))
    bent = bool(n_valid > 0 and rng.random() < BEND_P)
    n_dead = int(rng.random() < DEAD_END_P) * int(rng.choice([1, 2], p=[0.75, 0.25]))
    n_blocked = int(rng.random() < BLOCKED_P)
    if n_valid == 0 and n_dead + n_blocked == 0:
        n_dead, n_blocked = (1, 0) if rng.random() < 0.6 else (0, 1)
    if n_valid == 0 and rng.random() < 0.3:
        bent = True  # decoys may bend too
    return n_valid, bent, n_dead, n_blocked


def _draw(rng: np.random.Generator, tiling: str, category: tuple[int, bool, int, int]) -> Bathymetry:
    """One candidate map of the given category (it may not show it: see :func:`_shows`)."""
    n_valid, bent, n_dead, n_blocked = category
    kinds = ["valid"] * n_valid + ["dead-end"] * n_dead + ["blocked"] * n_blocked
    rng.shuffle(kinds)
    m = len(kinds)
    half = rng.uniform(1.0, 2.0)  # half-width, cells: 2-4 cells wide
    bend_dev = rng.uniform(BEND_CELLS + half + 2.0, BEND_CELLS + half + 5.0) if bent else 0.0
    slot = 2 * half + _GAP_CELLS + rng.uniform(0.0, 2.0)
    min_cols = math.ceil(m * slot + bend_dev + 4)
    if min_cols > MAX_SIDE:
        raise _Retry
    cols = int(rng.integers(max(10, min_cols), MAX_SIDE + 1))
    rows = int(rng.integers(max(10, math.ceil(2.5 * bend_dev)), min(MAX_SIDE, MAX_CELLS // cols) + 1))
    cs = float(rng.choice(_CELL_SIZES))
    tilt = float(rng.uniform(-40.0, 40.0))
    use_bbox = tiling == "bbox" or (tiling == "mixed" and rng.random() < BBOX_P_MIXED)
    if use_bbox:  # keep the bounding box within MAX_SIDE cells a side
        t = math.radians(abs(tilt))
        while cols * math.cos(t) + rows * math.sin(t) > MAX_SIDE - 1 or rows * math.cos(t) + cols * math.sin(t) > \
                MAX_SIDE - 1 or (cols * math.cos(t) + rows * math.sin(t) + 1) * (rows * math.cos(t) + cols *
                                                                                  math.sin(t) + 1) > MAX_CELLS:
            rows -= 1
            if rows < 10:
                raise _Retry
    w, h = cols * cs, rows * cs
    # One shape, translated across the field: top x, lateral drift, optional bend.
    spare = cols - (m * slot + bend_dev)
    drift = rng.uniform(-1, 1) * max(0.0, min(spare - 2, 0.35 * rows))
    sign = 1.0 if rng.random() < 0.5 else -1.0
    lo = 1.0 + max(0.0, -drift) + (bend_dev if sign < 0 else 0.0)
    hi = cols - 1.0 - max(0.0, drift) - (bend_dev if sign > 0 else 0.0) - m * slot
    if hi < lo:
        raise _Retry
    x0 = rng.uniform(lo, hi) + slot / 2
    yb = rng.uniform(0.35, 0.65) * h
    ext = 2 * half * cs + cs
    chans = []
    for i, kind in enumerate(kinds):
        xt = (x0 + i * slot) * cs
        xbot = xt + drift * cs
        pts = [(xt - drift * cs * ext / h, -ext)]
        if bent:
            pts.append((xt + drift * cs * yb / h + sign * bend_dev * cs, yb))
        pts.append((xbot + drift * cs * ext / h, h + ext))
        floor = float(rng.uniform(21.5, 25.5))
        common = dict(half_width_m=half * cs, floor_ft=floor, bank_m=rng.uniform(2.0, 3.5) * cs,
                      fillet_m=rng.uniform(1.0, 3.0) * cs, floor_wave_m=rng.uniform(10, 30) * cs,
                      floor_wave_ft=rng.uniform(0.0, 2.0))
        if kind == "dead-end":
            chans.append(_dead_end(pts, rng, h, half * cs, common))
        elif kind == "blocked":
            chans.append(Channel(tuple(pts), role="blocked", sill_at=float(rng.uniform(0.25, 0.75)),
                                 sill_m=rng.uniform(1.5, 3.0) * cs, **common))
        else:
            chans.append(Channel(tuple(pts), **common))
    f = depth_function(chans, _flats(rng, w, h), w, h)
    desc = (f"random map: {n_valid} valid channel(s){' with a bend' if bent and n_valid else ''}, "
            f"{n_dead} dead end(s), {n_blocked} blocked by a sill; {rows} x {cols} cells of {cs:g} m, "
            f"tilt {tilt:.1f} deg, {'bbox' if use_bbox else 'aligned'} tiling")
    b = tilted_bathymetry(f, width_m=w, length_m=h, cell_size_m=cs, tilt_deg=tilt,
                          tiling="bbox" if use_bbox else "aligned", name="random", description=desc)
    return b


def _dead_end(pts, rng, h, half_m, common) -> Channel:
    """Cut a full-length centreline so that it stops well inside the field (from the top or the bottom)."""
    line = np.asarray(pts, float)
    stop = rng.uniform(0.45, 0.8) * h
    from_top = rng.random() < 0.6
    if not from_top:
        line = line[::-1]
        stop = h - stop
    keep = [tuple(line[0])]
    for a, b in zip(line[:-1], line[1:], strict=True):
        if (b[1] - stop) * (a[1] - stop) <= 0 and a[1] != b[1]:
            t = (stop - a[1]) / (b[1] - a[1])
            keep.append(tuple(a + t * (b - a)))
            break
        keep.append(tuple(b))
    return Channel(tuple(keep), role="dead-end", **common)


class _Retry(Exception):
    pass


def _shows(b: Bathymetry, n_valid: int, bent: bool) -> bool:
    if deep_crossings(b) != n_valid:
        return False
    if n_valid == 0:
        return True
    return (bend_cells(b.true_channel()) >= BEND_CELLS) == bent


def random_bathymetry(rng: np.random.Generator, *, tiling: str = "aligned") -> Bathymetry:
    """Draw one map from ``rng``; ``tiling`` is ``"aligned"``, ``"bbox"`` or ``"mixed"`` (see above)."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if tiling not in ("aligned", "bbox", "mixed"):
        raise ValueError(f"unknown tiling {tiling!r}; expected 'aligned', 'bbox' or 'mixed'")
    last = None
    for _ in range(_MAX_TRIES):
        category = _category(rng)
        n_valid, bent = category[0], category[1] and category[0] > 0
        for _ in range(_MAX_TRIES):  # redraw the geometry, keep the category: the shares stay true
            try:
                b = _draw(rng, tiling, category)
            except _Retry:
                continue
            last = b
            if _shows(b, n_valid, bent):
                return b
    if last is None:  # pragma: no cover - every draw failed to fit; cannot happen with these bounds
        raise RuntimeError("random_bathymetry could not fit a map")
    return last
