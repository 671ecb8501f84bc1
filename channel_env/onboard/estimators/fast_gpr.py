"""``fast_gpr``: the paper's Fast GPR (bagged GP subsets, Das et al., arXiv 1509.05142), authors' settings.

Kernel ``k(x, x') = exp(-ks |x - x'|^2)``, signal variance 1, noise variance ``noise_var`` (0.1) on the
diagonal, prior mean zero and not subtracted (an unmeasured cell regresses to 0 ft, variance ~1).

Bagging: with ``N`` eligible samples, ``N <= 5``: no estimate (None); ``N <= 20``: one subset of all
``N``; otherwise ``K = 25`` subsets of ``Ns = min(N, floor(5 N^(1 / ln ln N)))`` samples, each drawn
uniformly without replacement (``self.rng``). Thinning, exactly: when subsets are drawn, of the
samples within 5 m of a frozen cell's centre only the earliest is eligible. Per subset one Cholesky,
then mean and variance at every non-frozen cell centre, combined over the subsets (``combine``). A
cell whose combined variance is <= ``freeze_var`` (0.015) is frozen: kept, never recomputed.

Options (keyword arguments)
* ``ks`` (m^-2, default 0.005, the implementation's), or ``length_m`` (the paper's l = 28.8 ft =
  8.78 m gives ks = 1/(2 l^2)); ``noise_var`` (0.1); ``n_subsets`` (25); ``freeze_var`` (0.015);
  ``thin_radius_m`` (5).
* ``solver``: ``"banded"`` (default) or ``"dense"`` (the exact dense posterior per subset, no
  truncation: reference and fallback). ``eps`` (1e-12): the banded path's truncation.
* ``combine``: ``"mean"`` (default, the authors': mean of the subset means, ``(1/K^2) sum`` of the
  subset variances, the paper's "skewed" variance); ``"bcm"``: Bayesian Committee Machine (Tresp
  2000): ``1/var = sum_k 1/var_k - (K - 1)/prior_var``, ``mean = var sum_k mean_k / var_k``;
  ``"rbcm"``: generalized robust BCM (Deisenroth and Ng 2015), ``beta_k = 0.5 (ln prior_var -
  ln var_k)``, ``1/var = sum_k beta_k / var_k + (1 - sum_k beta_k)/prior_var``, ``mean = var sum_k
  beta_k mean_k / var_k``. ``prior_var = 1`` (the signal variance); subset variances and the result
  are clipped to ``[1e-9, prior_var]``. Freezing is ``var <= freeze_var`` in every mode. With the zero
  prior mean and ``"mean"``, cells first measured when ``N`` is large freeze while still shrunk toward
  0 (paper-1, one full boustrophedon, an estimate every 40 s: 1 % of interior cells deeper than
  threshold + 1 ft estimated deep, no channel); ``"bcm"``: 100 % but one truly shallow cell
  (19.0 ft) frozen at 20.6 ft, so the channel found is not valid; ``"rbcm"``: 100 % and a valid
  channel (``tests/test_fast_gpr.py``).

Truncation (``solver="banded"``): cells with no eligible sample within ``R = sqrt(-ln eps / ks)``
(74 m at ks = 0.005) are not computed (prior from every subset); kernel entries ``< eps`` (distance
``>= R``) are set to 0 in the subset kernel matrices, and points at ``>= R`` along the long axis are
left out of a cell's kernel vector; the rest is exact (banded Cholesky, Takahashi selected inverse:
see ``_fast_gpr_banded``). The perturbation of
the matrix is ``||dK||_2 <= eps Ns`` and of each ``k_c``, ``||dk||_2 <= eps sqrt(Ns)``; with
``||K^-1|| <= 1/noise_var`` this bounds the subset mean error by about
``eps Ns^(3/2) ||y||_2 / noise_var^2`` (``||y||_2 <= 30 sqrt(Ns)`` ft: ~4e-4 ft at Ns = 342; loose)
and the subset variance error by about ``eps Ns^2 / noise_var^2`` (~1e-5); the combined values by
the same (``mean``). Measured against the dense path: max |d mean| 6e-12 ft, max |d var|
6e-15 on a late paper-1 state (N = 13,702, Ns = 342; ``benchmarks/bench_estimation.py``), 1.2e-10 on
random clustered clouds; the tests assert <= 1e-6 ft and <= 1e-9 (paper maps) and <= 1e-8 / 1e-9
(random clouds). ``eps`` is also the speed knob: 1e-9 is ~10 % faster (error ~1e-8 ft).

Schedule (simulated time): one full estimate (all ``K`` subsets) each time :meth:`estimate` is called;
MDKC calls it once per consensus round (every 40 s). The field ran about one subset per second (a
full estimate every ~25 s); one per round is the same data at a slightly lower refresh rate.

Version history
* v2: banded solver v1 (``_fast_gpr_banded``: grid frame, chunked selected inverse, separable cell
  kernels): late paper-1 estimate 148 -> 40 ms, same results to rounding.
* v1: ``solver`` (banded default, dense kept), ``eps``, ``combine`` (``mean`` | ``bcm`` | ``rbcm``);
  per-subset predictions only at non-frozen cells in reach.
* v0: first release.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from channel_env.onboard.estimators._fast_gpr_banded import GridFrame, subset_predictions
from channel_env.onboard.estimators.base import Estimator

PAPER_LENGTH_M = 28.8 * 0.3048
SOLVERS = ("banded", "dense")
COMBINES = ("mean", "bcm", "rbcm")
TINY_VAR = 1e-9


def subset_size(n: int) -> int:
    """The subset-size rule: ``floor(5 n^(1/ln ln n))`` capped at ``n`` (for n > 20)."""
    if n <= 20:
        return n
    return min(n, int(math.floor(5.0 * n ** (1.0 / math.log(math.log(n))))))


class FastGPR(Estimator):
    name = "fast_gpr"
    default_fusion = "mdkc"
    min_interval_s = 0.5
    prior_var_ft2 = 1.0

    def __init__(self, geometry, *, noise_var_ft2=1.0, rng=None, ks: float | None = None,
                 length_m: float | None = None, noise_var: float = 0.1, n_subsets: int = 25,
                 freeze_var: float = 0.015, thin_radius_m: float = 5.0, solver: str = "banded",
                 combine: str = "mean", eps: float = 1e-12, **options):
        super().__init__(geometry, noise_var_ft2=noise_var_ft2, rng=rng, **options)
        if ks is not None and length_m is not None:
            raise ValueError("give ks or length_m, not both")
        if length_m is not None:
            if not length_m > 0:
                raise ValueError(f"length_m must be > 0, got {length_m}")
            ks = 1.0 / (2.0 * float(length_m) ** 2)
        self.ks = 0.005 if ks is None else float(ks)
        if not self.ks > 0 or not noise_var > 0 or int(n_subsets) < 1:
            raise ValueError("ks, noise_var must be > 0 and n_subsets >= 1")
        self.noise_var = float(noise_var)
        self.n_subsets = int(n_subsets)
        self.freeze_var = float(freeze_var)
        self.thin_radius_m = float(thin_radius_m)
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
        if combine not in COMBINES:
            raise ValueError(f"combine must be one of {COMBINES}, got {combine!r}")
        if not 0 < eps < 1e-6:
            raise ValueError(f"eps must be in (0, 1e-6), got {eps}")
        self.solver, self.combine, self.eps = solver, combine, float(eps)
        self.reach_m = math.sqrt(-math.log(self.eps) / self.ks)
        self._frame = GridFrame(geometry)
        m = geometry.n_cells
        self.frozen = np.zeros(m, dtype=bool)
        self._mean = np.zeros(m)
        self._var = np.ones(m)
        self._n = 0
        cap = 1024
        self._t = np.empty(cap)
        self._xy = np.empty((cap, 2))
        self._d = np.empty(cap)
        self._cell = np.empty(cap, dtype=np.int64)   # cell whose centre is within thin_radius_m, else -1
        self.last_info: dict = {}

    # ------------------------------------------------------------------ intake
    def add(self, t, xy, depth_ft) -> None:
        t = np.asarray(t, float).ravel()
        xy = np.asarray(xy, float).reshape(-1, 2)
        d = np.asarray(depth_ft, float).ravel()
        k = len(t)
        if k == 0:
            return
        if self._n + k > len(self._t):
            cap = max(2 * len(self._t), self._n + k)
            for name in ("_t", "_d", "_cell"):
                a = getattr(self, name)
                b = np.empty(cap, dtype=a.dtype)
                b[:self._n] = a[:self._n]
                setattr(self, name, b)
            b = np.empty((cap, 2))
            b[:self._n] = self._xy[:self._n]
            self._xy = b
        g = self.geometry
        cell = g.xy_to_flat(xy[:, 0], xy[:, 1])
        ok = cell >= 0
        near = np.full(k, -1, dtype=np.int64)
        c = g.centers_xy[np.where(ok, cell, 0)]
        close = ok & (((xy - c) ** 2).sum(1) <= self.thin_radius_m ** 2)
        near[close] = cell[close]
        s = slice(self._n, self._n + k)
        self._t[s], self._xy[s], self._d[s], self._cell[s] = t, xy, d, near
        self._n += k

    @property
    def n_samples(self) -> int:
        return self._n

    def eligible(self) -> np.ndarray:
        """Indices of the samples eligible now (thinning around frozen cells: earliest only)."""
        n = self._n
        cell = self._cell[:n]
        thin = cell >= 0
        thin[thin] = self.frozen[cell[thin]]
        if not thin.any():
            return np.arange(n)
        idx = np.flatnonzero(thin)
        order = idx[np.lexsort((idx, self._t[idx]))]          # by time, then arrival
        _, first = np.unique(cell[order], return_index=True)
        keep = ~thin
        keep[order[first]] = True
        return np.flatnonzero(keep)

    # ------------------------------------------------------------------ estimate
    def estimate(self, t):
        el = self.eligible()
        N = len(el)
        if N <= 5:
            return None
        if N <= 20:
            K, ns = 1, N
            subsets = el[None, :]
        else:
            K, ns = self.n_subsets, subset_size(N)
            subsets = np.stack([self.rng.choice(el, size=ns, replace=False) for _ in range(K)])
        cells = self._cells_to_compute(el)
        mk = np.zeros((K, len(cells)))
        vk = np.ones((K, len(cells)))
        if len(cells):
            X = self._xy[subsets]                                        # (K, ns, 2)
            y = self._d[subsets]                                         # (K, ns)
            cxy = self.geometry.centers_xy[cells]
            if self.solver == "dense":
                mk, vk = _dense_predictions(X, y, cxy, self.ks, self.noise_var)
            else:
                f = self._frame
                mk, vk = subset_predictions(f.to_uv(X), y, f.cell_line[cells], f.cell_pos[cells], f.line_u,
                                            f.pos_v, self.ks, self.noise_var, self.eps)
        mean = np.zeros(self.geometry.n_cells)
        var = np.full(self.geometry.n_cells, self._uncomputed_var(K))
        mean[cells], var[cells] = self._combine(mk, vk)
        mean[self.frozen] = self._mean[self.frozen]
        var[self.frozen] = self._var[self.frozen]
        newly = ~self.frozen & (var <= self.freeze_var)
        self.frozen |= newly
        self._mean, self._var = mean, var
        self.last_info = {"N": N, "K": K, "Ns": ns, "cells": len(cells), "newly_frozen": int(newly.sum())}
        return mean.copy(), var.copy()

    def _uncomputed_var(self, K: int) -> float:
        """Combined variance of a cell no subset reaches (every subset: mean 0, variance 1)."""
        return self.prior_var_ft2 / K if self.combine == "mean" else self.prior_var_ft2

    def _combine(self, mk: np.ndarray, vk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Combine per-subset ``(K, m)`` means and variances into one ``(m,)`` mean and variance."""
        K = len(mk)
        pv = self.prior_var_ft2
        vk = np.clip(vk, TINY_VAR, pv)
        if self.combine == "mean":
            return mk.mean(0), vk.sum(0) / K ** 2
        if self.combine == "bcm":
            beta = np.ones_like(vk)
        else:
            beta = 0.5 * (math.log(pv) - np.log(vk))
        prec = (beta / vk).sum(0) + (1.0 - beta.sum(0)) / pv
        var = 1.0 / np.maximum(prec, 1.0 / pv)
        var = np.clip(var, TINY_VAR, pv)
        return var * (beta * mk / vk).sum(0), var

    def _cells_to_compute(self, el: np.ndarray) -> np.ndarray:
        """Non-frozen cells with an eligible sample within the kernel's reach (others: prior)."""
        g = self.geometry
        cell = g.xy_to_flat(self._xy[el, 0], self._xy[el, 1])
        hit = np.zeros(g.n_cells, dtype=bool)
        hit[np.unique(cell[cell >= 0])] = True
        r = int(math.ceil(self.reach_m / g.cell_size_m))
        h2 = hit.reshape(g.shape)
        grown = np.zeros_like(h2)
        rows, cols = g.shape
        for dr in range(-r, r + 1):
            for dc in range(-r, r + 1):
                if (max(abs(dr) - 1, 0) ** 2 + max(abs(dc) - 1, 0) ** 2) * g.cell_size_m ** 2 > self.reach_m ** 2:
                    continue
                src = h2[max(0, -dr):rows - max(0, dr), max(0, -dc):cols - max(0, dc)]
                grown[max(0, dr):rows - max(0, -dr), max(0, dc):cols - max(0, -dc)] |= src
        return np.flatnonzero(grown.ravel() & ~self.frozen)


def _dense_predictions(X, y, cxy, ks, noise_var):
    """Exact dense per-subset predictions (no truncation): ``(mean, var)``, each (K, m)."""
    ns = X.shape[1]
    sq = (X ** 2).sum(-1)
    d2 = sq[:, :, None] + sq[:, None, :] - 2.0 * X @ np.swapaxes(X, 1, 2)
    Kss = np.exp(-ks * np.maximum(d2, 0.0))
    Kss[:, np.arange(ns), np.arange(ns)] += noise_var
    L = np.linalg.cholesky(Kss)
    d2c = sq[:, :, None] + (cxy ** 2).sum(1)[None, None, :] - 2.0 * X @ cxy.T
    Ksc = np.exp(-ks * np.maximum(d2c, 0.0))                            # (K, ns, m)
    rhs = np.concatenate([Ksc, y[:, :, None]], axis=2)
    W = sla.solve_triangular(L, rhs, lower=True, check_finite=False)
    mean = np.einsum("kic,ki->kc", W[:, :, :-1], W[:, :, -1])
    var = 1.0 - np.einsum("kic,kic->kc", W[:, :, :-1], W[:, :, :-1])
    return mean, var
