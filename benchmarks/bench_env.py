"""Environment throughput beside MPE: decisions/s of ours and env-steps/s of mpe2's ``simple_spread_v4``.

Usage::

    python benchmarks/bench_env.py [--scenario paper-1] [--estimators cell_kalman exact_gp]
        [--vehicles 4] [--seconds 3] [--rounds 5] [--no-mpe] [--profile]

One process, one core (BLAS threads pinned to 1 before numpy loads). Both envs take random legal
actions from a seeded ``np.random.Generator`` and run episodes to their end, then reset. The two are
**interleaved** in the same process (``--rounds`` rounds of ``--seconds`` each, ours then MPE's), so a
machine that slows down slows both, and the ratio is what to compare across machines:
``ours decisions/s / MPE env-steps/s``. A "decision" is one vehicle choosing its next move (one of
our steps may hold several, or none when a policy's wake-up ends it); MPE's ``simple_spread_v4``
(3 agents, 25 cycles) has every agent act on every step. ``pip install mpe2`` (the ``bench`` extra)
for the comparison; without it (or with ``--no-mpe``) only our figures print.

``--profile`` runs one episode per estimator under cProfile and prints where a step's time goes, by
part: event loop (``channel_env/sim/mission.py``, kinematics, frame), sonar intake (the simulated
sonar and the onboard intake and estimator), radio (the simulated medium, the onboard radio, codec,
payloads), node reports (the pose broadcasts and the teammates' cells they give), consensus (``channel_env/onboard/fusion``), observation
build (``channel_env/observation.py``) and the PettingZoo layer (``channel_env/channel_search.py``).
"""

from __future__ import annotations

import argparse
import os
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

import channel_env  # noqa: E402

PARTS = (("event loop", ("/channel_env/sim/mission.py", "/channel_env/kinematics.py", "/channel_env/frame.py",
                         "/channel_env/grid.py", "/channel_env/routes.py")),
         ("sonar intake", ("/channel_env/sim/sonar.py", "/channel_env/onboard/estimators/", "add_soundings")),
         ("node reports", ("send_node_report", "node_report", "node_reports", "teammate_cells", "update_nav")),
         ("radio", ("/channel_env/sim/radio.py", "/channel_env/onboard/radio.py", "/channel_env/onboard/codec.py",
                    "/channel_env/onboard/payloads.py")),
         ("consensus", ("/channel_env/onboard/fusion/",)),
         ("observation build", ("/channel_env/observation.py",)),
         ("onboard (other)", ("/channel_env/onboard/",)),
         ("PettingZoo layer", ("/channel_env/channel_search.py",)))


class _Ours:
    def __init__(self, scenario, n_vehicles, estimator, seed):
        self.env = channel_env.parallel_env(scenario=scenario, n_vehicles=n_vehicles, estimator=estimator)
        self.rng = np.random.default_rng(seed)
        self.obs = self.infos = None
        self.steps = self.decisions = self.episodes = 0
        self.wall = 0.0

    def run(self, seconds, episodes=None):
        """Step for ``seconds`` of wall time, or (``episodes=n``) until n episodes have ended."""
        env, rng = self.env, self.rng
        t0 = time.perf_counter()
        t_end = t0 + seconds
        ended = 0
        while (time.perf_counter() < t_end) if episodes is None else (ended < episodes):
            if not env.agents:
                if self.obs is not None:
                    ended += 1
                    if episodes is not None and ended >= episodes:
                        break
                self.obs, self.infos = env.reset(seed=int(rng.integers(1 << 30)))
                self.episodes += 1
            obs, infos = self.obs, self.infos
            actions = {}
            for a in env.agents:
                legal = np.flatnonzero(obs[a]["action_mask"])
                actions[a] = int(legal[rng.integers(len(legal))])
                self.decisions += bool(infos[a]["needs_action"])
            self.obs, _, _, _, self.infos = env.step(actions)
            self.steps += 1
        self.wall += time.perf_counter() - t0


