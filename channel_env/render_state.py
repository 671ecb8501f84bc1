"""# Render state: what the renderer draws, as one frozen value

:class:`RenderState` is everything :class:`channel_env.rendering.Renderer` reads for a frame. The env
builds it from its mission (:meth:`RenderState.from_mission`); the hardware bridge's log replay
(``bridge.safety.replay``) builds it from the logs, so the renderer knows neither source.

## Fields
| field | what |
|---|---|
| ``bathy`` | the map drawn (a :class:`channel_env.Bathymetry`; its depths are the truth panel) |
| ``threshold_ft`` | the channel depth threshold (ft) |
| ``names`` | the vehicles' names |
| ``vehicle`` | the index of the vehicle whose belief is drawn |
| ``t`` | mission seconds |
| ``positions_xy_m`` | (n, 2) local metres of every vehicle now (NaN where unknown) |
| ``headings`` | (n,) headings 0-7 |
| ``alive`` | (n,) bool |
| ``tracks`` | per vehicle an (k, 2) array of the cells it reached |
| ``links`` | (n, n) bool: pairs in radio range now |
| ``channel``, ``valid`` | the reported channel's cells (None while none) and whether it is valid in the truth |
| ``done``, ``truncated`` | mission over; ended at the time limit |
| ``belief_mean``, ``belief_var`` | the drawn vehicle's belief (ft, ft^2), grid-shaped |
| ``belief_version``, ``belief_updated_s`` | its version and the mission time it was computed |
| ``prior_var_ft2`` | the prior variance: cells above half of it are drawn as "no data" |
| ``episode`` | any object identifying the episode (compared by identity): a new one redraws the belief |

Arrays are not copied: build a state for each frame.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True, eq=False)
class RenderState:
    """One frame's worth of a mission; see the module docstring."""

    bathy: object
    threshold_ft: float
    names: tuple
    vehicle: int
    t: float
    positions_xy_m: np.ndarray
    headings: np.ndarray
    alive: np.ndarray
    tracks: tuple
    links: np.ndarray
    channel: tuple | None
    valid: bool
    done: bool
    truncated: bool
    belief_mean: np.ndarray
    belief_var: np.ndarray
    belief_version: int
    belief_updated_s: float
    prior_var_ft2: float
    episode: object = None

    @property
    def n(self) -> int:
        return len(self.names)

    @classmethod
    def from_mission(cls, m, vehicle: int = 0, names=None) -> RenderState:
        """The state of a :class:`channel_env.sim.mission.Mission` now, drawing ``vehicle``'s belief."""
        view = m.onboard[vehicle].view
        pv = getattr(getattr(m.onboard[vehicle], "estimator", None), "prior_var_ft2", None)
        try:
            links = np.asarray(m.medium.in_range(), dtype=bool)
        except Exception:  # a medium without positions yet
            links = np.zeros((m.n, m.n), dtype=bool)
        ch = m.channel
        return cls(
            bathy=m.bathy, threshold_ft=float(m.threshold_ft), names=tuple(m.names if names is None else names),
            vehicle=int(vehicle), t=float(m.t), positions_xy_m=np.asarray(m.positions(), dtype=float),
            headings=np.asarray(m.h, dtype=np.int64), alive=np.asarray(m.alive, dtype=bool),
            tracks=tuple(np.asarray(t, dtype=float).reshape(-1, 2) for t in m.track), links=links,
            channel=None if ch is None else tuple(map(tuple, ch)), valid=bool(m.valid()) if ch is not None else False,
            done=bool(m.done), truncated=bool(m.truncated), belief_mean=view.mean, belief_var=view.var,
            belief_version=int(view.version), belief_updated_s=float(view.t_updated),
            prior_var_ft2=float(pv) if pv else float(np.nanmax(view.var)), episode=m)
