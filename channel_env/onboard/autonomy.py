"""One vehicle's onboard autonomy: sonar intake, estimator, map fusion, belief, channel test.

This is the part that runs unchanged on a vehicle computer (behind the MOOS-IvP bridge, ``bridge/``),
built by :meth:`OnboardAutonomy.from_config` from an :class:`~channel_env.onboard.config.OnboardConfig`
in the env and on the vehicle alike.
It depends only on soundings
(``t, x_m, y_m, depth_ft, confidence``), the map geometry, and a radio
(:class:`~channel_env.onboard.radio.Radio`); nothing from the simulator or PettingZoo.

Usage::

    auto = OnboardAutonomy.from_config("usv_0", geometry, radio, OnboardConfig(estimator="cell_kalman"),
                                       n_vehicles=3, rng=rng)
    auto.add_soundings(t, x, y, depth_ft, confidence)     # as readings arrive
    auto.skip_missed_rounds(now)                          # a host that fell behind (below)
    while auto.next_event_time() <= now:                  # at the times it asks for
        t = auto.next_event_time(); auto.send_phase(t); auto.receive_phase(t)
    auto.belief.mean, auto.belief.var, auto.belief.version, auto.channel

Missed rounds: a host that calls the phases late by a round period or more (a restarted vehicle
computer, a ``start_time`` far in the past) would run every missed round one after another, each
message stale to the teammates, and could hang its first step; :meth:`OnboardAutonomy.skip_missed_rounds`
drops those rounds, up to the one begun within the last period, and counts them
(``rounds_skipped``). The env never misses a round and never calls it. :meth:`OnboardAutonomy.resume_belief`
puts back a logged map epoch (a restart), the rounds up to it done.

Intake: a reading is accepted when ``confidence > min_confidence`` (default 99 %), it lies on the
grid, and at least the estimator's ``min_interval_s`` has passed since the last accepted one; then
the outlier gate (:mod:`channel_env.onboard.outlier_gate`, ``outlier_gate_k``, default 5; None = off)
drops readings far from the median of their cell's other readings (this batch and the vehicle's
recent ones; counted in ``stats["outliers_rejected"]``).

Belief: per-cell mean (ft) and variance (ft^2) as ``(rows, cols)`` arrays, a version number that
advances on each map epoch, the epoch's time, the vehicle's own sample count per cell. The channel
test runs on each new epoch; :attr:`OnboardAutonomy.channel` holds its result. It looks for a path
from any start cell to any goal cell through navigable cells that pass a per-cell rule
(``channel_test``):

* ``"mean"`` (default, the paper's): the belief mean >= threshold, variance ignored;
* ``"confident"``: the posterior probability that the cell is deeper than the threshold,
  ``Phi((mean - threshold) / sqrt(var))``, is at least ``channel_confidence`` (default 0.95), i.e.
  ``mean >= threshold + z_p sqrt(var)`` (``z_0.95 = 1.645``). It is only as good as the variance is
  calibrated: with the exact GP's authors' settings (signal 1 ft^2, noise 0.1 ft^2) a cell measured a
  few times has ``sqrt(var)`` of 0.05-0.3 ft, so the margin is small; ``calibrated=True`` widens it.

and, with ``channel_sounded`` (default True), every cell of the channel has been *sounded*: it holds at
least one accepted reading, this vehicle's or a teammate's as the fusion's messages tell
(:attr:`BeliefView.sounded`). A single-beam sonar sees only the cell beneath it, so a cell nobody
sounded is a guess of the estimator's. On the paper's 20 m cells the GP's mean at an unsounded cell
stays far below any threshold (neighbour correlation 0.14), so the rule changes nothing there; on 5 m
cells (0.88) the GP carries deep readings into unsounded shallow cells, and without the rule every
method declared false channels (``random:1000``: PBACS and pursuit, with the mean and the confident
test, MDKC or shared soundings, the authors' or calibrated kernel). ``channel_sounded=False`` is the
paper's rule, belief only.
"""

from __future__ import annotations

import numpy as np

from channel_env import grid
from channel_env.onboard.config import CHANNEL_TESTS, SETTINGS, OnboardConfig, OnboardConfigError
from channel_env.onboard.estimators import make_estimator
from channel_env.onboard.fusion import fusion_class
from channel_env.onboard.outlier_gate import OutlierGate, gate_batches


