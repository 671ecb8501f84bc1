"""The paper's simulated fields: ``paper-1`` ... ``paper-10``.

Six channel shapes in the spirit of the paper (the exact grids are not public) plus the mirror
images of the four that are not symmetric; the numbering follows the paper's shapes, so
``paper-4`` is the "dead end" channel and ``paper-6`` the "very curved" channel with one bend:

==========  =======================================================================
paper-1     one straight channel, slightly off-centre and slightly oblique
paper-2     a diagonal straight channel, and a straight decoy blocked by a sill
paper-3     twin straight channels, mirror images of each other (symmetric)
paper-4     a dead end: a central channel that stops short of the goal edge, and a valid one
            near the right bank
paper-5     a fork: a central trunk splitting into two branches (symmetric)
paper-6     a very curved channel: one strong bend (about 70 degrees)
paper-7     mirror image of paper-1
paper-8     mirror image of paper-2
paper-9     mirror image of paper-4
paper-10    mirror image of paper-6
==========  =======================================================================

Every field: 25 x 38 cells of 20 m (500 m x 760 m; 750 m is not a whole number of cells), tilted by
:data:`TILT_DEG`, depths 6-26 ft, channel threshold 20 ft. Pinned constraints (tested):

* channels 2-4 cells wide, floors 21-26 ft; banks and flats 6-19 ft (no cell between 19 and 21 ft);
* no cliffs: neighbouring cells (8-neighbours) differ by at most :data:`MAX_STEP_FT` feet;
* at most 25 % of the cells deeper than 20 ft;
* every channel is slightly oblique, so no grid column is deep from edge to edge: no lawnmower lane
  (1-4 vehicles) runs down a channel from its start;
* each field has exactly its documented valid channels (connected deep regions joining the start and
  goal edges), and its decoys (dead end, sill) connect nothing.

Maps are smooth deterministic functions (no randomness), so they are pinned.

Aligned variants: ``paper-K-aligned`` for K in :data:`ALIGNED` (1, 3, 4, 7, 9: the fields whose
valid channels are straight) is ``paper-K`` with every valid straight channel turned parallel to the
field's long axis and centred on a grid column (the column nearest to its mean position), so one
lawnmower lane runs down it from edge to edge: the paper's "lawnmower is fastest when it happens to
run down the channel" case, which the fields above design out. Flats, banks, widths, floors and
decoys are unchanged (the dead end of paper-4 too); the first constraint list holds but the
"slightly oblique" one.
"""

from __future__ import annotations

import functools
import re

import numpy as np

from channel_env.bathymetry import Bathymetry
from channel_env.maps.shapes import Channel as _Channel
from channel_env.maps.shapes import depth_function
from channel_env.maps.tilted import tilted_bathymetry

WIDTH_M, LENGTH_M, CELL_M = 500.0, 760.0, 20.0
#: Tilt of every paper field (degrees counter-clockwise).
TILT_DEG = 20.0
#: Largest depth difference (ft) between 8-neighbouring cells on a paper field.
MAX_STEP_FT = 7.0
THRESHOLD_FT = 20.0

_HW = 30.0  # channel half-width (m): 3 cells across
Channel = functools.partial(_Channel, bank_m=80.0)  # banks 4 cells wide
_TOP, _BOT = -40.0, LENGTH_M + 40.0  # valid channels run past both edges


def _flats(phase: float, symmetric: bool):
    """Smooth flats, 6-16 ft, shoaling toward both banks; ``symmetric`` about the field's midline."""

    def flats(x, y):
        xs = np.abs(x - WIDTH_M / 2) if symmetric else x
        v = (11.5 + 2.2 * np.sin(2 * np.pi * xs / 330.0 + phase) * np.cos(2 * np.pi * y / 470.0 + 0.7 * phase)
             + 1.3 * np.sin(2 * np.pi * (0.6 * xs + y) / 610.0 + 2.0 * phase))
        edge = np.minimum(x, WIDTH_M - x)
        v = v - 4.5 * (1 - np.clip(edge / 90.0, 0, 1)) ** 2
        return np.clip(v, 6.0, 16.0)

    return flats


