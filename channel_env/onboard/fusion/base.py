"""The map-fusion interface: a vehicle's local estimates plus radio traffic -> map epochs.

A fusion belongs to one vehicle and owns the map that vehicle acts on (``mean``, ``var``: flat
arrays over all cells). The simulator (or any other host) calls, at each time ``t`` the fusion asked for
through :meth:`next_event_time`, first :meth:`send_phase` on every vehicle, then
:meth:`receive_phase` on every vehicle; ``receive_phase`` returns True when it published a new map
epoch (the belief version advances and the channel test runs). With zero latency this ordering makes
a message sent at ``t`` available to every receiver at ``t``.

``sounded`` (bool per cell): the cells this vehicle knows to hold at least one accepted sounding, its
own (:meth:`mark_sounded`, called by the autonomy) or a teammate's as its messages tell (each fusion
says how); the channel test's ``channel_sounded`` rule and the policies read it.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import numpy as np


class Fusion(abc.ABC):
    """Abstract per-vehicle map fusion; see the module docstring. A subclass implements the three
    abstract methods below and registers its name (:func:`channel_env.onboard.fusion.register_fusion`)."""

    name: ClassVar[str] = "abstract"

    def __init__(self, owner: str, geometry, radio, estimator, *, n_vehicles: int = 1,
                 rng: np.random.Generator | None = None, **options):
        if options:
            raise TypeError(f"{type(self).__name__} got unknown option(s): {sorted(options)}")
        self.owner = owner
        self.geometry = geometry
        self.radio = radio
        self.estimator = estimator
        self.n_vehicles = int(n_vehicles)
        self.rng = rng if rng is not None else np.random.default_rng()
        mean, var = estimator.prior
        self.mean = mean
        self.var = var
        self.stats = {"epochs": 0, "messages_used": 0}
        self.sounded = np.zeros(geometry.n_cells, dtype=bool)

    @property
    def period_s(self) -> float:
        """The fusion's round period (s): one map epoch per round."""
        raise NotImplementedError(f"{type(self).__name__} does not say its round period")

    def skip_to(self, t: float) -> int:
        """Drop every round that starts before ``t`` without running it (a host that missed them, e.g.
        a restarted vehicle computer: their messages would be stale to the teammates); the next event
        is then the first round start at or after ``t``. Returns how many rounds were dropped (a round
        begun counts)."""
        raise NotImplementedError(f"{type(self).__name__} cannot skip rounds")

    def mark_sounded(self, cells: np.ndarray) -> None:
        """These flat cells hold accepted soundings (own, or a teammate's)."""
        self.sounded[np.asarray(cells, dtype=np.int64)] = True

    def on_own_soundings(self, t: np.ndarray, xy: np.ndarray, depth_ft: np.ndarray,
                         cells: np.ndarray | None = None) -> None:
        """Hook: the vehicle accepted these soundings of its own (already given to the estimator);
        ``cells`` are their flat cell indices."""
        return None

    @abc.abstractmethod
    def next_event_time(self) -> float:
        """The next mission time (s) at which this fusion needs :meth:`send_phase` and
        :meth:`receive_phase` called (a share, a consensus round, a map epoch); ``math.inf`` when none.
        The host never calls the phases before it, and calls them at it (it may call them later on a
        slow host: each phase must catch up on every period that has passed by ``t``)."""

    @abc.abstractmethod
    def send_phase(self, t: float) -> None:
        """At event time ``t``, before any vehicle's :meth:`receive_phase`: send what is due through
        ``self.radio`` (e.g. queued soundings, this round's information pair). Sends nothing, and
        changes nothing, when nothing is due at ``t``."""

    @abc.abstractmethod
    def receive_phase(self, t: float) -> bool:
        """At event time ``t``, after every vehicle's :meth:`send_phase`: take the messages received
        (``self.radio.receive``), fuse them with the estimator's local estimate, and when a map epoch is
        due set ``self.mean`` / ``self.var`` (flat over all cells); mark the teammates' sounded cells
        (:meth:`mark_sounded`) as its messages tell. True when it
        published a new epoch (the host then advances the belief version and runs the channel test),
        else False."""
