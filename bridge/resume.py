"""Resuming a killed bridge from its mission log (:func:`restore`), the same command run again.

What comes back, from :func:`bridge.safety.read_log`: the vehicle's own soundings (through the onboard
intake, so its estimator is rebuilt), the target and the pose of its last decision (cell and heading),
the last map epoch (:meth:`channel_env.onboard.OnboardAutonomy.resume_belief`: the fused map and its
version, the rounds up to it done), the policy's memory (:meth:`agents.base.VehiclePolicy.load_state_dict`
of the last state logged, with a decision or after a step in which the policy sent a message: PBACS's
mode, path, proposals and teammates' bids; pursuit's claims; UCB's round; the generator), and the
counters. What does not: teammates' data not yet in the last epoch (MDKC's next round brings their maps;
``share_soundings`` sends a sounding once, so teammates' soundings from before the restart are lost to
the estimator), radio chunks of messages half received, and mail that arrived while the bridge was
down. A state that does not fit the policy (the mission file now names another policy) is refused
with a warning, and the policy starts afresh.
"""

from __future__ import annotations

import logging

from agents.policy_state import PolicyStateError
from bridge import safety

log = logging.getLogger("bridge.backseat")


def restore(b, prior: dict, t: float) -> None:
    """Put the :class:`~bridge.backseat.Backseat` ``b`` (started, not yet stepped) back in the state its
    log ``prior`` ends in, at mission time ``t``, and log a ``resume`` record."""
    s = prior["soundings"]
    n = b.onboard.add_soundings(s["t"], s["x"], s["y"], s["d"], s["c"]) if s["t"].size else 0
    b.target = tuple(prior["last_target"]) if prior["last_target"] else b.start_pose()
    b.started = prior["last_target"] is not None
    if (d := prior["last_decide"]) is not None:      # the pose of the last decision, as _decide set it
        r, c = d["cell"]
        b.onboard.update_nav(t, *b.centre(r, c), int(d["heading"]), report=False)
        b._leg_from = b.centre(r, c)
    if (e := prior["last_epoch"]) is not None:       # the last map epoch, its rounds done
        g = b.geometry.shape
        b.onboard.resume_belief(e["version"], e["t"], safety.unb64(e["mean"], g), safety.unb64(e["var"], g))
    restored = False
    if prior["policy"] is not None:                  # the policy's memory (PBACS's path, bids, ...)
        try:
            b.policy.load_state_dict(prior["policy"])
            restored = True
        except PolicyStateError as err:
            log.warning("%s: the policy starts afresh: its logged state does not fit (%s)", b.name, err)
    k = prior["counts"]
    b.decisions = k["decisions"]
    b.intake.counts.update(ignored=k["ignored"], out_of_range=k["out_of_range"])
    b.log.write("resume", t, soundings=int(s["t"].size), accepted=int(n), target=list(b.target),
                t_last=prior["t_last"], version=int(b.onboard.view.version), policy_state=restored)
    log.info("%s: resumed from %s (%d soundings, target %s, map version %d, policy state %s)", b.name, b.log_path,
             s["t"].size, b.target, b.onboard.view.version, "restored" if restored else "fresh")
