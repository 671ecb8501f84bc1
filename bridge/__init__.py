"""bridge: the hardware bridge that lets the project's policies drive Heron USVs running MOOS-IvP.

One Python program per vehicle (``channel-bridge --mission mission.toml --vehicle abe``) runs the
env's onboard autonomy (:mod:`channel_env.onboard`) and any :class:`agents.base.VehiclePolicy`
unchanged, as a MOOS client of the vehicle's MOOSDB: navigation and soundings in, waypoint updates
out, inter-vehicle messages over NODE_MESSAGE_LOCAL. Standard library + the project's core only.

Modules (one idea each): :mod:`~bridge.geodesy` (MOOS local grid), :mod:`~bridge.wire` (MOOS wire
codec), :mod:`~bridge.client` (synchronous MOOS client), :mod:`~bridge.pymoos_backend` (pymoos
adapter), :mod:`~bridge.node_messages` (radio over NODE_MESSAGE), :mod:`~bridge.mission_file`
(TOML mission), :mod:`~bridge.policy_loader`, :mod:`~bridge.backseat` (the loop),
:mod:`~bridge.safety` (fence, staleness, log, resume, replay), :mod:`~bridge.heron_sim` (simulated
Heron), :mod:`~bridge.standin_db` (MOOSDB and uFldNodeComms stand-ins), :mod:`~bridge.fleet`
(closed loop on one machine), :mod:`~bridge.cli`. User guide: ``docs/bridge.md``.
"""

__version__ = "0.1.0"
