"""``test-straight``: a small map with one straight channel, for fast tests.

10 cells across by 15 along, 20 m cells (200 m x 300 m), untilted (grid-up is north), threshold
20 ft. The channel is columns 7 and 8 from edge to edge (22-24 ft), with banks (15-17 ft) in columns
6 and 9 and flats of 8-13 ft elsewhere. The true channel is therefore 14 straight moves down
column 7 or 8.
"""

from __future__ import annotations

import numpy as np

from channel_env.bathymetry import Bathymetry

ROWS, COLS, CELL_M = 15, 10, 20.0
#: Columns of the channel.
CHANNEL_COLS = (7, 8)


def test_straight() -> Bathymetry:
    rr, cc = np.mgrid[0:ROWS, 0:COLS].astype(float)
    depth = 10.5 + 2.0 * np.sin(rr / 2.3) * np.cos(cc / 1.7) + 0.5 * np.cos(rr + cc)  # 8-13 ft
    depth[:, 6] = 15.0 + np.sin(rr[:, 6] / 2.0)
    depth[:, 9] = 16.0 + np.cos(rr[:, 9] / 2.0)
    depth[:, 7] = 23.0 + np.sin(rr[:, 7] / 3.0)
    depth[:, 8] = 23.0 + np.cos(rr[:, 8] / 3.0)
    return Bathymetry(depth_ft=depth, cell_size_m=CELL_M, threshold_ft=20.0, name="test-straight",
                      origin_xy_m=(-COLS * CELL_M / 2, ROWS * CELL_M / 2),
                      description="Small untilted test map (10 x 15 cells of 20 m) with one straight "
                                  "channel two cells wide in columns 7-8.")
