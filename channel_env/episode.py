"""# Episode summary: the env's declared read surface

``env.unwrapped.episode_summary()`` returns an :class:`EpisodeSummary`, a frozen snapshot of the
mission now (during an episode or after it): what the benchmark, ``agents.run_episode``, the scripts
and the tests read, so none of them reaches into the simulator (``env.unwrapped.mission``).

## Fields
| field | what |
|---|---|
| ``agents`` | the possible agents' names, the order of every per-vehicle tuple |
| ``map_name``, ``threshold_ft`` | the map and the channel depth threshold in force (ft) |
| ``mission_time_s`` | simulated seconds so far |
| ``done``, ``found``, ``valid``, ``timed_out``, ``all_failed`` | mission over; a channel reported; valid in the ground truth; ended at ``max_time_s``; every vehicle failed |
| ``channel``, ``found_by`` | the reported channel's cells ``((row, col), ...)`` (empty while none) and the agent whose test passed (None) |
| ``poses`` | per vehicle ``(row, col, heading)``: the cell it last reached and its heading (the one meaning of *pose* in the code) |
| ``alive`` | per vehicle: not failed |
| ``distance_per_vehicle_m`` | distance run so far, the current move's part included; ``distance_m`` their sum |
| ``messages_per_vehicle``, ``bytes_per_vehicle`` | codec messages sent and their wire bytes; ``messages`` / ``bytes`` the team totals |
| ``radio`` | a copy of the radio medium's team counters (``messages_sent``, ``messages_received``, ``dropped_*``, ...) |
| ``time_on_channel_frac`` | sum over vehicles of the time in cells of the reported channel / (n x mission time); 0 while none |
| ``tracks`` | per vehicle the cells reached, in order ``((row, col), ...)`` |

The ground-truth fields (``valid``, ``time_on_channel_frac``) are for evaluation: policies read their
own belief (``env.unwrapped.onboard(agent)``), never this.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class EpisodeSummary:
    """A frozen snapshot of one mission; see the module docstring."""

    agents: tuple
    map_name: str
    threshold_ft: float
    mission_time_s: float
    done: bool
    found: bool
    valid: bool
    timed_out: bool
    all_failed: bool
    channel: tuple
    found_by: str | None
    poses: tuple
    alive: tuple
    distance_per_vehicle_m: tuple
    messages_per_vehicle: tuple
    bytes_per_vehicle: tuple
    radio: dict = dataclasses.field(hash=False)  # a copy; left out of hash()
    time_on_channel_frac: float
    tracks: tuple = dataclasses.field(repr=False)

    @property
    def n_vehicles(self) -> int:
        return len(self.agents)

    @property
    def distance_m(self) -> float:
        """The team's distance run (m)."""
        return float(sum(self.distance_per_vehicle_m))

    @property
    def messages(self) -> int:
        return int(sum(self.messages_per_vehicle))

    @property
    def bytes(self) -> int:
        return int(sum(self.bytes_per_vehicle))


def summarize(mission) -> EpisodeSummary:
    """The :class:`EpisodeSummary` of a :class:`channel_env.sim.mission.Mission` now."""
    m = mission
    found = m.channel is not None
    channel = tuple((int(r), int(c)) for r, c in (m.channel or []))
    frac = 0.0
    if found and m.t > 0:
        tic = m.time_in_cells_now()
        flat = [r * m.cols + c for r, c in channel]
        frac = float(tic[:, flat].sum() / (m.n * m.t))
    counts = [r.counts for r in m.medium.radios]
    found_by = getattr(m, "found_by", None)
    return EpisodeSummary(
        agents=tuple(m.names), map_name=str(m.bathy.name), threshold_ft=float(m.threshold_ft),
        mission_time_s=float(m.t), done=bool(m.done), found=found, valid=bool(m.valid()),
        timed_out=bool(m.truncated), all_failed=bool(m.all_failed), channel=channel,
        found_by=None if found_by is None or not found else m.names[int(found_by)],
        poses=tuple((int(r), int(c), int(h)) for r, c, h in zip(m.r, m.c, m.h)),
        alive=tuple(bool(a) for a in m.alive),
        distance_per_vehicle_m=tuple(float(d) for d in m.distance_now()),
        messages_per_vehicle=tuple(int(c["messages_sent"]) for c in counts),
        bytes_per_vehicle=tuple(int(c["bytes_sent"]) for c in counts),
        radio={k: int(v) for k, v in m.medium.totals().items()},
        time_on_channel_frac=frac,
        tracks=tuple(tuple((int(r), int(c)) for r, c in np.asarray(t, dtype=np.int64).reshape(-1, 2))
                     for t in m.track))