class BeliefView:
    """Read-only view of a vehicle's belief (what ``env.unwrapped.onboard(agent)`` returns)."""

    __slots__ = ("_a",)

    def __init__(self, autonomy: OnboardAutonomy):
        self._a = autonomy

    @property
    def name(self) -> str:
        return self._a.name

    @property
    def geometry(self):
        return self._a.geometry

    @property
    def mean(self) -> np.ndarray:
        return self._a._mean2d

    @property
    def var(self) -> np.ndarray:
        return self._a._var2d

    @property
    def version(self) -> int:
        return self._a.version

    @property
    def t_updated(self) -> float:
        return self._a.t_updated

    @property
    def unmeasured_var(self) -> float:
        """The variance the own estimator gives a cell no data reaches (``Estimator.unmeasured_var_ft2``):
        1 for the GPs, 1/K for Fast GPR's ``combine="mean"``, ``prior_var_ft2`` for ``cell_kalman``."""
        return self._a.estimator.unmeasured_var_ft2

    @property
    def sample_count(self) -> np.ndarray:
        return self._a._count2d

    @property
    def sounded(self) -> np.ndarray:
        """``(rows, cols)`` bool, read-only: cells known to hold at least one accepted sounding, own or
        a teammate's (as its messages tell; :mod:`~channel_env.onboard.fusion.base`). Live: own
        readings mark their cells at once, teammates' when their messages are fused."""
        return self._a._sounded2d

    @property
    def n_samples(self) -> int:
        """Own readings accepted so far (the sum of ``sample_count``)."""
        return self._a.n_own

    @property
    def channel(self):
        return self._a.channel

    @property
    def stats(self) -> dict:
        gate = self._a.gate
        return {**self._a.fusion.stats, "outliers_rejected": 0 if gate is None else gate.rejected}

    @property
    def nav_fix(self) -> tuple[float, float, float, int]:
        """This vehicle's own last navigation fix: (t, x_m, y_m, heading 0-7), as NAV_X/NAV_Y give it."""
        return self._a.nav_fix

    @property
    def pose(self) -> tuple[int, int, int]:
        """This vehicle's pose: ``(row, col, heading)`` of its last navigation fix (row and col ``-1``
        off the grid). *Pose* means (cell, heading) throughout the code; a position in metres is a fix."""
        return self._a.pose

    @property
    def cell(self) -> tuple[int, int]:
        """Grid cell ``(row, col)`` of :attr:`pose` (``(-1, -1)`` off the grid)."""
        return self._a.pose[:2]

    @property
    def teammates(self) -> dict:
        """Last node report heard from each teammate: name -> (t, x_m, y_m, heading)."""
        return dict(self._a.teammates)

    def __repr__(self):
        return f"BeliefView({self.name!r}, version={self.version}, t_updated={self.t_updated:g})"


def check_channel_test(rule, confidence, sounded=True) -> None:
    """Raise ``ValueError`` naming the problem for an unknown rule, a confidence outside (0.5, 1) or a
    ``channel_sounded`` that is not a bool (the checks of :data:`~channel_env.onboard.config.ONBOARD_SETTINGS`)."""
    for key, v in (("channel_sounded", sounded), ("channel_test", rule), ("channel_confidence", confidence)):
        try:
            SETTINGS[key].check(v)
        except ValueError as e:
            raise OnboardConfigError(key, str(e)) from None


def passable_cells(mean, var, navigable, threshold_ft: float, rule: str = "mean",
                   confidence: float = 0.95, sounded=None) -> np.ndarray:
    """The cells a channel may use: navigable and ``mean >= threshold`` (``"mean"``) or also
    ``mean >= threshold + z sqrt(var)`` with ``z = Phi^-1(confidence)`` (``"confident"``); and, when
    ``sounded`` (bool, the shape of ``mean``) is given, sounded."""
    mean = np.asarray(mean, dtype=float)
    ok = np.asarray(navigable, dtype=bool) & (mean >= threshold_ft)
    if sounded is not None:
        ok &= np.asarray(sounded, dtype=bool)
    if rule == "confident":
        from scipy.special import ndtri

        z = float(ndtri(float(confidence)))
        ok &= (mean - threshold_ft) >= z * np.sqrt(np.maximum(np.asarray(var, dtype=float), 0.0))
    elif rule != "mean":
        raise ValueError(f"channel_test must be one of {CHANNEL_TESTS}, got {rule!r}")
    return ok