class _MPE:
    def __init__(self, seed):
        try:
            from mpe2 import simple_spread_v4
        except ImportError as e:
            raise SystemExit("the MPE comparison needs mpe2: pip install mpe2 (or pip install -e '.[bench]'); "
                             "--no-mpe skips it") from e
        self.env = simple_spread_v4.parallel_env(N=3, max_cycles=25)
        self.rng = np.random.default_rng(seed)
        self.env.reset(seed=seed)
        self.steps = 0
        self.wall = 0.0

    def run(self, seconds):
        env, rng = self.env, self.rng
        t0 = time.perf_counter()
        t_end = t0 + seconds
        while time.perf_counter() < t_end:
            if not env.agents:
                env.reset(seed=int(rng.integers(1 << 30)))
            env.step({a: int(rng.integers(5)) for a in env.agents})
            self.steps += 1
        self.wall += time.perf_counter() - t0


def part_of(filename: str, funcname: str) -> str | None:
    f = str(filename).replace("\\", "/")
    for part, frags in PARTS:
        if any(fr in f or fr == funcname for fr in frags):
            return part
    return None


def profile_episode(scenario, n_vehicles, estimator, seed=0):
    """One episode under cProfile; the own time of each function charged to its part (library code to
    the nearest project caller). Returns ({part: seconds}, steps, wall seconds)."""
    import cProfile
    import pstats

    ours = _Ours(scenario, n_vehicles, estimator, seed)
    ours.obs, ours.infos = ours.env.reset(seed=seed)
    pr = cProfile.Profile()
    t0 = time.perf_counter()
    pr.enable()
    ours.run(0.0, episodes=1)
    pr.disable()
    wall = time.perf_counter() - t0
    stats = pstats.Stats(pr).stats
    own: dict = {}
    for (fn, _ln, name), (_cc, _nc, tt, _ct, callers) in stats.items():
        p = part_of(fn, name)
        if p is None:           # library code: charge it to the callers' parts by their share of calls
            tot = sum(c[3] for c in callers.values()) or 1.0
            for (cfn, _cl, cname), c in callers.items():
                cp = part_of(cfn, cname) or "other"
                own[cp] = own.get(cp, 0.0) + tt * c[3] / tot
            if not callers:
                own["other"] = own.get("other", 0.0) + tt
        else:
            own[p] = own.get(p, 0.0) + tt
    return own, ours.steps, wall


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper-1")
    p.add_argument("--estimators", nargs="+", default=["cell_kalman", "exact_gp"])
    p.add_argument("--vehicles", type=int, default=4)
    p.add_argument("--seconds", type=float, default=3.0, help="seconds per env per round")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--no-mpe", action="store_true")
    p.add_argument("--profile", action="store_true")
    a = p.parse_args(argv)
    print(f"scenario={a.scenario} vehicles={a.vehicles} (random legal actions, one core, {a.rounds} interleaved "
          f"rounds of {a.seconds:g} s per env)")
    ours = {e: _Ours(a.scenario, a.vehicles, e, seed=0) for e in a.estimators}
    mpe = None if a.no_mpe else _MPE(seed=0)
    for _ in range(a.rounds):
        for o in ours.values():
            o.run(a.seconds)
            if mpe is not None:
                mpe.run(a.seconds / len(ours))
    mpe_sps = mpe.steps / mpe.wall if mpe is not None else float("nan")
    if mpe is not None:
        print(f"mpe2 simple_spread_v4 (3 agents): {mpe_sps:.0f} env-steps/s")
    print(f"{'estimator':>12} {'env-steps/s':>12} {'decisions/s':>12} {'episodes':>9} {'vs MPE':>8}")
    for e, o in ours.items():
        dps = o.decisions / o.wall
        print(f"{e:>12} {o.steps / o.wall:>12.0f} {dps:>12.0f} {o.episodes:>9} {dps / mpe_sps:>7.2f}x")
    if a.profile:
        for e in a.estimators:
            own, steps, wall = profile_episode(a.scenario, a.vehicles, e)
            total = sum(own.values())
            print(f"\nprofile, {e}: one episode, {steps} steps, {wall:.2f} s under cProfile "
                  f"({1e3 * wall / max(steps, 1):.2f} ms/step)")
            for part, s in sorted(own.items(), key=lambda kv: -kv[1]):
                print(f"  {part:<18} {100 * s / total:5.1f} %  {1e3 * s / max(steps, 1):6.3f} ms/step")


if __name__ == "__main__":
    main()
