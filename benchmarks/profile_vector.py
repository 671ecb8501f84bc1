"""Where a step of the vector core spends its CPU time: per-section timers, no profiler.

Usage: ``python benchmarks/profile_vector.py [--B 256] [--steps 15] [--scenario paper-1] [--vehicles 3]``.

Builds :class:`channel_env.vector.VectorChannelEnv` (``cell_kalman``, the default v1 observation, random
legal actions from the masks, seed 0), takes one warm-up step, then times ``--steps`` steps. The functions
listed in :data:`SECTIONS` are wrapped with ``time.process_time`` timers (a profiler's per-call cost
would inflate the many small calls); each line prints a section's CPU seconds and its share of the
steps' CPU time. Nested sections (``a.b`` inside ``a``) are counted in their parent too; a recursive
call is not counted twice. The ``intake.*`` lines count the rules of both intakes (the one after the
arrivals of a step, ``intake``, and the one inside ``advance``). Prints agent-decisions per CPU
second of the timed steps (the timers cost about 1 %).
"""

from __future__ import annotations

import argparse
import importlib
import os
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

#: (label, module, attribute path): the functions timed, where the vector core calls them from.
SECTIONS = [
    ("observations", "channel_env.observation", "ObservationBuilder.build_many"),
    ("observations.per-action block", "channel_env.action_features", "ActionFeatures.build_many"),
    ("observations.per-action block.belief refresh", "channel_env.action_features", "ActionFeatures._beliefs"),
    ("observations.per-action block.belief refresh.P(deep)", "channel_env.action_features",
     "belief_probability_many"),
    ("observations.per-action block.belief refresh.candidate paths", "channel_env.action_features", "candidate"),
    ("observations.per-action block.route searches", "channel_env.routes", "RouteGraph.nearest_many"),
    ("advance", "channel_env.vector.env", "advance_many"),
    ("advance.arrivals and node reports", "channel_env.sim.mission", "Mission._arrive"),
    ("advance.share messages received", "channel_env.onboard.fusion.share_soundings", "ShareSoundings.receive_phase"),
    ("advance.share messages sent", "channel_env.onboard.fusion.share_soundings", "ShareSoundings.send_phase"),
    ("advance.channel tests", "channel_env.sim.mission", "channel_tests_many"),
    ("advance.intake inside advance", "channel_env.sim.mission", "add_soundings_many"),
    ("intake", "channel_env.vector.env", "add_soundings_many"),
    ("intake.outlier gate", "channel_env.onboard.autonomy", "gate_batches"),
    ("intake.confidence and interval rules", "channel_env.onboard.autonomy", "OnboardAutonomy._intake_filter"),
    ("intake.counts, estimator, share queue", "channel_env.onboard.autonomy", "OnboardAutonomy._intake_commit"),
    ("starting moves (sonar draws)", "channel_env.channel_search", "ChannelSearchEnv._start_moves"),
    ("rewards and infos", "channel_env.channel_search", "ChannelSearchEnv._step_result"),
]


def _wrap(acc: dict, label: str, module: str, attr: str) -> None:
    owner = importlib.import_module(module)
    *path, name = attr.split(".")
    for p in path:
        owner = getattr(owner, p)
    f = getattr(owner, name)
    depth = [0]

    def timed(*a, **k):
        if depth[0]:
            return f(*a, **k)
        depth[0] += 1
        t0 = time.process_time()
        try:
            return f(*a, **k)
        finally:
            acc[label] = acc.get(label, 0.0) + time.process_time() - t0
            depth[0] -= 1

    setattr(owner, name, timed)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--B", type=int, default=256)
    p.add_argument("--steps", type=int, default=15)
    p.add_argument("--scenario", default="paper-1")
    p.add_argument("--vehicles", type=int, default=3)
    a = p.parse_args(argv)
    import numpy as np

    acc: dict = {}
    for label, module, attr in SECTIONS:
        _wrap(acc, label, module, attr)
    from channel_env.vector import VectorChannelEnv

    venv = VectorChannelEnv(a.B, scenario=a.scenario, n_vehicles=a.vehicles, estimator="cell_kalman", copy=False)
    obs = venv.reset(seed=0)[0]
    rng = np.random.default_rng(0)
    obs, *_, infos = venv.step(venv.sample_actions(obs["action_mask"], rng))
    acc.clear()
    c0, decisions = time.process_time(), 0
    for _ in range(a.steps):
        decisions += int(infos["needs_action"].sum())
        obs, *_, infos = venv.step(venv.sample_actions(obs["action_mask"], rng))
    total = time.process_time() - c0
    print(f"B={a.B}, {a.scenario}, {a.vehicles} vehicles, {a.steps} steps after a warm-up: {total:.2f} CPU s, "
          f"{decisions} decisions, {decisions / total:.0f} per CPU second; load average {os.getloadavg()[0]:.2f}")
    for label, _, _ in SECTIONS:
        if label in acc:
            print(f"  {label:62s} {acc[label]:7.2f} s {100 * acc[label] / total:5.1f} %")


if __name__ == "__main__":
    main()
