"""Lawnmower policy: strips, coverage, channel finding; the decentralization proxy (shared with test_mdp)."""

from __future__ import annotations

import numpy as np
import pytest

import channel_env
from agents import policy_class, run_episode
from agents.lawnmower import LawnmowerPolicy
from agents.team import make_team
from channel_env.coverage import lawnmower_strips
from tests.conftest import no_channel_map


def straight_scenario():
    return channel_env.make_scenario("test-straight")


# ----------------------------------------------------------------- decentralization proxy
class Forbidden(AssertionError):
    pass


# unmeasured_var: the vehicle's own estimator's variance scale (the MDPs' var_scale="auto")
_VIEW_OK = {"name", "geometry", "mean", "var", "version", "t_updated", "sample_count", "sounded", "n_samples", "channel",
            "stats", "pose", "cell", "teammates", "unmeasured_var"}
_RADIO_OK = {"name", "send", "receive", "wake_at", "now", "send_node_report", "node_reports", "heard_version",
             "counts"}


class _Guard:
    """Forwards only the listed public attributes of one vehicle's own object."""

    def __init__(self, obj, allowed, what):
        object.__setattr__(self, "_obj", obj)
        object.__setattr__(self, "_allowed", allowed)
        object.__setattr__(self, "_what", what)

    def __getattr__(self, name):
        if name not in self._allowed:
            raise Forbidden(f"{self._what}.{name} is not part of a vehicle's own interface")
        return getattr(self._obj, name)

    def __setattr__(self, name, value):
        raise Forbidden(f"{self._what} is read-only")


class DecentralizedEnv:
    """Wraps a reset env for :func:`agents.team.make_team`: ground truth and other vehicles' state raise.

    Only ``possible_agents``, ``config``, and each agent's own ``onboard(a)`` / ``radio(a)``, handed out
    once (to the team builder), are available; a second request for any vehicle's view or radio (which
    could only be a policy reaching for another vehicle's state) raises, and so do ``bathymetry``,
    ``mission`` and everything else.
    """

    def __init__(self, env):
        object.__setattr__(self, "_env", env)
        object.__setattr__(self, "_given", set())

    @property
    def unwrapped(self):
        return self

    @property
    def possible_agents(self):
        return list(self._env.unwrapped.possible_agents)

    @property
    def config(self):
        return dict(self._env.unwrapped.config)

    def _hand(self, kind, agent, obj, allowed):
        if (kind, agent) in self._given:
            raise Forbidden(f"{kind}({agent!r}) asked for a second time")
        self._given.add((kind, agent))
        return _Guard(obj, allowed, f"{kind}({agent})")

    def onboard(self, agent):
        return self._hand("onboard", agent, self._env.unwrapped.onboard(agent), _VIEW_OK)

    def radio(self, agent):
        return self._hand("radio", agent, self._env.unwrapped.radio(agent), _RADIO_OK)

    @property
    def bathymetry(self):
        raise Forbidden("bathymetry is ground truth")

    @property
    def mission(self):
        raise Forbidden("mission is the simulator's state")

    def __getattr__(self, name):
        raise Forbidden(f"env.{name} is not available to a vehicle")


def run_decentralized(env, policy, *, seed=0, max_steps=None, **options):
    """Like run_episode, but the team is built through :class:`DecentralizedEnv`; returns the env's
    episode summary."""
    u = env.unwrapped
    assert u.config["illegal_action"] == "raise", "build the env with illegal_action='raise'"
    obs, infos = env.reset(seed=seed)
    team = make_team(DecentralizedEnv(env), policy_class(policy), np.random.SeedSequence([seed, 1]), **options)
    for name, p in team.policies.items():
        assert p.ctx.name == name and p.ctx.view.name == name
    steps = 0
    while env.agents:
        obs, _, _, _, infos = env.step(team.actions(obs, infos, u.mission_time_s))
        steps += 1
        if max_steps is not None and steps >= max_steps:
            break
    return u.episode_summary()


def test_proxy_blocks_ground_truth_and_others():
    env = channel_env.parallel_env(scenario=straight_scenario(), n_vehicles=2, estimator="cell_kalman")
    env.reset(seed=0)
    proxy = DecentralizedEnv(env)
    with pytest.raises(Forbidden):
        getattr(proxy.unwrapped, "bathymetry")  # noqa: B009
    with pytest.raises(Forbidden):
        getattr(proxy.unwrapped, "mission")  # noqa: B009
    v = proxy.onboard("usv_0")
    assert v.mean.shape == v.var.shape
    with pytest.raises(Forbidden):
        getattr(v, "_a")  # noqa: B009
    with pytest.raises(Forbidden):
        proxy.onboard("usv_0")
    with pytest.raises(Forbidden):
        getattr(proxy.radio("usv_1"), "medium")  # noqa: B009


def test_lawnmower_through_proxy():
    env = channel_env.parallel_env(scenario=straight_scenario(), n_vehicles=3, estimator="cell_kalman",
                                   max_time_s=4000.0, illegal_action="raise")
    s = run_decentralized(env, "lawnmower", seed=1)
    assert s.found and s.valid


