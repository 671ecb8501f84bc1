"""The local form of ``exact_gp``: the same GP posterior in tiles, cost and memory linear in cells.

What it is: the lattice is cut into square tiles of ``tile`` x ``tile`` cells. The posterior at a
tile's cells is computed from the observations in its *window* (the tile widened by ``halo`` cells on
every side, clipped at the map edge) and no others. Inside a window the posterior is the exact GP
posterior of those observations, kept incrementally in data space: the Cholesky factor ``L`` of
``K = s^2 C(obs, obs) + diag(R)`` grows by the new observations' rows, ``a = L^-1 y``, ``b = L^-1 1``
grow likewise, and the tile's zero-prior mean, all-ones posterior and variance take the new rows' part
(``V_new^T a_new``, ``V_new^T b_new``, ``-colsum(V_new^2)``, with ``V_new`` the new rows of
``L^-1 s^2 C(obs, tile)``, computed from the kernel and discarded: only ``L^-1``, ``a``, ``b`` and the
observations' cells are kept).
An observation is one cell's readings of one estimate round (mean and noise ``noise / count``), so a
cell read in several rounds is several observations (Gaussian likelihoods multiply: the same posterior).
When a window holds more than ``rebuild_ratio`` (1.25) times as many observations as distinct cells
it is rebuilt from the binned totals (one observation per cell) into arrays of exactly
``rebuild_ratio`` times its cells, so its size stays bounded by its cells: at most
``8 (rebuild_ratio d)^2`` bytes for a window of ``d`` sounded cells (before: twice the cells and
1.5x spare capacity kept over rebuilds, up to ``8 (3 d)^2``, 5.8 times more).

The truncation rule (the only departure from the dense form): data further than ``halo`` cells from
a tile (in either lattice axis) is ignored for that tile. With ``kh2 = ks h^2`` the kernel between
lattice cells ``k`` apart is ``exp(-kh2 k^2)`` and the posterior's dependence on data decays
exponentially with distance (the data kernel matrix is well conditioned: its eigenvalues lie in those
of the lattice kernel, ``[0.53, 1.9]`` at ``kh2 = 2``). ``halo = ceil(20 / kh2)`` cells: 10 for the
authors' kernel (``kh2 = 2``), 20 at ``kh2 = 1``, 40 at ``kh2 = 0.5``. Measured worst error against
the dense posterior (random data sets, 30-100 % of cells sounded, 1-200 readings a cell, depths
20 +- 5 ft): at ``kh2 = 2`` halo 8 gives 3e-10 ft in the mean, halo 10 5e-12 ft, and variance errors
below 1e-12 relative; at ``kh2 = 1`` halo 18 gives 1e-9 ft. The tests assert mean within 1e-6 ft and
variance within 1e-4 relative of the dense form. Below ``kh2 = 0.5`` (a kernel wider than the cells:
neighbour correlation above 0.61) the decay is too slow for tiles and ``exact_gp`` uses the dense form.

Cost of an update with ``r`` new observations: for each tile whose window holds some,
``O(n^2 r + tile^2 n r)`` with ``n`` the observations in that window; memory ``8 n^2`` bytes per tile
that has data (its ``L^-1``, grown with 1.5x spare capacity between rebuilds), nothing for the others.
Tiles without data hold the prior exactly. The factors are kept within ``factor_bytes`` (32 MiB an
estimator): beyond it the least recently updated windows drop theirs (keeping their posterior and their
observations' cells, 16 B each) and are rebuilt from the binned totals when data next reaches them, so
a long survey holds the factors of the windows it is working in, not of every window it has crossed
(PBACS's adjacent passes over a 100,400-cell map filled windows with up to ~750 cells each).

Arguments: ``shape`` (rows, cols), ``kh2`` (``ks h^2``), ``signal_var``, ``tile`` (cells; default
``max(2 halo, 40)``), ``halo`` (cells; default the rule above), ``rebuild_ratio`` (1.25, > 1: the
observations a window may hold per distinct cell before it is rebuilt; 2.0 was the rule before),
``factor_bytes`` (32 MiB; None: every factor kept; the windows being updated are always kept).
"""

