"""``lawnmower``: boustrophedon strips, one per vehicle, driven with the heading-constrained moves.

The plan and its driver are :mod:`channel_env.coverage` (:class:`~channel_env.coverage.LawnmowerPlan`,
:class:`~channel_env.coverage.LawnmowerDriver`): strips of ``round(W / N)`` columns (more vehicles than
columns share them), lanes alternately down and up the strip, one segment per navigable run of a
column, each joined by a shortest route over ``(cell, heading)`` states, then a mop-up of the cells
the U-turns missed; the pattern is then swept in reverse, forward again, ... until the mission ends.
:func:`channel_env.lawnmower_time_s` is the time of this policy's first pass (actuation noise off).

Per decision: the driver's next action from the vehicle's own onboard pose; it replans from the
actual pose when actuation noise moved the vehicle elsewhere.

Failed teammates: a teammate whose node reports have not been heard for ``cover_silent_s`` (300 s)
is taken for lost, and its strip is orphaned. A vehicle that has finished its own first pass covers
an orphaned strip (one pass) before it goes back to its own pattern; of the vehicles still heard
(and itself), the one whose index is closest to the orphan's takes it (ties: the lower index), so
teammates that hear each other do not cover the same strip twice. With a perfect link (the default)
nothing changes; with a short range (teammates out of earshot) a vehicle covers a neighbour's strip
after its first pass instead of reversing its own, which repeats no cell a working teammate has not
also covered.

Options: ``skip_penalty`` (2.0, cells of route per skipped segment cell), ``first_heading`` (4),
``cover_silent_s`` (300; None = never cover another strip).
"""

from __future__ import annotations

from agents import policy_state as ps
from agents.base import VehiclePolicy
from channel_env.coverage import SKIP_PENALTY, LawnmowerDriver

#: What a LawnmowerDriver remembers (its plan is rebuilt from the options).
_DRIVER_STATE = ("passes", "deviations", "_tasks", "_queue", "_expect", "_visited", "_task", "_since_task")


class LawnmowerPolicy(VehiclePolicy):
    name = "lawnmower"
    reads_observation = False

    def __init__(self, ctx, *, skip_penalty: float = SKIP_PENALTY, first_heading: int = 4,
                 cover_silent_s: float | None = 300.0, **options):
        super().__init__(ctx, **options)
        if cover_silent_s is not None and not cover_silent_s > 0:
            raise ValueError(f"cover_silent_s must be None or > 0 seconds, got {cover_silent_s!r}")
        self._opts = {"skip_penalty": skip_penalty, "first_heading": first_heading}
        self.driver = self.own = LawnmowerDriver(ctx.moves, ctx.n_vehicles, ctx.index, **self._opts)
        self.cover_silent_s = cover_silent_s
        self.covered: list[int] = []   # orphaned strips taken over (teammate indices)
        self._cover = None             # (index, driver) of the strip being covered

    state_attrs = ("covered",)

    def state_dict(self) -> dict:
        d = super().state_dict()
        d["own"] = ps.get_attrs(self.own, _DRIVER_STATE)
        d["cover"] = None if self._cover is None else [self._cover[0], ps.get_attrs(self._cover[1], _DRIVER_STATE)]
        return d

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        ps.set_attrs(self.own, _DRIVER_STATE, state["own"], "lawnmower driver")
        self._cover = None
        if state["cover"] is not None:
            j, s = state["cover"]
            drv = LawnmowerDriver(self.ctx.moves, self.ctx.n_vehicles, int(j), **self._opts)
            ps.set_attrs(drv, _DRIVER_STATE, s, "lawnmower cover driver")
            self._cover = (int(j), drv)
        self.driver = self.own

    @property
    def plan(self):
        return self.driver.plan

    @property
    def passes(self) -> int:
        return self.driver.passes

    def _silent(self, t: float) -> list[int]:
        heard = self.ctx.view.teammates
        out = []
        for j, name in enumerate(self.ctx.names):
            if j == self.ctx.index:
                continue
            last = heard.get(name, (0.0,))[0]
            if t - float(last) >= self.cover_silent_s:
                out.append(j)
        return out

    def _orphan_to_cover(self, t: float) -> int | None:
        silent = self._silent(t)
        alive = [k for k in range(self.ctx.n_vehicles) if k not in silent]
        for j in silent:
            if j in self.covered:
                continue
            taker = min(alive, key=lambda k: (abs(k - j), k))
            if taker == self.ctx.index:
                return j
        return None

    def act(self, obs, t):
        pose = self.ctx.pose()
        if self._cover is not None:
            j, drv = self._cover
            if drv.passes < 2:
                a = drv.act(pose, mask=obs["action_mask"])
                if drv.passes < 2:
                    return a
            self._cover = None  # its first pass is done: back to the own pattern
        if self.cover_silent_s is not None and self.ctx.n_vehicles > 1 and self.own.passes >= 2:
            j = self._orphan_to_cover(t)
            if j is not None:
                self.covered.append(j)
                drv = LawnmowerDriver(self.ctx.moves, self.ctx.n_vehicles, j, **self._opts)
                self._cover = (j, drv)
                return drv.act(pose, mask=obs["action_mask"])
        return self.own.act(pose, mask=obs["action_mask"])
