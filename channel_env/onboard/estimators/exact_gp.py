"""``exact_gp``: the full GP posterior with Fast GPR's kernel and noise, on binned soundings.

Kernel ``k(x, x') = exp(-ks |x - x'|^2)`` (signal variance 1), noise variance ``noise_var`` (0.1),
prior mean zero. Soundings are binned to the cell centres (a lattice exactly as fine as the cells):
``n`` readings in one cell with mean ``ybar`` are one reading ``ybar`` at the centre with noise
``noise_var / n`` (exact for readings taken at the centre; for a reading elsewhere in its cell the
position is moved to the centre, at most ``cell_size / sqrt 2`` away). The posterior is then exact for
the binned data: mean ``k_*^T (K + diag(noise/n))^-1 y`` and variance
``1 - k_*^T (K + diag(noise/n))^-1 k_*`` at every cell centre (scikit-learn's
``GaussianProcessRegressor`` with the fixed RBF kernel, ``alpha = noise/n``, optimizer off; the tests
check 1e-6). No truncation: every kernel value is used.

Two forms, the same posterior (``form``, default ``"auto"``):

* ``"local"`` (the default on maps over 4,000 cells wherever ``ks h^2 >= 0.5``, i.e. on every grid with
  the default kernel):
  tiles of 40 x 40 cells, each computed from the observations within a halo of ``ceil(20 / (ks h^2))``
  cells (10 for the authors' kernel) by an incremental Cholesky factor in data space; cost and memory
  linear in cells, nothing stored for a tile without data (:mod:`._exact_gp_local`, which states the
  truncation rule and its measured error: 5e-12 ft in the mean, < 1e-12 relative in the variance at
  halo 10; the tests assert 1e-6 ft and 1e-4 relative against the dense form, on grids of 1-20 m).
* ``"dense"`` (the default on maps of up to 4,000 cells, every built-in and random map, where it is
  faster and keeps the committed results bit for bit; chosen on any map the dense form fits where the
  kernel spans many cells, ``ks h^2 < 0.5``, e.g. ``ks=0.005`` on 5 m cells; or asked for): no
  truncation at all, below. Memory ``8 m^2`` bytes per vehicle, so it refuses
  maps above ``dense_max_cells`` (6000) with a clear error.

The dense form (incremental and exact): every observation point is a cell centre, so the posterior at
the centres is the Gaussian posterior of the latent field on the lattice, and new data is a Kalman update
of it. The state is the posterior covariance ``Sigma`` (m x m, starts as the kernel matrix ``C``), the
mean and the variance. Soundings are only counted in :meth:`add` / :meth:`add_cells`; at
:meth:`estimate`, if any arrived, the ``r`` cells ``S`` that got readings since the last estimate are
one observation each (their new readings' mean, noise ``noise_var / (new count)``; Gaussian likelihoods
multiply, so this equals the batch posterior with the total counts exactly):
``G = Sigma[:, S] L^-T`` with ``L L^T = Sigma[S, S] + R``; ``mean += G L^-1 (y_S - mean_S)``,
``var -= rowsum(G^2)``, ``Sigma -= G G^T``. The last product is deferred: ``Sigma = Sigma0 - U U^T``
with the ``G`` columns stacked in ``U`` and folded into ``Sigma0`` (one matrix product) once ``U``
holds ``fold_cols`` (64) columns, so a round with a few new cells costs ``O(m r (r + cols(U)))`` and
``O(m^2)`` memory traffic only every few rounds. Rounding (not truncation) is the only error; a
mission-length test compares with a fresh dense solve (measured 4e-14 on ``paper-1``). Values below
1e-150 (kernel entries, update columns) are set to 0 so that products never fall into subnormal
floating point (30x slower); the change is below 1e-150 per entry.

Recomputation: :meth:`estimate` updates only when soundings arrived since the last call (otherwise
it returns the cached posterior).

Arguments: ``ks`` (m^-2; default the authors' 0.005 m^-2 scaled to the grid, below) or ``length_m``, ``noise_var`` (0.1, or ``"sonar"``: the
sonar's noise variance, 1 ft^2 by default), ``signal_var_ft2`` (1.0), ``prior_mean_ft`` (0.0, or
``"data"``: the mean of every reading so far), ``calibrated`` (False), ``form`` ("auto" | "local" |
"dense"), ``tile`` / ``halo`` (the local form's; None = 40 and the rule above), ``fold_cols`` (64, the dense
form's), ``dense_max_cells`` (6000), ``max_cells`` (10^6: larger maps are refused with a clear error).
The defaults are the authors' settings.

Kernel on other grids (``ks=None``, default): ``0.005 (20 / cell_size_m)^2`` m^-2, the authors' kernel
in cells (``ks h^2 = 2``: a neighbour's correlation is 0.135 on every grid; exactly 0.005 on their 20 m
cells). Their kernel in metres (``ks=0.005``) on 5 m cells correlates neighbours at 0.88: the posterior
carries deep readings into shallow cells a few metres away, whether or not they were sounded (on
``random:1000``, 5 m cells, sounded cells of 18.9 ft came out at 20.1 ft, and PBACS and pursuit
declared false channels under every channel test and fusion tried), and MDKC's kernel correlation is
then numerically singular (the nugget rule of :mod:`~channel_env.onboard.fusion.mdkc`). Scaled, both
found valid channels there (pursuit 286 s, PBACS 486 s) and the fusion needs no nugget. Give ``ks`` or
``length_m`` for a kernel in metres (a seabed's known correlation length).

Calibration (``calibrated=True``): ``noise_var="sonar"`` and ``signal_var_ft2=25``
(``((26 - 6)/4)^2``: a quarter of the paper fields' documented depth range as one standard deviation;
set ``signal_var_ft2`` for your water), keeping the zero prior mean (an unmeasured cell is never
"deep"). With the authors' noise 0.1 ft^2 (the sonar's is 1 ft^2) and signal variance 1 ft^2 (depths
span 20 ft) the posterior is over-confident: after a lawnmower pass of ``paper-1`` 44 % of cells hold
their truth within 2 sigma, 95 % calibrated (``benchmarks/bench_estimation.py --quick``).
``prior_mean_ft="data"`` (the mean of the readings so far) is exact too (the posterior is linear in
the prior mean: ``mean = mean_0 + m0 (1 - h)``, ``h`` the posterior of all-ones data, updated with the
same gains), but unsafe with the mean-only channel test: unmeasured cells sit at the data's mean
depth, and a lone vehicle whose first soundings are deep declares a channel through cells it never
measured (measured: 15 of 50 one-vehicle PBACS missions ended with a false channel,
``docs/results/paper-exact_gp-dataprior-pbacs/``); it is not part of ``calibrated``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from channel_env.onboard.estimators._exact_gp_local import LocalGP
from channel_env.onboard.estimators.base import Estimator

_TINY = 1e-150      # below this a value is set to 0: keeps products out of (very slow) subnormals
#: ``calibrated=True``'s signal variance: ((26 - 6) / 4)^2 ft^2, the paper fields' documented depth range.
CALIBRATED_SIGNAL_VAR_FT2 = 25.0


#: The default limit on the map size (both forms); the dense form also needs ``m <= dense_max_cells``.
MAX_CELLS = 10 ** 6
#: Largest map the dense form takes (memory ``8 m^2`` bytes per vehicle: 288 MB at 6000 cells).
DENSE_MAX_CELLS = 6000
#: ``form="auto"`` takes the dense form up to this many cells (every built-in and random map: results bit
#: for bit as committed, and faster there: its update is ``O(m r)`` against the local form's ``O(n^2 r)``
#: with ``n`` up to twice the cells of a window), the local form above.
AUTO_DENSE_CELLS = 4000
#: The local form needs ``ks h^2`` at least this (neighbour correlation <= 0.61); below, the dense form.
LOCAL_MIN_KH2 = 0.5
FORMS = ("auto", "local", "dense")

#: The authors' kernel, ``ks`` in m^-2, on their 20 m cells: ``ks h^2 = 2``, neighbour correlation exp(-2).
AUTHORS_KS, AUTHORS_CELL_M = 0.005, 20.0


def grid_relative_ks(cell_size_m: float) -> float:
    """The default ``ks``: the authors' kernel measured in cells, ``0.005 (20 / cell_size_m)^2`` m^-2
    (0.005 on 20 m cells, 0.08 on 5 m cells)."""
    return AUTHORS_KS * (AUTHORS_CELL_M / float(cell_size_m)) ** 2


def kernel_matrix(xy: np.ndarray, ks: float) -> np.ndarray:
    """``exp(-ks |x_a - x_b|^2)`` over the rows of ``xy`` (entries below 1e-150 set to 0)."""
    d2 = ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)
    C = np.exp(-ks * d2)
    C[C < _TINY] = 0.0
    return C


def lattice_kernel(geometry, ks: float) -> np.ndarray:
    """The kernel matrix over the cell centres, built as ``A (x) B`` (the lattice's rows, columns):
    equal to :func:`kernel_matrix` of ``centers_xy`` to rounding, since the centres form a regular
    (rotated) lattice; entries below 1e-150 set to 0."""
    rows, cols = geometry.shape
    kh2 = float(ks) * float(geometry.cell_size_m) ** 2
    A = np.exp(-kh2 * np.subtract.outer(np.arange(rows), np.arange(rows)) ** 2.0)
    B = np.exp(-kh2 * np.subtract.outer(np.arange(cols), np.arange(cols)) ** 2.0)
    A[A < _TINY] = 0.0
    B[B < _TINY] = 0.0
    C = np.kron(A, B)
    C[C < _TINY] = 0.0
    return C


class ExactGP(Estimator):
    name = "exact_gp"
    default_fusion = "mdkc"
    bins_cells = True
    min_interval_s = 0.5
    prior_var_ft2 = 1.0

    def __init__(self, geometry, *, noise_var_ft2=1.0, rng=None, ks: float | None = None,
                 length_m: float | None = None, noise_var: float | str = 0.1, fold_cols: int = 64,
                 max_cells: int = MAX_CELLS, form: str = "auto", dense_max_cells: int = DENSE_MAX_CELLS,
                 tile: int | None = None, halo: int | None = None, signal_var_ft2: float = 1.0, prior_mean_ft: float | str = 0.0,
                 calibrated: bool = False, **options):
        super().__init__(geometry, noise_var_ft2=noise_var_ft2, rng=rng, **options)
        if not isinstance(calibrated, bool):
            raise ValueError(f"calibrated must be True or False, got {calibrated!r}")
        if calibrated:
            noise_var = "sonar"
            signal_var_ft2 = CALIBRATED_SIGNAL_VAR_FT2 if signal_var_ft2 == 1.0 else signal_var_ft2
        self.calibrated = calibrated
        if noise_var == "sonar":
            noise_var = self.noise_var_ft2
        elif isinstance(noise_var, str) or isinstance(noise_var, bool):
            raise ValueError(f"noise_var must be a number of ft^2 or 'sonar', got {noise_var!r}")
        if isinstance(signal_var_ft2, bool) or not (isinstance(signal_var_ft2, (int, float)) and
                                                    np.isfinite(signal_var_ft2) and signal_var_ft2 > 0):
            raise ValueError(f"signal_var_ft2 must be a number > 0, got {signal_var_ft2!r}")
        if prior_mean_ft != "data" and (isinstance(prior_mean_ft, (bool, str)) or
                                        not (isinstance(prior_mean_ft, (int, float)) and np.isfinite(prior_mean_ft))):
            raise ValueError(f"prior_mean_ft must be a number of feet or 'data', got {prior_mean_ft!r}")
        self.signal_var_ft2 = float(signal_var_ft2)
        self.prior_var_ft2 = self.signal_var_ft2
        self.prior_mean_ft = prior_mean_ft if prior_mean_ft == "data" else float(prior_mean_ft)
        if ks is not None and length_m is not None:
            raise ValueError("give ks or length_m, not both")
        if length_m is not None:
            ks = 1.0 / (2.0 * float(length_m) ** 2)
        self.ks = grid_relative_ks(geometry.cell_size_m) if ks is None else float(ks)
        if not self.ks > 0 or not noise_var > 0:
            raise ValueError("ks and noise_var must be > 0")
        m = geometry.n_cells
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        if m > int(max_cells):
            raise ValueError(f"exact_gp: {m} cells > max_cells={max_cells} (the map is larger than this estimator "
                             "is tested for; raise estimator_options['max_cells'] or coarsen cell_size_m)")
        kh2 = self.ks * float(geometry.cell_size_m) ** 2
        self.kh2 = kh2
        if form == "auto":
            if kh2 >= LOCAL_MIN_KH2 and m > min(AUTO_DENSE_CELLS, int(dense_max_cells)):
                form = "local"
            elif m <= int(dense_max_cells):
                form = "dense"
            else:
                raise ValueError(
                    f"exact_gp on {m} cells of {geometry.cell_size_m:g} m with ks={self.ks:g} m^-2: the kernel spans "
                    f"many cells (ks h^2 = {kh2:.3g} < {LOCAL_MIN_KH2}), so only the dense form is exact, and "
                    f"{m} cells > dense_max_cells={dense_max_cells} (memory 8 m^2 bytes); use the default grid-relative "
                    "kernel (ks=None), a coarser cell_size_m, or raise estimator_options['dense_max_cells']")
        if form == "dense" and m > int(dense_max_cells):
            raise ValueError(f"exact_gp form='dense' keeps an m x m covariance; {m} cells > "
                             f"dense_max_cells={dense_max_cells} (use form='local')")
        self.form = form
        if int(fold_cols) < 1:
            raise ValueError(f"fold_cols must be >= 1, got {fold_cols}")
        self.noise_var = float(noise_var)
        self.fold_cols = int(fold_cols)
        self.count = np.zeros(m)
        self.total = np.zeros(m)
        self._pn = np.zeros(m)                   # readings since the last estimate, per cell
        self._ps = np.zeros(m)
        self._dirty = False
        self._sigma0 = None                      # lazily: kernel matrix, then folded posterior cov
        self._U = None
        self._k = 0
        self._mean = np.zeros(m)                 # posterior mean for a zero prior mean
        self._ones = np.zeros(m)                 # the same posterior for data all 1 (prior-mean weight)
        self._var = np.full(m, self.signal_var_ft2)
        self.n_updates = 0
        self._local = None
        if form == "local":
            self._local = LocalGP(geometry.shape, kh2, self.signal_var_ft2, tile=tile, halo=halo)
            self._mean, self._ones, self._var = self._local.mean0, self._local.ones, self._local.var

    def add(self, t, xy, depth_ft) -> None:
        xy = np.asarray(xy, float).reshape(-1, 2)
        self.add_cells(self.geometry.xy_to_flat(xy[:, 0], xy[:, 1]), depth_ft)

    def add_cells(self, flat_idx, depth_ft) -> None:
        idx = np.asarray(flat_idx).ravel()
        d = np.asarray(depth_ft, float).ravel()
        ok = idx >= 0
        if not ok.all():
            idx, d = idx[ok], d[ok]
        if idx.size == 0:
            return
        m = self.geometry.n_cells
        n = np.bincount(idx, minlength=m)
        s = np.bincount(idx, weights=d, minlength=m)
        self.count += n
        self.total += s
        self._pn += n
        self._ps += s
        self._dirty = True

    def binned(self):
        """``(cell indices, mean reading, noise variance per bin)`` of the bins with data."""
        b = np.flatnonzero(self.count > 0)
        return b, self.total[b] / self.count[b], self.noise_var / self.count[b]

    def estimate(self, t):
        if self._dirty:
            self._update()
        if not self.count.any():
            return None
        return self.posterior_mean(), self._var.copy()

    def current_prior_mean(self) -> float:
        """The prior mean in use: ``prior_mean_ft``, or with ``"data"`` the mean of every reading so far."""
        if self.prior_mean_ft != "data":
            return self.prior_mean_ft
        n = self.count.sum()
        return float(self.total.sum() / n) if n else 0.0

    def posterior_mean(self) -> np.ndarray:
        """Posterior mean at every cell: ``m0 + k^T (K + R)^-1 (y - m0) = mean_0 + m0 (1 - h)``, with
        ``mean_0`` the posterior for a zero prior mean and ``h`` that for data all ones (both exact)."""
        m0 = self.current_prior_mean()
        return self._mean + m0 * (1.0 - self._ones) if m0 else self._mean.copy()

    # ------------------------------------------------------------------ the Kalman update
    def _update(self) -> None:
        S = np.flatnonzero(self._pn)
        self._dirty = False
        if S.size == 0:
            return
        if self._local is not None:
            y = self._ps[S] / self._pn[S]
            R = self.noise_var / self._pn[S]
            self._pn[S] = 0.0
            self._ps[S] = 0.0
            self._local.add(S, y, R, self._bins)
            self.n_updates += 1
            return
        m = self.geometry.n_cells
        if self._sigma0 is None:
            self._sigma0 = lattice_kernel(self.geometry, self.ks)
            if self.signal_var_ft2 != 1.0:
                self._sigma0 *= self.signal_var_ft2
            self._U = np.empty((m, self.fold_cols))
        y = self._ps[S] / self._pn[S]
        R = self.noise_var / self._pn[S]
        self._pn[S] = 0.0
        self._ps[S] = 0.0
        k = self._k
        sig_s = self._sigma0[:, S]                                   # (m, r), a copy
        if k:
            sig_s -= self._U[:, :k] @ self._U[S, :k].T
        A = sig_s[S]
        A[np.diag_indices_from(A)] += R
        L = sla.cholesky(A, lower=True, check_finite=False)
        G = sla.solve_triangular(L, sig_s.T, lower=True, check_finite=False).T   # (m, r)
        G[np.abs(G) < _TINY] = 0.0
        a = sla.solve_triangular(L, np.stack([y - self._mean[S], 1.0 - self._ones[S]], axis=1), lower=True,
                                 check_finite=False)
        self._mean += G @ a[:, 0]
        self._ones += G @ a[:, 1]
        self._var -= np.einsum("ij,ij->i", G, G)
        np.maximum(self._var, 1e-12, out=self._var)
        r = S.size
        if k + r <= self.fold_cols:
            self._U[:, k:k + r] = G
            self._k = k + r
        else:                                                        # fold: one m x m pass
            W = np.concatenate([self._U[:, :k], G], axis=1) if k else G
            self._sigma0 -= W @ W.T
            self._k = 0
        self.n_updates += 1

    def _bins(self, flat: np.ndarray):
        """(count, total, noise variance) of these cells: the local form rebuilds a window from them."""
        return self.count[flat], self.total[flat], self.noise_var

    def covariance(self) -> np.ndarray:
        """The full posterior covariance at the cell centres (m x m; the dense form only: tests, diagnostics)."""
        if self._local is not None:
            raise ValueError("exact_gp: covariance() needs form='dense' (the local form keeps no m x m matrix)")
        if self._dirty:
            self._update()
        if self._sigma0 is None:
            return self.signal_var_ft2 * lattice_kernel(self.geometry, self.ks)
        k = self._k
        return self._sigma0 - self._U[:, :k] @ self._U[:, :k].T
