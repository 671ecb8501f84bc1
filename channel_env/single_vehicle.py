"""# Channel search, one vehicle (``channel_env/ChannelSearch-v0``)

A Gymnasium ``Env`` over the PettingZoo environment with ``n_vehicles=1`` (no teammates), for
single-agent libraries and ``gymnasium.utils.env_checker.check_env``:

```python
import channel_env, gymnasium
env = gymnasium.make("channel_env/ChannelSearch-v0", scenario="paper-3", estimator="exact_gp")
obs, info = env.reset(seed=0)
obs, reward, terminated, truncated, info = env.step(env.action_space.sample(mask=obs["action_mask"]))
```

| | |
|---|---|
| Action space | ``Discrete(3)``: 0 ahead-left, 1 ahead, 2 ahead-right (``Discrete(8)``, the neighbour in heading 0-7, with config ``move_model="waypoint"``) |
| Observation space | ``Dict(observation=Box(float32, (N,)), action_mask=Box(int8, (A,)))`` as the parallel env's (``A`` = 3 or 8) |
| Rewards, termination, infos | the parallel env's for ``usv_0`` (:mod:`channel_env.channel_search`) |

## Arguments
``gymnasium.make`` keyword arguments are the env's config keys (:func:`channel_env.default_config`)
plus ``render_mode``; ``n_vehicles`` other than 1 is an error (use the parallel env). No
``TimeLimit`` wrapper is added: the mission's own ``max_time_s`` truncates.

The id is registered when ``channel_env`` is imported, without importing Gymnasium then: the
registration runs when Gymnasium is (or already was) imported (:mod:`channel_env._gym_registration`).
"""

from __future__ import annotations

import gymnasium

from channel_env.channel_search import ChannelSearchEnv

ENV_ID = "channel_env/ChannelSearch-v0"
_AGENT = "usv_0"


class ChannelSearchSingleEnv(gymnasium.Env):
    """One vehicle's channel search; see the module docstring."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 4}

    def __init__(self, render_mode: str | None = None, **config):
        if config.get("n_vehicles", 1) != 1:
            raise ValueError(f"{ENV_ID} has one vehicle; got n_vehicles={config['n_vehicles']!r} "
                             "(use channel_env.parallel_env for a team)")
        config["n_vehicles"] = 1
        self.par = ChannelSearchEnv(render_mode=render_mode, **config)
        self.render_mode = render_mode
        self.observation_space = self.par.observation_space(_AGENT)
        self.action_space = self.par.action_space(_AGENT)

    @property
    def config(self) -> dict:
        return self.par.config

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        obs, infos = self.par.reset(seed=seed, options=options)
        return obs[_AGENT], infos[_AGENT]

    def step(self, action):
        if not self.par.agents:
            raise RuntimeError("step() after the episode ended; call reset()")
        obs, rewards, terms, truncs, infos = self.par.step({_AGENT: action})
        return obs[_AGENT], rewards[_AGENT], terms[_AGENT], truncs[_AGENT], infos[_AGENT]

    def render(self):
        return self.par.render()

    def close(self):
        self.par.close()
