"""``run_episode``: one mission of a scripted team, with the paper's metrics.

``run_episode(env, policy, seed=0, **policy_options) -> EpisodeResult``. ``policy`` is a name from
``agents.POLICIES`` or a VehiclePolicy class. The env's ``illegal_action`` is set to ``"raise"`` for
the episode through ``env.unwrapped.configure`` and restored after it (a scripted policy that picks
a masked move is a bug). The evaluation reads the ground truth (validity, time on the channel) after
the mission; the policies never do.

Metrics: ``found``, ``valid`` (truly valid in the ground truth), ``mission_time_s``, ``timed_out``,
``time_on_channel_frac`` (sum over vehicles of the time spent in cells of the final channel / sum of
their mission times; 0 when none was found), ``distance_m`` (team total) and
``distance_per_vehicle_m``, ``messages`` and ``bytes`` (codec messages sent, and their wire bytes),
``channel`` (cells), ``decisions``, ``steps``, ``wall_s``.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from agents import policy_class
from agents.team import make_team


@dataclasses.dataclass
class EpisodeResult:
    policy: str
    n_vehicles: int
    seed: int
    found: bool
    valid: bool
    mission_time_s: float
    timed_out: bool
    time_on_channel_frac: float
    distance_m: float
    distance_per_vehicle_m: list
    messages: int
    bytes: int
    channel: list
    decisions: int
    steps: int
    wall_s: float
    tracks: list = dataclasses.field(default_factory=list, repr=False)


def run_episode(env, policy, *, seed: int = 0, max_steps: int | None = None, **policy_options) -> EpisodeResult:
    cls = policy_class(policy)
    u = env.unwrapped
    old = u.config["illegal_action"]
    u.configure(illegal_action="raise")
    t0 = time.perf_counter()
    try:
        obs, infos = env.reset(seed=seed)
        team = make_team(env, cls, np.random.SeedSequence([int(seed), 0x5EED]), **policy_options)
        steps = decisions = 0
        while env.agents:
            t = u.mission_time_s
            decisions += sum(bool(infos[a]["needs_action"]) for a in env.agents)
            obs, _, terms, truncs, infos = env.step(team.actions(obs, infos, t))
            steps += 1
            if max_steps is not None and steps >= max_steps:
                break
    finally:
        u.configure(illegal_action=old)
    wall = time.perf_counter() - t0
    m = u.mission
    found = m.channel is not None
    n = m.n
    channel = [tuple(map(int, c)) for c in (m.channel or [])]
    frac = 0.0
    if found and m.t > 0:
        tic = m.time_in_cells_now()
        flat = [r * m.cols + c for r, c in channel]
        frac = float(tic[:, flat].sum() / (n * m.t))
    dist = m.distance_now()
    totals = m.medium.totals()
    return EpisodeResult(
        policy=cls.name, n_vehicles=n, seed=int(seed), found=found, valid=bool(m.valid()),
        mission_time_s=float(m.t), timed_out=bool(m.truncated), time_on_channel_frac=frac,
        distance_m=float(dist.sum()), distance_per_vehicle_m=[float(x) for x in dist],
        messages=int(totals["messages_sent"]), bytes=int(totals["bytes_sent"]), channel=channel,
        decisions=int(decisions), steps=int(steps), wall_s=wall, tracks=[list(t) for t in m.track])