#: The six shapes: (key, description, channels, flats phase, symmetric).
SHAPES: dict[int, tuple[str, str, tuple[_Channel, ...], float, bool]] = {
    1: ("straight", "one straight channel, slightly off-centre (left) and slightly oblique",
        (Channel(((195.0, _TOP), (258.0, _BOT)), _HW, floor_ft=23.5),), 0.3, False),
    2: ("diagonal", "a diagonal straight channel (about 22 degrees to the field's axis) and a straight "
        "decoy near the right bank blocked by a sill two thirds of the way down",
        (Channel(((70.0, _TOP), (375.0, _BOT)), _HW, floor_ft=23.0),
         Channel(((445.0, _TOP), (468.0, _BOT)), _HW, floor_ft=23.5, role="blocked", sill_at=0.64)),
        1.1, False),
    3: ("twin", "twin straight channels near the banks, mirror images of each other (symmetric)",
        (Channel(((52.0, _TOP), (150.0, _BOT)), 25.0, floor_ft=23.0),
         Channel(((WIDTH_M - 52.0, _TOP), (WIDTH_M - 150.0, _BOT)), 25.0, floor_ft=23.0)), 0.0, True),
    4: ("dead-end", "a dead end: a central channel from the start edge that stops 8 cells short of the "
        "goal edge, and a valid straight channel near the right bank",
        (Channel(((205.0, _TOP), (182.0, 570.0)), _HW, floor_ft=24.5, role="dead-end"),
         Channel(((352.0, _TOP), (418.0, _BOT)), _HW, floor_ft=22.5)), 2.0, False),
    5: ("fork", "a fork: a central trunk down to 40 % of the field splitting into two branches that reach "
        "the goal edge near both banks (symmetric)",
        (Channel(((WIDTH_M / 2, _TOP), (WIDTH_M / 2, 300.0), (105.0, _BOT)), _HW, floor_ft=23.0, fillet_m=120.0),
         Channel(((WIDTH_M / 2, _TOP), (WIDTH_M / 2, 300.0), (WIDTH_M - 105.0, _BOT)), _HW, floor_ft=23.0,
                 fillet_m=120.0)), 0.0, True),
    6: ("very-curved", "a very curved channel: from the right of centre it leans left, then one strong "
        "bend (about 70 degrees) sends it diagonally to the right bank",
        (Channel(((352.0, _TOP), (110.0, 400.0), (452.0, _BOT)), _HW, floor_ft=24.0, fillet_m=110.0),),
        2.7, False),
}

#: Scenario number -> (shape, mirrored).
LAYOUT: dict[int, tuple[int, bool]] = {i: (i, False) for i in range(1, 7)}
LAYOUT.update({7: (1, True), 8: (2, True), 9: (4, True), 10: (6, True)})

NAMES = tuple(f"paper-{i}" for i in LAYOUT)
#: Fields with an aligned variant ``paper-K-aligned`` (their valid channels are straight).
ALIGNED = (1, 3, 4, 7, 9)
ALIGNED_NAMES = tuple(f"paper-{i}-aligned" for i in ALIGNED)


def _aligned(chans) -> tuple[_Channel, ...]:
    """Valid straight channels made parallel to the long axis, centred on the nearest column centre."""
    import dataclasses

    out = []
    for c in chans:
        if c.role == "valid" and len(c.points) == 2:
            x = float(np.mean([p[0] for p in c.points]))
            x = (np.floor(x / CELL_M) + 0.5) * CELL_M
            c = dataclasses.replace(c, points=((x, c.points[0][1]), (x, c.points[1][1])))
        out.append(c)
    return tuple(out)


def channels(number: int, aligned: bool = False) -> tuple[_Channel, ...]:
    """The documented channels of ``paper-<number>`` (``-aligned``: its aligned variant), metres
    across / along its rectangle."""
    shape, mirror = LAYOUT[number]
    chans = _aligned(SHAPES[shape][2]) if aligned else SHAPES[shape][2]
    return tuple(c.mirrored(WIDTH_M) for c in chans) if mirror else chans


def description(number: int) -> str:
    shape, mirror = LAYOUT[number]
    text = SHAPES[shape][1]
    if mirror:
        swap = {"left": "right", "right": "left"}
        text = re.sub(r"\b(left|right)\b", lambda m: swap[m.group(1)], text)
        text = f"mirror image of paper-{shape}: {text}"
    return text[0].upper() + text[1:] + "."


def _depth_fn(shape: int, mirror: bool, aligned: bool = False):
    _, _, chans, phase, sym = SHAPES[shape]
    chans = _aligned(chans) if aligned else chans
    f = depth_function(chans, _flats(phase, sym), WIDTH_M, LENGTH_M)
    if mirror:
        return lambda s, t: f(1.0 - np.asarray(s, float), t)
    return f


def paper_scenario(number: int, tiling: str = "aligned", aligned: bool = False) -> Bathymetry:
    """Build ``paper-<number>`` (1-10); ``aligned``: its aligned variant ``paper-<number>-aligned``."""
    if number not in LAYOUT:
        raise ValueError(f"paper scenarios are numbered 1-{len(LAYOUT)}, got {number}")
    if aligned and number not in ALIGNED:
        raise ValueError(f"paper-{number} has no aligned variant; those are {', '.join(ALIGNED_NAMES)}")
    shape, mirror = LAYOUT[number]
    name = f"paper-{number}" + ("-aligned" if aligned else "")
    desc = description(number)
    if aligned:
        desc = (f"Aligned variant of paper-{number}: its valid straight channels run along a grid column "
                f"(a lawnmower lane runs down them). {desc}")
    kw = dict(width_m=WIDTH_M, length_m=LENGTH_M, cell_size_m=CELL_M, tilt_deg=TILT_DEG, tiling=tiling,
              name=name, description=desc, threshold_ft=THRESHOLD_FT)
    if mirror and tiling == "aligned":
        base = tilted_bathymetry(_depth_fn(shape, False, aligned), **kw)
        return base.mirrored(name=name)
    return tilted_bathymetry(_depth_fn(shape, mirror, aligned), **kw)