def _ro(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v


class OnboardAutonomy:
    """Per-vehicle autonomy; see the module docstring. :meth:`from_config` builds one from an
    :class:`~channel_env.onboard.config.OnboardConfig` (the env and the bridge both do)."""

    @classmethod
    def from_config(cls, name: str, geometry, radio, config: OnboardConfig, *, n_vehicles: int = 1,
                    rng: np.random.Generator | None = None) -> OnboardAutonomy:
        """The one onboard builder: every setting of ``config``, the estimator's map period
        (:meth:`~channel_env.onboard.config.OnboardConfig.fusion_kwargs`) and the sonar noise variance."""
        if not isinstance(config, OnboardConfig):
            raise TypeError(f"config must be an OnboardConfig, got {type(config).__name__}")
        return cls(name, geometry, radio, estimator=config.estimator,
                   estimator_options=dict(config.to_dict()["estimator_options"]), fusion=config.fusion,
                   fusion_options=config.fusion_kwargs(), n_vehicles=n_vehicles,
                   noise_var_ft2=config.noise_var_ft2, min_confidence=config.min_confidence,
                   outlier_gate_k=config.outlier_gate_k, rng=rng, channel_test=config.channel_test,
                   channel_confidence=config.channel_confidence, channel_sounded=config.channel_sounded)

    def __init__(self, name: str, geometry, radio, *, estimator: str = "cell_kalman",
                 estimator_options: dict | None = None, fusion: str | None = None,
                 fusion_options: dict | None = None, n_vehicles: int = 1,
                 noise_var_ft2: float = 1.0, min_confidence: float = 99.0,
                 outlier_gate_k: float | None = 5.0, rng: np.random.Generator | None = None,
                 channel_test: str = "mean", channel_confidence: float = 0.95, channel_sounded: bool = True):
        self.name = name
        check_channel_test(channel_test, channel_confidence, channel_sounded)
        self.channel_sounded = bool(channel_sounded)
        self.channel_rule = str(channel_test)
        self.channel_confidence = float(channel_confidence)
        self.geometry = geometry
        self.radio = radio
        self.rng = rng if rng is not None else np.random.default_rng()
        self.min_confidence = float(min_confidence)
        try:
            SETTINGS["outlier_gate_k"].check(outlier_gate_k)
        except ValueError as e:
            raise OnboardConfigError("outlier_gate_k", str(e)) from None
        self.gate = None if outlier_gate_k is None else OutlierGate(float(np.sqrt(noise_var_ft2)), outlier_gate_k,
                                                                     geometry.n_cells)
        self.estimator = make_estimator(estimator, geometry, noise_var_ft2=noise_var_ft2, rng=self.rng,
                                        **(estimator_options or {}))
        fname = fusion or self.estimator.default_fusion
        self.fusion = fusion_class(fname)(name, geometry, radio, self.estimator, n_vehicles=n_vehicles,
                                          rng=self.rng, **(fusion_options or {}))
        self.version = 0
        self.t_updated = 0.0
        self.channel: list[tuple[int, int]] | None = None
        self._min_interval = float(self.estimator.min_interval_s)
        self._last_accept = -np.inf
        self._count = np.zeros(geometry.n_cells, dtype=np.int64)
        self.n_own = 0
        self._count2d = _ro(self._count.reshape(geometry.shape))
        self.teammates: dict[str, tuple[float, float, float, int]] = {}
        self.nav_fix: tuple[float, float, float, int] = (0.0, float("nan"), float("nan"), 0)
        self.pose: tuple[int, int, int] = (-1, -1, 0)  # (row, col, heading) of the fix
        self._teammate_flat: dict[str, int] = {}
        self._heard_version = None
        self.rounds_skipped = 0
        self._sounded2d = _ro(self.fusion.sounded.reshape(geometry.shape))
        self._publish()
        self.view = BeliefView(self)

    # ----------------------------------------------------------------- node reports
    def update_nav(self, t: float, x_m: float, y_m: float, heading: int, report: bool = True) -> None:
        """A navigation fix of this vehicle (cell centre reached); broadcast it as a node report."""
        self.nav_fix = (float(t), float(x_m), float(y_m), int(heading))
        f = self.geometry.point_to_flat(float(x_m), float(y_m))
        r, c = divmod(f, self.geometry.shape[1]) if f >= 0 else (-1, -1)
        self.pose = (int(r), int(c), int(heading))
        if report:
            self.radio.send_node_report(x_m, y_m, heading)

    def poll(self) -> None:
        """Take in the node reports heard since the last poll (teammates' last-heard fixes)."""
        version = getattr(self.radio, "heard_version", None)
        if version is not None and version == self._heard_version:
            return
        self._heard_version = version
        heard = self.radio.node_reports()
        for name, rep in heard.items():
            old = self.teammates.get(name)
            if old is None or old[0] != rep[0]:
                self.teammates[name] = rep
                self._teammate_flat[name] = self.geometry.point_to_flat(rep[1], rep[2])

    @property
    def teammate_cells(self) -> list[int]:
        """Flat cell index of each teammate's last-heard position (on the grid only)."""
        return [f for f in self._teammate_flat.values() if f >= 0]

    # ----------------------------------------------------------------- intake
    def add_soundings(self, t, x, y, depth_ft, confidence, flat_idx=None) -> int:
        """Take sonar readings; returns how many were accepted. ``flat_idx`` is an optional fast path
        (the caller already knows each reading's cell). :func:`add_soundings_many` is the same intake
        for many vehicles' batches in one call (the outlier gate batched over them)."""
        return add_soundings_many([self], [(t, x, y, depth_ft, confidence, flat_idx)])[0]

    def _intake_filter(self, t, x, y, depth_ft, confidence, flat_idx):
        """The confidence, grid and interval rules: the readings that reach the outlier gate."""
        t = np.asarray(t, dtype=float).ravel()
        if t.size == 0:
            return t, t, t, t, np.zeros(0, dtype=np.int64)
        d = np.asarray(depth_ft, dtype=float).ravel()
        x = np.asarray(x, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
        if not (d.size == x.size == y.size == t.size):
            raise ValueError(f"soundings need equal lengths: t {t.size}, x {x.size}, y {y.size}, depth {d.size}")
        idx = self.geometry.xy_to_flat(x, y) if flat_idx is None else np.asarray(flat_idx).ravel()
        ok = (np.asarray(confidence, dtype=float) > self.min_confidence) & (idx >= 0) & np.isfinite(d)
        if ok.shape != t.shape:
            ok = np.broadcast_to(ok, t.shape)
        if self._min_interval > 0:
            keep = np.zeros_like(ok)
            last = self._last_accept
            for i in np.flatnonzero(ok):
                if t[i] - last >= self._min_interval - 1e-9:
                    keep[i] = True
                    last = t[i]
            self._last_accept = last
            ok = keep
        if not ok.all():
            t, x, y, d, idx = t[ok], x[ok], y[ok], d[ok], idx[ok]
        return t, x, y, d, idx

    def _intake_commit(self, t, x, y, d, idx) -> int:
        """Accepted readings (past the gate) into the counts, the estimator and the fusion."""
        n = int(t.size)
        if n == 0:
            return 0
        np.add.at(self._count, idx, 1) if n < 64 else self._count.__iadd__(np.bincount(idx, minlength=self._count.size))
        self.n_own += n
        xy = np.column_stack((x, y))
        if self.estimator.bins_cells:
            self.estimator.add_cells(idx, d)
        else:
            self.estimator.add(t, xy, d)
        self.fusion.mark_sounded(idx)
        self.fusion.on_own_soundings(t, xy, d, idx)
        return n

    # ----------------------------------------------------------------- events
    def next_event_time(self) -> float:
        return float(self.fusion.next_event_time())

    def send_phase(self, t: float) -> None:
        self.fusion.send_phase(float(t))

    def skip_missed_rounds(self, t: float) -> int:
        """Drop the fusion rounds due a round period or more before ``t`` (module docstring): the next
        event becomes the round begun within the last period (the current one). Returns how many were
        dropped (0 when none was that late), also added to ``rounds_skipped``."""
        edge = float(t) - float(self.fusion.period_s) + 1e-6
        if self.next_event_time() >= edge:
            return 0
        n = int(self.fusion.skip_to(edge))
        self.rounds_skipped += n
        return n

    def resume_belief(self, version: int, t_updated: float, mean, var) -> None:
        """A restart: publish the map of a logged epoch (``version``, its time, mean and variance per
        cell) and skip the fusion rounds up to it (done before the restart). Own soundings come back
        through :meth:`add_soundings`; teammates' data with the next rounds."""
        shape = self.geometry.shape
        mean, var = np.asarray(mean, dtype=float), np.asarray(var, dtype=float)
        if mean.shape != shape or var.shape != shape:
            raise ValueError(f"resume_belief: mean {mean.shape} and var {var.shape} must be the map's {shape}")
        self.fusion.mean, self.fusion.var = mean.ravel().copy(), var.ravel().copy()
        self.fusion.skip_to(float(t_updated) + 1e-6)
        self.version, self.t_updated = int(version), float(t_updated)
        self._publish()

    def receive_phase(self, t: float, test: bool = True) -> bool:
        """Run the fusion's receive step; on a new epoch publish the belief and test for a channel
        (``test=False``: the host tests later, e.g. many vehicles at once with :func:`channel_tests_many`)."""
        if not self.fusion.receive_phase(float(t)):
            return False
        self.version += 1
        self.t_updated = float(t)
        self._publish()
        if test:
            channel_tests_many([self])
        return True

    def _publish(self):
        shape = self.geometry.shape
        self._mean = np.array(self.fusion.mean, dtype=float).reshape(shape)
        self._var = np.array(self.fusion.var, dtype=float).reshape(shape)
        self._mean2d = _ro(self._mean)
        self._var2d = _ro(self._var)

    # ----------------------------------------------------------------- channel test
    def channel_test(self, threshold_ft: float | None = None) -> list[tuple[int, int]] | None:
        """Shortest path from a start to a goal cell through cells passing the channel rule, or None."""
        return grid.shortest_path(self._passable(threshold_ft), self.geometry.start_mask, self.geometry.goal_mask)

    def _passable(self, threshold_ft: float | None = None) -> np.ndarray:
        thr = self.geometry.threshold_ft if threshold_ft is None else float(threshold_ft)
        return passable_cells(self._mean, self._var, self.geometry.navigable, thr, self.channel_rule,
                              self.channel_confidence, self._sounded2d if self.channel_sounded else None)

    @property
    def belief(self) -> BeliefView:
        return self.view

    # Read-only views share memory with their arrays; pickle would copy them apart, so rebuild.
    def __getstate__(self):
        s = dict(self.__dict__)
        for k in ("_count2d", "_mean2d", "_var2d", "_sounded2d"):
            s.pop(k, None)
        return s

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._count2d = _ro(self._count.reshape(self.geometry.shape))
        self._mean2d = _ro(self._mean)
        self._var2d = _ro(self._var)
        self._sounded2d = _ro(self.fusion.sounded.reshape(self.geometry.shape))


def add_soundings_many(autonomies: list[OnboardAutonomy], batches: list[tuple]) -> list[int]:
    """:meth:`OnboardAutonomy.add_soundings` of ``batches[j]`` (``(t, x, y, depth_ft, confidence,
    flat_idx)``, ``flat_idx`` may be None) on ``autonomies[j]``, for many vehicles at once: the outlier
    gate runs once over every batch (:func:`~channel_env.onboard.outlier_gate.gate_batches`). A vehicle
    given several batches takes them in list order, as one call each. Returns the counts accepted."""
    kept = [a._intake_filter(*b) for a, b in zip(autonomies, batches)]
    gated = [j for j, (a, k) in enumerate(zip(autonomies, kept)) if a.gate is not None and k[0].size]
    if gated:
        goods = gate_batches([autonomies[j].gate for j in gated], [kept[j][4] for j in gated],
                             [kept[j][3] for j in gated])
        for j, good in zip(gated, goods):
            if not good.all():
                kept[j] = tuple(v[good] for v in kept[j])
    return [a._intake_commit(*k) for a, k in zip(autonomies, kept)]


def channel_tests_many(autonomies: list[OnboardAutonomy]) -> None:
    """Set each vehicle's :attr:`~OnboardAutonomy.channel` from its published belief (the channel test of a
    new map epoch), for many vehicles at once: one batched connectivity check per map
    (:func:`channel_env.grid.connects_many`), the shortest path only where a channel exists."""
    groups: dict[int, list[int]] = {}
    for j, a in enumerate(autonomies):
        if "channel_test" in vars(a) or type(a).channel_test is not OnboardAutonomy.channel_test:
            a.channel = a.channel_test()  # a replaced channel test (a subclass, a test double) is its own
        else:
            groups.setdefault(id(a.geometry), []).append(j)
    for members in groups.values():
        geo = autonomies[members[0]].geometry
        passable = np.stack([autonomies[j]._passable() for j in members])
        found = grid.connects_many(passable, geo.start_mask, geo.goal_mask)
        for j, p, ok in zip(members, passable, found):
            autonomies[j].channel = grid.shortest_path(p, geo.start_mask, geo.goal_mask) if ok else None