# ----------------------------------------------------------------- strips
@pytest.mark.parametrize("cols", [1, 3, 5, 8, 10, 25, 26])
@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 16])
def test_strips_partition_columns(cols, n):
    bounds = lawnmower_strips(cols, n)
    if n > cols:
        assert all(hi - lo == 1 for lo, hi in bounds)
        assert {lo for lo, _ in bounds} == set(range(cols))
        return
    assert bounds[0][0] == 0 and bounds[-1][1] == cols
    for (lo, hi), (lo2, _) in zip(bounds, bounds[1:]):
        assert hi == lo2 and hi > lo
    w = bounds[0][1] - bounds[0][0]
    assert all(hi - lo == w for lo, hi in bounds[:-1])  # equal strips, the last takes the rest
    assert bounds[-1][1] - bounds[-1][0] >= 1
    if (n - 1) * int(cols / n + 0.5) < cols:
        assert w == int(cols / n + 0.5)  # W/N rounded half up


def test_strip_of_each_vehicle_in_policy():
    env = channel_env.parallel_env(scenario=straight_scenario(), n_vehicles=3, estimator="cell_kalman")
    env.reset(seed=0)
    team = make_team(env, LawnmowerPolicy, np.random.SeedSequence(0))
    strips = [(p.plan.lo, p.plan.hi) for p in team.policies.values()]
    assert strips == [(0, 3), (3, 6), (6, 10)]
    lanes = team.policies["usv_0"].plan.lanes
    assert [h for _, h in lanes] == [4, 0, 4]  # boustrophedon: down, up, down
    assert [seg[0][1] for segs, _ in lanes for seg in segs] == [0, 1, 2]


# ----------------------------------------------------------------- missions
@pytest.mark.parametrize("n", [1, 3])
def test_lawnmower_finds_straight_channel(n):
    env = channel_env.parallel_env(scenario=straight_scenario(), n_vehicles=n, estimator="cell_kalman",
                                   max_time_s=6000.0)
    r = run_episode(env, "lawnmower", seed=0)
    assert r.found and r.valid and not r.timed_out


@pytest.mark.parametrize("n", [1, 3])
def test_lawnmower_no_channel_covers_everything(n):
    bathy = no_channel_map()
    env = channel_env.parallel_env(scenario=bathy, n_vehicles=n, estimator="cell_kalman", max_time_s=3000.0)
    r = run_episode(env, "lawnmower", seed=0)
    assert r.timed_out and not r.found and r.channel == []
    covered = np.zeros(bathy.shape, dtype=bool)
    for track in env.unwrapped.episode_summary().tracks:
        for rr, cc in track:
            covered[rr, cc] = True
    assert covered[bathy.navigable].all()
    counts = sum(np.asarray(env.unwrapped.onboard(a).sample_count) for a in env.unwrapped.possible_agents)
    assert (counts[bathy.navigable] > 0).all()
    if n == 1:  # one vehicle measures every cell of the map itself
        assert (np.asarray(env.unwrapped.onboard("usv_0").sample_count)[bathy.navigable] > 0).all()


def test_lawnmower_tilted_and_noisy():
    """Actuation noise makes the pose deviate: the plan is redone from there, never an illegal move, and
    each vehicle still covers its own strip. Breaks if deviations are not replanned (the vehicle would
    play a stale action list) or the strips are not followed: a random policy covers at most 83 % of
    a strip in this time (seeds 0-7), the lawnmower 88-100 %."""
    base = no_channel_map()
    bathy = channel_env.Bathymetry(base.depth_ft, 20.0, rotation_deg=20.0)
    t_limit = 2.0 * channel_env.lawnmower_time_s(bathy, 2)
    env = channel_env.parallel_env(scenario=bathy, n_vehicles=2, estimator="cell_kalman", max_time_s=t_limit,
                                   actuation_noise=True, illegal_action="raise")
    obs, infos = env.reset(seed=3)
    team = make_team(env, LawnmowerPolicy, np.random.SeedSequence(3))
    while env.agents:
        obs, _, _, _, infos = env.step(team.actions(obs, infos, env.unwrapped.mission_time_s))
    tracks = env.unwrapped.episode_summary().tracks
    for i, (name, p) in enumerate(team.policies.items()):
        assert p.driver.deviations > 5  # the noise did move it off its plan
        strip = set(p.plan.cells)
        assert len(strip & set(tracks[i])) >= 0.9 * len(strip)


def test_lawnmower_sweeps_back_after_last_lane():
    env = channel_env.parallel_env(scenario=no_channel_map(rows=8, cols=4), n_vehicles=1, estimator="cell_kalman",
                                   max_time_s=2500.0)
    r = run_episode(env, "lawnmower", seed=0)
    assert r.timed_out
    track = r.tracks[0]
    # it keeps visiting the first lane (column 0) after having covered the whole strip
    n_cells = 32
    seen, k_done = set(), None
    for k, c in enumerate(track):
        seen.add(c)
        if len(seen) == n_cells:
            k_done = k
            break
    assert k_done is not None
    assert any(c[1] == 0 for c in track[k_done + 1:]) and any(c[1] == 3 for c in track[k_done + 1:])
