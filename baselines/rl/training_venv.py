"""The training ``VecEnv`` of a ``channel-train`` config: which simulator steps the missions.

:func:`make_venv` gives the vector core (:class:`~baselines.rl.vector_vec_env.VectorVecEnv`, ``envs``
missions stepped together, shared out over ``env_workers`` worker processes (at most one per mission; 1:
in the training process)) whenever :func:`vector_supported` allows it, else a
:class:`~baselines.rl.vec_env.ParallelVecEnv` over a :class:`~baselines.rl.map_pool.MapPool`; both wrapped
in SB3's ``VecMonitor``. Arguments: the config dict of :func:`baselines.rl.training.train`.
"""

from __future__ import annotations

import functools


def vector_supported(cfg: dict) -> str | None:
    """Why the vector core cannot run this :func:`train` config (None: it can): it needs one map entry
    (a scenario name, ``"random"`` or a ``Bathymetry``), no ``min_cell_m`` filter, and an env config in
    :func:`channel_env.vector.check_vector_config`'s set (``cell_kalman``, heading moves)."""
    from channel_env.config import make_config
    from channel_env.vector import check_vector_config

    if len(cfg["maps"]) != 1:
        return f"{len(cfg['maps'])} training maps (the vector core plays one map entry)"
    if cfg["min_cell_m"] is not None:
        return "a min_cell_m filter on the random maps"
    try:
        check_vector_config(make_config({**cfg["env_options"], "n_vehicles": cfg["vehicles"]}))
    except ValueError as e:
        return str(e)
    return None


def make_venv(cfg: dict):
    """The training ``VecEnv`` (wrapped in ``VecMonitor``) of a :func:`train` config: the vector core's
    :class:`~baselines.rl.vector_vec_env.VectorVecEnv` (``envs`` missions stepped together, over
    ``min(env_workers, envs)`` worker processes; 1: in this process) whenever :func:`vector_supported` allows it, else a ``ParallelVecEnv`` (``envs`` copies, one
    worker process each when more than one)."""
    from stable_baselines3.common.vec_env import VecMonitor

    from baselines.rl.map_pool import MapPool
    from baselines.rl.vec_env import ParallelVecEnv

    if vector_supported(cfg) is None:
        from baselines.rl.vector_vec_env import VectorVecEnv

        entry = cfg["maps"][0]
        entry = entry.strip() if isinstance(entry, str) else entry
        workers = min(int(cfg.get("env_workers", 1)), cfg["envs"])
        return VecMonitor(VectorVecEnv(cfg["envs"], workers=workers, scenario=entry, n_vehicles=cfg["vehicles"],
                                       **cfg["env_options"]))
    fn = functools.partial(MapPool, cfg["maps"], min_cell_m=cfg["min_cell_m"], n_vehicles=cfg["vehicles"],
                           **cfg["env_options"])
    venv = ParallelVecEnv([fn] * cfg["envs"], processes=cfg["envs"] > 1)
    return VecMonitor(venv)
