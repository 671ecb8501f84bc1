"""The batched simulator for learning: :class:`VectorChannelEnv` (see :mod:`channel_env.vector.env`)."""

from channel_env.vector.env import AUTORESET_MODES, SUPPORTED, VectorChannelEnv, check_vector_config

__all__ = ["AUTORESET_MODES", "SUPPORTED", "VectorChannelEnv", "check_vector_config"]
