"""``charles``: a field-like map of the Charles River area the paper's field trials used.

170 m x 260 m, 10 m cells (17 across by 26 along), untilted (grid-up is north), datum LatOrigin
42.358456, LongOrigin -71.087589 (the MIT Sailing Pavilion; the grid spans 20-280 m north of it).
Like the paper's field area it has no clearly defined channel: a broad basin 16-24 ft deep with a
mild seeded texture (smoothed Gaussian noise from a fixed ``np.random.Generator``), where several
routes are deeper than the 20 ft threshold: a fairly straight one left of centre and a curved one
that swings to the right. Depths are about 8-26 ft. The real survey grid is not public; this one
is illustrative.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from channel_env.bathymetry import DEFAULT_DATUM, Bathymetry
from channel_env.maps.shapes import sample_polyline

ROWS, COLS, CELL_M = 26, 17, 10.0
THRESHOLD_FT = 20.0
_SEED = 20220415

#: Centrelines (X across, Y along, metres) of the two deeper routes.
ROUTES = {
    "straight": ((55.0, -10.0), (70.0, 270.0)),
    "curved": ((95.0, -10.0), (140.0, 110.0), (120.0, 190.0), (80.0, 270.0)),
}


def charles() -> Bathymetry:
    rng = np.random.default_rng(_SEED)
    rr, cc = np.mgrid[0:ROWS, 0:COLS]
    x, y = (cc + 0.5) * CELL_M, (rr + 0.5) * CELL_M
    texture = ndimage.gaussian_filter(rng.normal(size=(ROWS, COLS)), 1.6, mode="reflect")
    texture = texture / texture.std()
    edge = np.minimum(x, COLS * CELL_M - x)
    depth = 16.5 + 1.5 * texture - 6.0 * (1 - np.clip(edge / 45.0, 0, 1)) ** 2
    xy = np.stack([x.ravel(), y.ravel()], 1)
    for pts, gain in ((ROUTES["straight"], 6.0), (ROUTES["curved"], 6.5)):
        line = sample_polyline(pts, 0.0, 2.0)
        d = np.min(np.hypot(*(xy[:, None, :] - line[None]).transpose(2, 0, 1)), axis=1).reshape(ROWS, COLS)
        depth = depth + gain * np.exp(-0.5 * (d / 15.0) ** 2)
    depth = np.clip(depth, 8.0, 26.0)
    return Bathymetry(depth_ft=depth, cell_size_m=CELL_M, threshold_ft=THRESHOLD_FT, name="charles",
                      datum=DEFAULT_DATUM, origin_xy_m=(-COLS * CELL_M / 2, 20.0 + ROWS * CELL_M),
                      description="Field-like Charles River map (17 x 26 cells of 10 m): no clearly "
                                  "defined channel, a basin with a straight and a curved deeper route.")
