"""The onboard outlier gate: drop a sounding that disagrees with the other readings of its cell.

A sonar outlier (a multipath echo) reports full confidence, so the confidence gate keeps it. This gate
runs on every batch of accepted soundings before the estimator sees them, cell by cell. The reference
of a cell is the readings of the batch in that cell together with the vehicle's last ``RECENT`` (8)
accepted own readings there; with at least ``MIN_REFERENCE`` (3) of them, a reading is rejected when
it lies more than ``k`` robust standard deviations from their median, the scale being
``max(noise_sd, 1.4826 * MAD)`` (``noise_sd`` floored at 0.5 ft). With fewer (the first touch of a
cell) the reading is kept: there is nothing to compare it with.

Why not the belief: a gate against the posterior (|z| of the reading under the belief's mean and
variance) rejected good readings next to a channel's steep walls, where a smooth GP's mean is off by
more than its variance says (measured on the test maps: 12 rejections in 600 s of clean data); the
cell's own readings carry no such bias. A scale from the readings' MAD keeps a cell whose readings
honestly spread (a slope, a real seabed), and a reference that takes in the batch heals itself when
the seabed under a cell truly differs from its earlier readings.

``k`` is the config key ``outlier_gate_k`` (default 5; None turns the gate off). A good reading with
Gaussian noise is rejected with probability ~6e-7 at k = 5; an outlier of 15 ft at 1 ft noise is
rejected unless it is among the first readings of its cell. Measured effect on outlier-free
missions: ``docs/faults.md``.
"""

from __future__ import annotations

import collections

import numpy as np

RECENT = 8
MIN_REFERENCE = 3
MAD_TO_SD = 1.4826
#: the noise scale never goes below this (ft): a near noise-free sonar would otherwise gate on rounding
MIN_SCALE_FT = 0.5


class OutlierGate:
    """Per-vehicle state of the gate: the recent accepted readings of each cell."""

    def __init__(self, noise_sd_ft: float, k: float):
        self.noise_sd = max(float(noise_sd_ft), MIN_SCALE_FT)
        self.k = float(k)
        self.recent: dict[int, collections.deque] = {}
        self.rejected = 0

    def __call__(self, idx: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Boolean keep-mask over the batch (flat cell indices ``idx``, depths in ft)."""
        idx = np.asarray(idx)
        depth = np.asarray(depth, float)
        keep = np.ones(depth.size, dtype=bool)
        if depth.size == 0:
            return keep
        # A batch is one step's readings (tens, in one or two cells): numpy's per-call overhead dominates,
        # so one cell is the fast path, and medians come from np.partition (np.median's own cost is 5x).
        if idx[0] == idx[-1] and (idx == idx[0]).all():
            groups = [(int(idx[0]), None)]
        else:
            order = np.argsort(idx, kind="stable")        # each cell's readings in time order
            s = idx[order]
            cuts = np.flatnonzero(s[1:] != s[:-1]) + 1
            starts = [0, *cuts.tolist()]
            groups = [(int(s[a]), sel) for a, sel in zip(starts, np.split(order, cuts))]
        lim_floor = self.k * self.noise_sd
        for cell, sel in groups:
            d = depth if sel is None else depth[sel]
            old = self.recent.get(cell)
            ref = d if old is None else np.concatenate([np.fromiter(old, float, len(old)), d])
            if ref.size >= MIN_REFERENCE:
                med = _median(ref)
                lim = max(lim_floor, self.k * (MAD_TO_SD * _median(np.abs(ref - med))))
                ok = np.abs(d - med) <= lim
                if sel is None:
                    keep = ok
                else:
                    keep[sel] = ok
                d = d[ok]
            if old is None:
                old = self.recent[cell] = collections.deque(maxlen=RECENT)
            old.extend(d[-RECENT:].tolist())
        self.rejected += int(keep.size - np.count_nonzero(keep))
        return keep


def _median(a: np.ndarray) -> float:
    """``np.median`` of a non-empty 1-d float array (the mean of the middle two for an even size)."""
    n = a.size
    h = n // 2
    if n % 2:
        return float(np.partition(a, h)[h])
    p = np.partition(a, (h - 1, h))
    return (float(p[h - 1]) + float(p[h])) / 2.0