from __future__ import annotations

import collections
import math

import numpy as np
from scipy.linalg import lapack

_TINY = 1e-150
#: The tiles' factors kept per estimator (bytes; ``factor_bytes``), the least recently updated dropped first.
FACTOR_BYTES = 32 * 2 ** 20


def default_halo(kh2: float) -> int:
    """The truncation rule: ``ceil(20 / kh2)`` cells (10 for the authors' kernel, ``kh2 = 2``)."""
    return int(math.ceil(20.0 / float(kh2) - 1e-9))


class _Tile:
    __slots__ = ("r0", "r1", "c0", "c1", "flat", "rr", "cc", "n", "L", "a", "b", "orr", "occ", "key")

    def __init__(self, r0, r1, c0, c1, cols):
        self.r0, self.r1, self.c0, self.c1 = r0, r1, c0, c1
        rr, cc = np.meshgrid(np.arange(r0, r1), np.arange(c0, c1), indexing="ij")
        self.rr, self.cc = rr.ravel(), cc.ravel()
        self.flat = self.rr * cols + self.cc
        self.n = 0
        self.L = self.a = self.b = self.orr = self.occ = None   # L^-1, L^-1 y, L^-1 1, obs cells


class LocalGP:
    """Tiled exact GP posterior on a lattice (see the module docstring)."""

    def __init__(self, shape, kh2: float, signal_var: float = 1.0, tile: int | None = None,
                 halo: int | None = None, rebuild_ratio: float = 1.25, factor_bytes: int | None = FACTOR_BYTES):
        self.shape = rows, cols = (int(shape[0]), int(shape[1]))
        if not float(rebuild_ratio) > 1.0:
            raise ValueError(f"rebuild_ratio must be > 1 (observations per distinct cell), got {rebuild_ratio!r}")
        self.rebuild_ratio = float(rebuild_ratio)
        if factor_bytes is not None and int(factor_bytes) < 0:
            raise ValueError(f"factor_bytes must be None or >= 0, got {factor_bytes!r}")
        self.factor_bytes = None if factor_bytes is None else int(factor_bytes)
        self._recent: collections.OrderedDict = collections.OrderedDict()  # tiles with a factor, least recent first
        self.n_dropped = 0
        self.kh2 = float(kh2)
        self.s2 = float(signal_var)
        self.halo = default_halo(kh2) if halo is None else int(halo)
        self.tile = max(2 * self.halo, 40) if tile is None else int(tile)
        if self.tile < 1:
            raise ValueError(f"tile must be >= 1, got {tile}")
        if self.halo < 0:
            raise ValueError(f"halo must be >= 0, got {halo}")
        e1 = np.exp(-self.kh2 * np.arange(max(rows, cols)) ** 2.0)
        e1[e1 < _TINY] = 0.0
        self.e1 = e1
        m = rows * cols
        self.mean0 = np.zeros(m)                     # posterior mean for a zero prior mean
        self.ones = np.zeros(m)                      # posterior mean for data all ones
        self.var = np.full(m, self.s2)
        self.nt = (-(-rows // self.tile), -(-cols // self.tile))
        self.tiles: dict[tuple[int, int], _Tile] = {}
        self.n_rebuilds = 0

    # ------------------------------------------------------------------ kernel
    def _k(self, r1, c1, r2, c2) -> np.ndarray:
        """``s^2 exp(-kh2 ((r1 - r2)^2 + (c1 - c2)^2))`` as an outer table (len(r1), len(r2))."""
        return self.s2 * self.e1[np.abs(r1[:, None] - r2[None, :])] * self.e1[np.abs(c1[:, None] - c2[None, :])]

    def _k_tile(self, r, c, t: _Tile) -> np.ndarray:
        """``_k(r, c, t.rr, t.cc)`` from its two separable factors (the tile is a rectangle)."""
        er = self.e1[np.abs(r[:, None] - np.arange(t.r0, t.r1)[None, :])]
        ec = self.e1[np.abs(c[:, None] - np.arange(t.c0, t.c1)[None, :])]
        return (self.s2 * er[:, :, None] * ec[:, None, :]).reshape(r.size, -1)

    def _tile(self, key) -> _Tile:
        t = self.tiles.get(key)
        if t is None:
            T = self.tile
            ti, tj = key
            t = _Tile(ti * T, min(self.shape[0], (ti + 1) * T), tj * T, min(self.shape[1], (tj + 1) * T),
                      self.shape[1])
            t.key = key
            self.tiles[key] = t
        return t

    # ------------------------------------------------------------------ updates
    def add(self, cells: np.ndarray, y: np.ndarray, R: np.ndarray, counts_fn=None) -> None:
        """New observations: flat ``cells`` (distinct), values ``y``, noise variances ``R``.
        ``counts_fn(flat) -> (count, total, noise)`` gives the binned totals (for rebuilding a window)."""
        cols = self.shape[1]
        r, c = np.divmod(np.asarray(cells, np.int64), cols)
        y, R = np.asarray(y, float), np.asarray(R, float)
        T, h = self.tile, self.halo
        # the tiles whose windows (the tile widened by the halo) hold each observation
        ti0, ti1 = np.maximum(0, (r - h) // T), np.minimum(self.nt[0] - 1, (r + h) // T)
        tj0, tj1 = np.maximum(0, (c - h) // T), np.minimum(self.nt[1] - 1, (c + h) // T)
        touched = []
        for ti in range(int(ti0.min()), int(ti1.max()) + 1):
            for tj in range(int(tj0.min()), int(tj1.max()) + 1):
                sel = np.flatnonzero((ti0 <= ti) & (ti <= ti1) & (tj0 <= tj) & (tj <= tj1))
                if sel.size == 0:
                    continue
                t = self._tile((ti, tj))
                touched.append(t.key)
                dropped = t.n > 0 and t.L is None  # its factor was dropped: rebuilt from the totals
                if dropped and counts_fn is None:
                    raise ValueError("exact_gp local: a window whose factor was dropped needs counts_fn to rebuild")
                if counts_fn is not None and (dropped or t.n + sel.size > 64):
                    old = t.orr[:t.n] * cols + t.occ[:t.n] if t.n else np.zeros(0, np.int64)
                    distinct = np.unique(np.concatenate([old, r[sel] * cols + c[sel]]))
                    if dropped or t.n + sel.size > self.rebuild_ratio * distinct.size:
                        self._rebuild(t, distinct, counts_fn)
                        continue
                self._extend(t, r[sel], c[sel], y[sel], R[sel])
        for key in touched:
            self._recent[key] = None
            self._recent.move_to_end(key)
        if counts_fn is not None:  # without the totals a dropped factor could not be rebuilt
            self._drop_factors(set(touched))

    def _drop_factors(self, keep) -> None:
        """While the factors exceed ``factor_bytes``, drop the least recently updated one (not in ``keep``):
        its window keeps its posterior and its observations' cells; its next data rebuilds it."""
        if self.factor_bytes is None:
            return
        total = self.nbytes
        for key in list(self._recent):
            if total <= self.factor_bytes:
                break
            if key in keep:
                continue
            t = self.tiles[key]
            total -= t.L.nbytes
            t.L = t.a = t.b = None
            del self._recent[key]
            self.n_dropped += 1

    def _rebuild(self, t: _Tile, distinct: np.ndarray, counts_fn) -> None:
        """The window again from scratch, one observation per distinct cell (binned totals)."""
        cnt, tot, noise = counts_fn(distinct)
        r, c = np.divmod(distinct, self.shape[1])
        # the tile's posterior back to the prior, then the merged observations in one update
        self.mean0[t.flat] = 0.0
        self.ones[t.flat] = 0.0
        self.var[t.flat] = self.s2
        t.n = 0
        # arrays of exactly the room the window may fill before its next rebuild (the old ones freed)
        t.L = t.a = t.b = t.orr = t.occ = None
        self._reserve(t, int(math.ceil(self.rebuild_ratio * distinct.size)), exact=True)
        self._extend(t, r, c, tot / cnt, noise / cnt)
        self.n_rebuilds += 1

    def _extend(self, t: _Tile, rn, cn, yn, Rn) -> None:
        """Append observations at cells ``(rn, cn)`` (values ``yn``, noise ``Rn``) to tile ``t``'s window.
        The window keeps ``Li = L^-1`` (the inverse Cholesky factor of its data kernel), ``a = Li y`` and
        ``b = Li 1``, in arrays with spare capacity (rows appended in place)."""
        n, r = t.n, rn.size
        K22 = self._k(rn, cn, rn, cn)
        K22[np.diag_indices(r)] += Rn
        Ktn = self._k_tile(rn, cn, t)                           # (r, tile cells)
        if n:
            ro, co = t.orr[:n], t.occ[:n]
            Li = t.L[:n, :n]
            X = Li @ self._k(ro, co, rn, cn)                     # L11^-1 K12 = L21^T, (n, r)
            K22 -= X.T @ X
            ya = yn - X.T @ t.a[:n]
            yb = 1.0 - X.T @ t.b[:n]
            Y = Li.T @ X                                         # X^T V_old = (Li^T X)^T C(obs, tile)
            Ktn -= Y.T @ self._k_tile(ro, co, t)
        else:
            ya, yb = yn.copy(), np.ones(r)
        L22, info = lapack.dpotrf(K22, lower=1, clean=1)
        if info:
            raise np.linalg.LinAlgError(f"exact_gp local: the data kernel is not positive definite (pivot {info})")
        L22i, info = lapack.dtrtri(L22, lower=1)
        an, bn, Vn = L22i @ ya, L22i @ yb, L22i @ Ktn
        Vn[np.abs(Vn) < _TINY] = 0.0
        self.mean0[t.flat] += an @ Vn
        self.ones[t.flat] += bn @ Vn
        v = self.var[t.flat] - np.einsum("ij,ij->j", Vn, Vn)
        self.var[t.flat] = np.maximum(v, 1e-12)
        self._reserve(t, n + r)
        if n:
            t.L[n:n + r, :n] = -(L22i @ X.T) @ Li              # rows of L^-1: [-L22^-1 L21 L11^-1, L22^-1]
        t.L[n:n + r, n:n + r] = L22i
        t.a[n:n + r], t.b[n:n + r] = an, bn
        t.orr[n:n + r], t.occ[n:n + r] = rn, cn
        t.n = n + r

    @staticmethod
    def _reserve(t: _Tile, size: int, exact: bool = False) -> None:
        cap = 0 if t.L is None else t.L.shape[0]
        if size <= cap:
            return
        new = size if exact else max(size, cap + cap // 2, 32)
        L = np.zeros((new, new))
        a, b = np.zeros(new), np.zeros(new)
        orr, occ = np.zeros(new, np.int64), np.zeros(new, np.int64)
        if cap:
            n = t.n
            L[:n, :n] = t.L[:n, :n]
            a[:n], b[:n], orr[:n], occ[:n] = t.a[:n], t.b[:n], t.orr[:n], t.occ[:n]
        t.L, t.a, t.b, t.orr, t.occ = L, a, b, orr, occ

    @property
    def nbytes(self) -> int:
        """Bytes held by the tiles' factors (diagnostics)."""
        return sum(t.L.nbytes for t in self.tiles.values() if t.L is not None)
