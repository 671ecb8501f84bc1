"""baselines.rl: learned policies for ``channel_search_v1`` (``pip install "channel-env[rl]"``).

| module | what it holds |
|---|---|
| :mod:`~baselines.rl.env_copy` | one env copy as per-vehicle sub-environments (numpy only; runs in workers) |
| :mod:`~baselines.rl.vec_env` | ``ParallelVecEnv``: the SB3 ``VecEnv`` for parameter sharing, with action masks; its worker processes |
| :mod:`~baselines.rl.vector_copy` | a batch of the vector core's missions as per-vehicle sub-environments (numpy only; runs in workers) |
| :mod:`~baselines.rl.vector_vec_env` | ``VectorVecEnv``: the SB3 ``VecEnv`` over the vector core, its missions over ``workers`` processes |
| :mod:`~baselines.rl.map_pool` | ``MapPool``: an env that draws each episode's map from a fixed list |
| :mod:`~baselines.rl.features` | ``ChannelFeatures``: the CNN feature extractor over the observation (SB3) |
| :mod:`~baselines.rl.model_file` | writing the model file: the SB3 zip plus the env config it was trained with |
| :mod:`~baselines.rl.progress` | what ``channel-train`` says: the rounded step budget, the progress display, the summary |
| :mod:`~baselines.rl.rllib_masking` | RLlib: the action-masking PPO RLModule and a ``PPOConfig`` (``channel-env[rllib]``) |
| :mod:`~baselines.rl.training` | the training run behind ``channel-train`` (callbacks, evaluation, curve) |

Nothing here is imported by ``import baselines``; each module imports torch / Stable-Baselines3
itself, and :func:`require` turns a missing extra into an install hint. Running a saved model (the
benchmark's ``ppo:PATH``, the bridge) is inference, in :mod:`agents.learned`: torch only, no SB3.
"""

from __future__ import annotations

RL_HINT = 'the RL extra is not installed: pip install "channel-env[rl]"'


def require(*modules: str) -> None:
    """Import ``modules`` or raise ``ImportError`` with the install hint."""
    import importlib

    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError as e:
            raise ImportError(f"{RL_HINT} ({name}: {e})") from e
