"""``fast_gpr``: the paper's Fast GPR (bagged GP subsets, Das et al., arXiv 1509.05142).

Kernel ``k(x, x') = exp(-ks |x - x'|^2)``, signal variance 1, noise variance ``noise_var`` (0.1) on the
diagonal. The authors' form (``combine="mean", thaw_sd=None``; with ``thin_radius_m=5.0`` their literal
thinning) has prior mean zero, not subtracted (an unmeasured cell regresses to 0 ft, variance ~1), and
averages every subset's mean, so a cell freezes at the shrinkage of the few subsets that hold its
soundings (a 21 ft channel cell frozen at 13-19.9 ft: no channel test can pass on it). The default
(``combine="informed"``, ``thaw_sd=3``) keeps the authors' subsets, variance and freezing and removes
that bias: each subset regresses about the mean of its soundings, the subset means are weighted by
their variance reduction at the cell, and a frozen cell that its own soundings contradict is
computed again (docs/method.md, "Fast GPR").

Bagging: with ``N`` eligible samples, ``N <= 5``: no estimate (None); ``N <= 20``: one subset of all
``N``; otherwise ``K = 25`` subsets of ``Ns = min(N, floor(5 N^(1 / ln ln N)))`` samples, each drawn
uniformly without replacement (``self.rng``). Thinning, exactly: when subsets are drawn, of the
samples within ``thin_radius_m`` (half a cell) of a frozen cell's centre only the earliest is eligible. Per subset one Cholesky,
then mean and variance at every non-frozen cell centre, combined over the subsets (``combine``). A
cell whose combined variance is <= ``freeze_var`` (0.015) is frozen: kept, never recomputed.

Options (keyword arguments)
* ``ks`` (m^-2, default 0.005, the implementation's), or ``length_m`` (the paper's l = 28.8 ft =
  8.78 m gives ks = 1/(2 l^2)); ``noise_var`` (0.1); ``n_subsets`` (25); ``freeze_var`` (0.015);
  ``thin_radius_m`` (None = half a cell: the field code's 5 m on its 10 m cells, 79 % of a cell's
  area; 10 m on the paper maps' 20 m cells. ``thin_radius_m=5`` is the literal 5 m, which covers only
  20 % of a 20 m cell and, with the mean-of-means combination, finds no channel there:
  ``docs/estimators.md``); ``schedule``
  (``"round"`` | ``"field"``), ``subset_period_s`` (1), ``min_subset_fraction`` (0).
* ``solver``: ``"banded"`` (default) or ``"dense"`` (the exact dense posterior per subset, no
  truncation: reference and fallback). ``eps`` (1e-12): the banded path's truncation.
* ``combine``: ``"mean"`` (the authors': mean of the subset means, ``(1/K^2) sum`` of the
  subset variances, the paper's "skewed" variance); ``"bcm"``: Bayesian Committee Machine (Tresp
  2000): ``1/var = sum_k 1/var_k - (K - 1)/prior_var``, ``mean = var sum_k mean_k / var_k``;
  ``"rbcm"``: generalized robust BCM (Deisenroth and Ng 2015), ``beta_k = 0.5 (ln prior_var -
  ln var_k)``, ``1/var = sum_k beta_k / var_k + (1 - sum_k beta_k)/prior_var``, ``mean = var sum_k
  beta_k mean_k / var_k``; ``"informed"`` (default): every subset regresses ``depth - mu`` (``mu``: the
  mean of the soundings in the subsets), ``mean = sum_k g_k (mu + mean_k) / sum_k g_k`` with the
  variance reduction ``g_k = prior_var - var_k``, where some subset has ``g_k >= 0.5 prior_var``
  (a sample within ~8 m at ks = 0.005), else the prior (mean 0, variance ``prior_var``, as a cell beyond
  reach); the variance of a measured cell is the authors' ``(1/K^2) sum var_k`` (so freezing is theirs;
  a cell no subset measures never froze: its ``var_k > 0.5``). The prior's variance where nothing was
  measured matters to the fusion: MDKC weights each teammate's map by its variance, and the authors'
  ``1/K`` there (0.04) made a teammate's "0 ft" outweigh the deep soundings of a channel cell it never
  saw (fused 21 ft cells at 18-19.9 ft on paper-4). A convex weighting of the subset means: no over-shoot beyond them
  (unlike the BCMs), and the subsets that never saw the cell no longer pull it toward 0 ft.
  ``prior_var = 1`` (the signal variance); subset variances and the result
  are clipped to ``[1e-9, prior_var]``. Freezing is ``var <= freeze_var`` in every mode. With the zero
  prior mean and ``"mean"``, cells first measured when ``N`` is large freeze while still shrunk toward
  0 (paper-1, one full boustrophedon, an estimate every 40 s: 1 % of interior cells deeper than
  threshold + 1 ft estimated deep, no channel); ``"bcm"``: 100 % but one truly shallow cell
  (19.0 ft) frozen at 20.6 ft, so the channel found is not valid; ``"rbcm"``: 100 % and a valid
  channel (``tests/test_fast_gpr.py``).

Thawing, ``thaw_sd`` (3.0; None: never, the authors'): before each estimate, a frozen cell whose own
soundings (within ``thin_radius_m`` of its centre, the thinned ones included) average more than
``thaw_sd`` standard errors (``sqrt(noise_var_ft2 / n)``, the sonar's noise) away from its frozen mean
is unfrozen, so its soundings are eligible again and it is computed anew (``thawed`` counts them).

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

Schedule (simulated time), ``schedule``:

* ``"round"`` (default): one full estimate (all ``K`` subsets) each time :meth:`estimate` is called;
  MDKC calls it once per consensus round (every 40 s).
* ``"field"``: the field code's schedule: one subset every ``subset_period_s`` (1 s), drawn from the
  samples taken by then (and eligible under the freezing at that time); every ``n_subsets`` subsets
  are combined into a new estimate (every ~25 s), which is what :meth:`estimate` returns until the
  next. Each subset therefore sees a different, older slice of the data, and cells freeze about
  1.6 times as often. Costs ~1.6x the round schedule.

Subset size: ``Ns = min(N, max(floor(5 N^(1/ln ln N)), ceil(min_subset_fraction * N)))``; the default
``min_subset_fraction = 0`` is the paper's rule, whose fraction falls from 60 % at N = 200 to 3 % at
N = 10,000 (late cells then see about one sample per subset or none).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from channel_env.onboard.estimators._fast_gpr_banded import GridFrame, subset_predictions
from channel_env.onboard.estimators.base import Estimator

PAPER_LENGTH_M = 28.8 * 0.3048
SOLVERS = ("banded", "dense")
COMBINES = ("mean", "bcm", "rbcm", "informed")
#: ``combine="informed"``: a cell some subset holds a sample of (variance reduction >= this share of
#: the prior in one subset at least) takes the informed mean; others keep the zero prior.
INFORMED_MIN_GAIN = 0.5
SCHEDULES = ("round", "field")
#: The authors' combination and no thawing (add ``thin_radius_m=5.0`` for their literal thinning).
AUTHORS_FORM = {"combine": "mean", "thaw_sd": None}
#: Default thinning radius in cells: the field code's 5 m on its 10 m cells (``thin_radius_m=None``).
THIN_RADIUS_CELLS = 0.5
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
                 freeze_var: float = 0.015, thin_radius_m: float | None = None, solver: str = "banded",
                 combine: str = "informed", eps: float = 1e-12, schedule: str = "round",
                 subset_period_s: float = 1.0, min_subset_fraction: float = 0.0,
                 thaw_sd: float | None = 3.0, **options):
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
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
        if combine not in COMBINES:
            raise ValueError(f"combine must be one of {COMBINES}, got {combine!r}")
        if not 0 < eps < 1e-6:
            raise ValueError(f"eps must be in (0, 1e-6), got {eps}")
        self.solver, self.combine, self.eps = solver, combine, float(eps)
        if schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {SCHEDULES}, got {schedule!r}")
        if not (isinstance(subset_period_s, (int, float)) and math.isfinite(subset_period_s) and subset_period_s > 0):
            raise ValueError(f"subset_period_s must be a positive number of seconds, got {subset_period_s!r}")
        if not (isinstance(min_subset_fraction, (int, float)) and 0.0 <= min_subset_fraction <= 1.0):
            raise ValueError(f"min_subset_fraction must be in [0, 1], got {min_subset_fraction!r}")
        if thin_radius_m is None:
            thin_radius_m = THIN_RADIUS_CELLS * float(geometry.cell_size_m)
        if isinstance(thin_radius_m, bool) or not (isinstance(thin_radius_m, (int, float)) and
                                                   math.isfinite(thin_radius_m) and thin_radius_m >= 0):
            raise ValueError(f"thin_radius_m must be a number of metres >= 0 or None, got {thin_radius_m!r}")
        self.thin_radius_m = float(thin_radius_m)
        self.schedule, self.subset_period_s = schedule, float(subset_period_s)
        self.min_subset_fraction = float(min_subset_fraction)
        if thaw_sd is not None and not (isinstance(thaw_sd, (int, float)) and not isinstance(thaw_sd, bool)
                                        and math.isfinite(thaw_sd) and thaw_sd > 0):
            raise ValueError(f"thaw_sd must be None or a number of standard errors > 0, got {thaw_sd!r}")
        self.thaw_sd = None if thaw_sd is None else float(thaw_sd)
        self.thawed = 0
        self._next_subset_t = self.subset_period_s     # field schedule: time of the next subset
        self._pending: list[tuple[np.ndarray, np.ndarray]] = []
        self._have_estimate = False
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

    def eligible(self, upto_t: float | None = None) -> np.ndarray:
        """Indices of the samples eligible now (thinning around frozen cells: earliest only); with
        ``upto_t``, among the samples taken by then."""
        n = self._n
        taken = np.ones(n, dtype=bool) if upto_t is None else self._t[:n] <= upto_t + 1e-9
        cell = self._cell[:n]
        thin = taken & (cell >= 0)
        thin[thin] = self.frozen[cell[thin]]
        if not thin.any():
            return np.flatnonzero(taken)
        idx = np.flatnonzero(thin)
        order = idx[np.lexsort((idx, self._t[idx]))]          # by time, then arrival
        _, first = np.unique(cell[order], return_index=True)
        keep = taken & ~thin
        keep[order[first]] = True
        return np.flatnonzero(keep)

    # ------------------------------------------------------------------ estimate
    def subset_size(self, n: int) -> int:
        """Samples per subset for ``n`` eligible: the paper's rule, raised to ``min_subset_fraction * n``."""
        return min(n, max(subset_size(n), math.ceil(self.min_subset_fraction * n)))

    def _thaw(self) -> None:
        """``thaw_sd``: a frozen cell whose own soundings (within ``thin_radius_m`` of its centre, all of
        them, the thinned ones too) average more than ``thaw_sd`` standard errors (``noise_var_ft2 / n``)
        from its frozen mean is computed again, its soundings eligible again."""
        if self.thaw_sd is None or not self.frozen.any():
            return
        cell = self._cell[:self._n]
        ok = cell >= 0
        m = self.geometry.n_cells
        cnt = np.bincount(cell[ok], minlength=m)
        tot = np.bincount(cell[ok], weights=self._d[:self._n][ok], minlength=m)
        have = self.frozen & (cnt > 0)
        gap = np.abs(tot[have] / cnt[have] - self._mean[have])
        bad = np.flatnonzero(have)[gap > self.thaw_sd * np.sqrt(self.noise_var_ft2 / cnt[have])]
        self.frozen[bad] = False
        self.thawed += len(bad)

    def estimate(self, t):
        self._thaw()
        if self.schedule == "field":
            return self._estimate_field(float(t))
        el = self.eligible()
        N = len(el)
        if N <= 5:
            return None
        if N <= 20:
            K, ns = 1, N
            subsets = el[None, :]
        else:
            K, ns = self.n_subsets, self.subset_size(N)
            subsets = np.stack([self.rng.choice(el, size=ns, replace=False) for _ in range(K)])
        cells = self._cells_to_compute(el)
        mk, vk = self._predict(subsets, cells)
        self._publish(*self._combine_at(mk, vk, cells, K), N=N, K=K, ns=ns, cells=len(cells))
        return self._mean.copy(), self._var.copy()

    def _estimate_field(self, t: float):
        """The field's schedule: one subset every ``subset_period_s`` from the samples taken by then;
        every ``n_subsets`` subsets (or one, while ``N <= 20``) combine into a new estimate."""
        while self._next_subset_t <= t + 1e-9:
            ts = self._next_subset_t
            self._next_subset_t += self.subset_period_s
            el = self.eligible(upto_t=ts)
            N = len(el)
            if N <= 5:
                continue
            cells = self._cells_to_compute(el)
            if N <= 20:
                mk, vk = self._predict(el[None, :], cells)
                self._pending.clear()
                self._publish(*self._combine_at(mk, vk, cells, 1), N=N, K=1, ns=N, cells=len(cells))
                continue
            ns = self.subset_size(N)
            sub = self.rng.choice(el, size=ns, replace=False)[None, :]
            mk, vk = self._predict(sub, cells)
            m = self.geometry.n_cells
            full_m, full_v = np.zeros(m), np.ones(m)
            full_m[cells], full_v[cells] = mk[0], vk[0]
            self._pending.append((full_m, full_v))
            if len(self._pending) >= self.n_subsets:
                live = np.flatnonzero(~self.frozen)
                mk = np.stack([p[0][live] for p in self._pending])
                vk = np.stack([p[1][live] for p in self._pending])
                K = len(self._pending)
                self._pending.clear()
                self._publish(*self._combine_at(mk, vk, live, K), N=N, K=K, ns=ns, cells=len(live))
        if not self._have_estimate:
            return None
        return self._mean.copy(), self._var.copy()

    def _predict(self, subsets: np.ndarray, cells: np.ndarray):
        """Per-subset ``(mean, var)`` at ``cells``, each ``(K, len(cells))``."""
        K = len(subsets)
        if not len(cells):
            return np.zeros((K, 0)), np.ones((K, 0))
        X = self._xy[subsets]                                        # (K, ns, 2)
        mu = self._prior_mean(subsets)
        y = self._d[subsets] - mu                                    # (K, ns)
        if self.solver == "dense":
            mk, vk = _dense_predictions(X, y, self.geometry.centers_xy[cells], self.ks, self.noise_var)
        else:
            f = self._frame
            mk, vk = subset_predictions(f.to_uv(X), y, f.cell_line[cells], f.cell_pos[cells], f.line_u,
                                        f.pos_v, self.ks, self.noise_var, self.eps)
        return mk + mu, vk

    def _prior_mean(self, subsets: np.ndarray) -> float:
        """The regression's prior mean: 0 ft (the authors'), or with ``combine="informed"`` the mean of
        the soundings in the subsets."""
        return float(self._d[subsets].mean()) if self.combine == "informed" else 0.0

    def _combine_at(self, mk, vk, cells, K):
        mean = np.zeros(self.geometry.n_cells)
        var = np.full(self.geometry.n_cells, self._uncomputed_var(K))
        mean[cells], var[cells] = self._combine(mk, vk)
        return mean, var

    def _publish(self, mean, var, **info):
        """Keep frozen cells, freeze the newly confident ones, store the estimate."""
        mean[self.frozen] = self._mean[self.frozen]
        var[self.frozen] = self._var[self.frozen]
        newly = ~self.frozen & (var <= self.freeze_var)
        self.frozen |= newly
        self._mean, self._var = mean, var
        self._have_estimate = True
        self.last_info = {"N": info["N"], "K": info["K"], "Ns": info["ns"], "cells": info["cells"],
                          "newly_frozen": int(newly.sum())}

    @property
    def unmeasured_var_ft2(self) -> float:
        """An unmeasured cell's combined variance with every subset: ``1/K`` for ``combine="mean"``, else 1."""
        return float(self._uncomputed_var(self.n_subsets))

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
        if self.combine == "informed":
            gain = np.clip(pv - vk, 0.0, pv)                   # each subset's variance reduction at the cell
            w = gain.sum(0)
            informed = gain.max(0) >= INFORMED_MIN_GAIN * pv
            mean = np.where(informed, (gain * mk).sum(0) / np.where(w > 0, w, 1.0), 0.0)
            return mean, np.where(informed, vk.sum(0) / K ** 2, pv)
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
        for dr in range(-min(r, rows - 1), min(r, rows - 1) + 1):        # offsets beyond the map reach nothing
            for dc in range(-min(r, cols - 1), min(r, cols - 1) + 1):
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
