"""MDKC's local fusion reusing the previous round's: on a large map, only where an input changed is fused again.

What it is: MDKC's rounds repeat. At iteration ``i`` of every round a vehicle fuses the same senders
with the same weights, and its inputs (at ``i = 0`` every vehicle's estimator output, at ``i > 0`` the
consensus of iteration ``i - 1``) change between rounds only near where somebody sounded in between:
far from there the estimators hold the same posterior, so every iteration's inputs, and the fused
values, are those of the same iteration a round earlier. :class:`RoundReuse` keeps, per iteration,
the fused map it returned and a hash of its inputs per block of ``BLOCK`` x ``BLOCK`` (8) cells; at
the next round's same iteration (same number of estimates, same weights; otherwise the map is fused
as usual) the blocks whose hash differs are the *changed* cells, every cell within ``halo`` cells of
a changed one (rounded up to whole blocks) is fused again by
:func:`~channel_env.onboard.fusion.local_fusion.fuse_local` (its rectangles restricted to the data
within ``halo`` of those cells), and every other cell keeps the value of a round earlier.

The rule that makes it the same result: the hash is of the inputs quantized to ``Z_TOL_FT`` (1e-9 ft)
in depth and ``LOG_VAR_TOL`` (1e-9) in the log of the variance, so a block counts as unchanged only
if every input there is within those of the inputs its kept values were fused from (a value is kept
from round to round only while its neighbourhood's hashes stay equal, so the drift never adds up);
a fused value depends on inputs further than ``halo`` cells (the local fusion's truncation: the
correlation's inverse below 1e-8 of its diagonal) only below the fusion's own tolerance. A value fused
again is written only where it moved by more than ``OUT_ATOL_FT`` (1e-7 ft) or ``OUT_RTOL`` (2e-5
relative variance): the banded factor's noise differs with the rectangles' layout (up to 2e-5), and
a value rewritten by noise alone would count as a changed input at the next iteration, so the fused
region would grow by the halo at every iteration. Hash
collisions (a 64-bit linear hash with a fixed table) have probability 2^-64 per block. Measured
against fusing every round anew (tests: a map of 150 x 140 cells, rounds with data added in one
place; four iterations each fusing the last one's consensus): depth within 1e-7 ft, variance within
4e-5 relative; within the documented 1e-6 ft and 1e-4 relative of the whole-map and dense fusions
(asserted).

Memory: the fused depth and variance per iteration (16 bytes a cell each: 6.4 MB for 4 iterations on
100,000 cells) and the block hashes.

Arguments: ``shape`` (rows, cols), ``halo`` (the local fusion's, cells). :meth:`RoundReuse.fuse` takes
the iteration index and :func:`fuse_local`'s arguments; ``recomputed`` / ``offered`` count the cells
fused again and the cells asked for.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy import ndimage

from channel_env.onboard.fusion.local_fusion import fuse_local

#: Side of the hashed blocks (cells).
BLOCK = 8
#: Depths within this (ft) of those a kept value was fused from count as unchanged ...
Z_TOL_FT = 1e-9
#: ... and variances within this in their natural log.
LOG_VAR_TOL = 1e-9
#: A value fused again is written only if it moved by more than this (ft) in depth ...
OUT_ATOL_FT = 1e-7
#: ... or this, relative, in variance (the band factor's own noise between rectangle layouts: <= 2e-5).
OUT_RTOL = 2e-5


@functools.lru_cache(maxsize=4)
def _table(rows: int, cols: int) -> np.ndarray:
    """The hash's fixed table of odd 64-bit multipliers (not a source of randomness: the same on every
    run; shared by the vehicles)."""
    table = np.random.default_rng(20261222).integers(0, 2 ** 63, size=(2, rows, cols), dtype=np.uint64)
    return table | np.uint64(1)


class RoundReuse:
    """Per-iteration fused maps and input hashes of one vehicle's MDKC (see the module docstring)."""

    def __init__(self, shape: tuple[int, int], halo: int):
        self.shape = (int(shape[0]), int(shape[1]))
        self.halo = int(halo)
        rows, cols = self.shape
        self._nb = (-(-rows // BLOCK), -(-cols // BLOCK))
        self._table = _table(rows, cols)
        self._store: dict[int, tuple] = {}
        self.recomputed = 0
        self.offered = 0

    def _hash(self, z: np.ndarray, var: np.ndarray) -> np.ndarray:
        """(k, m) inputs -> (k, block rows, block cols) hashes of the quantized values."""
        k = z.shape[0]
        rows, cols = self.shape
        qz = np.floor(z / Z_TOL_FT).astype(np.int64).view(np.uint64).reshape(k, rows, cols)
        qv = np.floor(np.log(var) / LOG_VAR_TOL).astype(np.int64).view(np.uint64).reshape(k, rows, cols)
        h = qz * self._table[0] + qv * self._table[1]               # wraps modulo 2^64
        br, bc = self._nb
        hp = np.zeros((k, br * BLOCK, bc * BLOCK), np.uint64)
        hp[:, :rows, :cols] = h
        return hp.reshape(k, br, BLOCK, bc, BLOCK).sum(axis=(2, 4), dtype=np.uint64)

    def _cells(self, blocks: np.ndarray) -> np.ndarray:
        rows, cols = self.shape
        return np.repeat(np.repeat(blocks, BLOCK, 0), BLOCK, 1)[:rows, :cols]

    def fuse(self, it: int, kp, z, var, w, sub, rtol: float = 1e-10):
        """One fusion at iteration ``it`` (as :func:`fuse_local`), reusing that iteration's last result."""
        z = np.asarray(z, float)
        var = np.maximum(np.asarray(var, float), 1e-12)
        w = np.asarray(w, float)
        key = (z.shape[0], tuple(w.tolist()))
        h = self._hash(z, var)
        prev = self._store.get(it)
        m = z.shape[1]
        self.offered += m
        if prev is None or prev[0] != key:
            z_new, v_new = fuse_local(kp, z, var, w, sub, self.halo, rtol=rtol)
            self.recomputed += m
        else:
            changed = (h != prev[1]).any(0)
            if not changed.any():
                z_new, v_new = prev[2].copy(), prev[3].copy()
            else:
                reach = math.ceil(self.halo / BLOCK)              # blocks within halo cells of a changed one
                need_b = ndimage.binary_dilation(changed, np.ones((3, 3), bool), iterations=reach)
                data_b = ndimage.binary_dilation(need_b, np.ones((3, 3), bool), iterations=reach)
                need = self._cells(need_b).ravel()
                zr, vr = fuse_local(kp, z, var, w, sub, self.halo, rtol=rtol, within=self._cells(data_b))
                z_new, v_new = prev[2].copy(), prev[3].copy()
                # only values that moved are written: a cell fused again far from the change differs from
                # its last value by the band factor's noise alone, and keeping it bit for bit keeps it
                # unchanged as an input of the next iteration (else the changed cells would grow by the
                # halo at every iteration)
                moved = need & ((np.abs(zr - z_new) > OUT_ATOL_FT) | (np.abs(vr - v_new) > OUT_RTOL * v_new))
                z_new[moved], v_new[moved] = zr[moved], vr[moved]
                self.recomputed += int(need.sum())
        self._store[it] = (key, h, z_new, v_new)
        return z_new.copy(), v_new.copy()
