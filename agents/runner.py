"""``run_episode``: one mission of a scripted team, with the paper's metrics.

``run_episode(env, policy, seed=0, **policy_options) -> EpisodeResult``. ``policy`` is a name from
``agents.POLICIES`` or a VehiclePolicy class. The env's ``illegal_action`` is set to ``"raise"`` for
the episode through ``env.unwrapped.configure`` and restored after it (a scripted policy that picks
a masked move is a bug). The evaluation reads the ground truth (validity, time on the channel) after
the mission, through the env's read surface ``env.unwrapped.episode_summary()``; the policies never do.
An env built with ``observation="mask"`` (no observation vector: faster, the same missions) runs only
policies that declare ``reads_observation = False`` (the scripted ones); a learned policy on it is an error.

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
    if u.config["observation"] == "mask" and cls.reads_observation:
        raise ValueError(f"policy {cls.name!r} reads obs['observation'], and this env was built with "
                         "observation='mask' (no observation vector); build it with observation='v1' or 'v0'")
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
    e = u.episode_summary()
    return EpisodeResult(
        policy=cls.name, n_vehicles=e.n_vehicles, seed=int(seed), found=e.found, valid=e.valid,
        mission_time_s=e.mission_time_s, timed_out=e.timed_out, time_on_channel_frac=e.time_on_channel_frac,
        distance_m=e.distance_m, distance_per_vehicle_m=list(e.distance_per_vehicle_m),
        messages=e.messages, bytes=e.bytes, channel=list(e.channel),
        decisions=int(decisions), steps=int(steps), wall_s=wall, tracks=[list(t) for t in e.tracks])
