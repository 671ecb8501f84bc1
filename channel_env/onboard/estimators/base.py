"""The estimator interface: accepted soundings in, a per-cell Gaussian belief out.

An estimator belongs to one vehicle. It is given the map geometry, the sonar noise variance and a
``np.random.Generator``; it receives accepted soundings (own and teammates') through :meth:`add` and
returns its local estimate through :meth:`estimate`: ``(mean_ft, var_ft2)``, flat arrays over all
cells (row-major), or ``None`` when it has too little data to say anything (then the fusion keeps the
prior). ``min_interval_s`` is its intake rule (at most one own sounding per interval);
:meth:`Estimator.map_period_options` says what the config's ``map_period_s`` sets (``cell_kalman``: the
``share_soundings`` map epochs; the GPs' MDKC keeps its own ``round_period_s``).

An estimator that bins soundings by cell (``bins_cells = True``: ``cell_kalman``, ``exact_gp``) is
given them as flat cell indices through :meth:`add_cells` instead, by the onboard intake and by the
fusions; one that uses the positions inside a cell (``fast_gpr``) keeps ``bins_cells = False`` and
gets :meth:`add`.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import numpy as np

from channel_env.onboard.geometry import MapGeometry


class Estimator(abc.ABC):
    """Abstract per-vehicle bathymetry estimator."""

    name: ClassVar[str] = "abstract"
    #: Default fusion for this estimator (a name :func:`channel_env.onboard.fusion.fusion_class` knows).
    default_fusion: ClassVar[str] = "mdkc"
    #: Intake: at most one own sounding per this many seconds (0 = every reading).
    min_interval_s: ClassVar[float] = 0.0
    #: The fusions whose map epochs the config's ``map_period_s`` sets for this estimator (the fusion
    #: option of that name); with any other fusion the period is the fusion's own option.
    map_period_fusions: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def map_period_options(cls, fusion: str | None, map_period_s: float) -> dict:
        """The fusion options the config's ``map_period_s`` gives this estimator under ``fusion``
        (None = :attr:`default_fusion`): ``{"map_period_s": ...}`` for a fusion in
        :attr:`map_period_fusions`, else ``{}``. :meth:`OnboardAutonomy.from_config
        <channel_env.onboard.autonomy.OnboardAutonomy.from_config>` merges it under the user's
        ``fusion_options``."""
        if (fusion or cls.default_fusion) in cls.map_period_fusions:
            return {"map_period_s": float(map_period_s)}
        return {}

    def __init__(self, geometry: MapGeometry, *, noise_var_ft2: float = 1.0,
                 rng: np.random.Generator | None = None, **options):
        if options:
            raise TypeError(f"{type(self).__name__} got unknown option(s): {sorted(options)}")
        if not noise_var_ft2 > 0:
            raise ValueError(f"noise_var_ft2 must be > 0, got {noise_var_ft2}")
        self.geometry = geometry
        self.noise_var_ft2 = float(noise_var_ft2)
        self.rng = rng if rng is not None else np.random.default_rng()

    @abc.abstractmethod
    def add(self, t: np.ndarray, xy: np.ndarray, depth_ft: np.ndarray) -> None:
        """Take accepted soundings: times (n,), local positions (n, 2) metres, depths (n,) feet."""

    #: True when the estimator uses only each sounding's cell: the callers then use :meth:`add_cells`.
    bins_cells: ClassVar[bool] = False

    def add_cells(self, flat_idx: np.ndarray, depth_ft: np.ndarray) -> None:
        """Take accepted soundings by cell: flat cell indices (n,) (``-1`` = off the grid, ignored) and
        depths (n,) feet. This default places each at its cell's centre, time 0, through :meth:`add`;
        an estimator with ``bins_cells = True`` overrides it with its own binned intake."""
        idx = np.asarray(flat_idx, dtype=np.int64).ravel()
        d = np.asarray(depth_ft, dtype=float).ravel()
        ok = idx >= 0
        if ok.any():
            self.add(np.zeros(int(ok.sum())), self.geometry.centers_xy[idx[ok]], d[ok])

    @abc.abstractmethod
    def estimate(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The local estimate now: ``(mean_ft, var_ft2)`` flat over all cells, or None."""

    @property
    def prior(self) -> tuple[np.ndarray, np.ndarray]:
        """The belief before any data: mean 0 ft (never 'deep'), variance of the prior."""
        m = self.geometry.n_cells
        return np.zeros(m), np.full(m, self.prior_var_ft2)

    prior_var_ft2: float = 1.0

    @property
    def unmeasured_var_ft2(self) -> float:
        """The variance this estimator reports for a cell no data reaches (its variance scale)."""
        return float(self.prior_var_ft2)
