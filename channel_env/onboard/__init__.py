"""Onboard autonomy: what runs on each vehicle, in simulation (and, unchanged, on a vehicle computer).

Imports nothing from the simulator or PettingZoo. Pieces:

* :class:`MapGeometry` - the grid the vehicle plans on (no depths).
* :class:`OnboardAutonomy` - sonar intake, estimator, map fusion, belief, channel test; built from
  an :class:`OnboardConfig` (:meth:`OnboardAutonomy.from_config`).
* :class:`BeliefView` - a read-only view of a vehicle's belief.
* :mod:`~channel_env.onboard.estimators` - ``cell_kalman``, ``fast_gpr``, ``exact_gp``.
* :mod:`~channel_env.onboard.fusion` - ``share_soundings``, ``mdkc``.
* :class:`Radio` and :mod:`~channel_env.onboard.codec` - the radio interface and its one wire codec.
"""

from channel_env.onboard.autonomy import BeliefView, OnboardAutonomy
from channel_env.onboard.codec import CodecError, Message, Reassembler, encode
from channel_env.onboard.config import OnboardConfig, OnboardConfigError
from channel_env.onboard.geometry import MapGeometry
from channel_env.onboard.radio import Radio

__all__ = ["BeliefView", "CodecError", "MapGeometry", "Message", "OnboardAutonomy", "OnboardConfig",
           "OnboardConfigError", "Radio",
           "Reassembler", "encode"]
