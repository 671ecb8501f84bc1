"""The scripted-policy interface: one decision-maker per vehicle, acting from its own state only.

A :class:`VehiclePolicy` is built for one vehicle from a :class:`VehicleContext`: the vehicle's
name and index, the team's names, the map geometry (no depths), the move rules, its own read-only
onboard belief (``view``: mean, variance, version, own pose and cell, teammates' last node reports),
its own radio (send / receive / wake_at / now) and a ``np.random.Generator``. Nothing else: no
ground truth, no other vehicle's belief. Nothing in it is specific to the simulator, so the same
policy could be driven by a hardware bridge.

Each env step the team calls :meth:`VehiclePolicy.tick` on every vehicle (messages, timers), then
:meth:`VehiclePolicy.act` on the vehicles that must decide, which returns an action of the vehicle's
move model (``ctx.moves``: 0 ahead-left, 1 ahead, 2 ahead-right for the default heading-constrained
moves; the heading 0-7 of the next cell for waypoint moves), legal under ``obs["action_mask"]``.

State: :meth:`VehiclePolicy.state_dict` is the policy's memory as plain JSON values (its generator's
state and the attributes named in ``state_attrs``; a policy with objects in its memory extends both
methods), and :meth:`VehiclePolicy.load_state_dict` puts a freshly built policy of the same kind and
options back in that state, so a restarted vehicle computer resumes where it stopped
(:mod:`agents.policy_state`: no pickle, nothing in the data names code to run).
"""

from __future__ import annotations

import abc
import dataclasses
from typing import ClassVar

import numpy as np

from agents import policy_state as ps
from channel_env.kinematics import MoveTable


@dataclasses.dataclass(frozen=True, eq=False)
class VehicleContext:
    """What one vehicle's policy may use."""

    name: str
    index: int
    names: tuple[str, ...]
    geometry: object  # channel_env.onboard.MapGeometry
    moves: MoveTable  # or a WaypointMoveTable: this vehicle's move model (config ``move_model``)
    view: object  # channel_env.onboard.BeliefView (own belief, read-only)
    radio: object  # channel_env.onboard.Radio (own radio)
    rng: np.random.Generator
    speed_mps: float
    max_time_s: float

    @property
    def n_vehicles(self) -> int:
        return len(self.names)

    @property
    def threshold_ft(self) -> float:
        return float(self.geometry.threshold_ft)

    def pose(self) -> tuple[int, int, int]:
        """Own ``(row, col, heading)`` from the vehicle's navigation (the onboard pose)."""
        r, c, h = self.view.pose
        return int(r), int(c), int(h)


class VehiclePolicy(abc.ABC):
    """One vehicle's decision-maker."""

    name: ClassVar[str] = "abstract"
    #: Whether :meth:`act` / :meth:`tick` read ``obs["observation"]``. A policy that reads only
    #: ``obs["action_mask"]`` and its own belief (every scripted one here) sets it False, so the benchmark
    #: runs it on the env's ``observation="mask"`` (no vector built; the same missions). A new policy reads it
    #: unless it says otherwise.
    reads_observation: ClassVar[bool] = True
    #: Attributes a restart restores (plain values, tuples, sets, dicts, arrays: :mod:`agents.policy_state`).
    state_attrs: ClassVar[tuple[str, ...]] = ()

    def __init__(self, ctx: VehicleContext, **options):
        if options:
            raise TypeError(f"policy {self.name!r} got unknown option(s): {sorted(options)}")
        self.ctx = ctx

    @property
    def view(self):
        """The vehicle's own read-only belief (``ctx.view``)."""
        return self.ctx.view

    def _pos(self) -> tuple[int, int]:
        """The vehicle's own cell, from its navigation."""
        r, c, _ = self.ctx.pose()
        return r, c

    def state_dict(self) -> dict:
        """The policy's memory as plain JSON values: ``{"policy": name, "rng": ..., "attrs": {...}}``."""
        return {"policy": self.name, "rng": ps.rng_state(self.ctx.rng), "attrs": ps.get_attrs(self, self.state_attrs)}

    def load_state_dict(self, state: dict) -> None:
        """Set this (freshly built) policy to ``state``, from :meth:`state_dict` of a policy of the same
        kind on the same vehicle; a state of another policy or with other attributes raises
        :class:`~agents.policy_state.PolicyStateError`."""
        if not isinstance(state, dict) or state.get("policy") != self.name:
            got = state.get("policy") if isinstance(state, dict) else type(state).__name__
            raise ps.PolicyStateError(f"a {got!r} policy state cannot be loaded into policy {self.name!r}")
        ps.set_attrs(self, self.state_attrs, state.get("attrs", {}), self.name)
        ps.set_rng_state(self.ctx.rng, state["rng"])

    def tick(self, obs: dict, t: float) -> None:
        """Called every env step for every vehicle (read messages, run timers, ``wake_at``)."""
        return None

    @abc.abstractmethod
    def act(self, obs: dict, t: float) -> int:
        """The next move when this vehicle must decide; legal under ``obs["action_mask"]``."""
