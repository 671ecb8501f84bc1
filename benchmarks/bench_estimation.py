"""Benchmark of the onboard estimation (issue 4): fusion, Fast GPR, channel test, estimator accuracy.

Run: ``python benchmarks/bench_estimation.py`` (one core; prints one line per figure).

Version history
* v0: first release.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from utils_tracks import boustrophedon, soundings, thin_half_second  # noqa: E402

import channel_env  # noqa: E402
from channel_env import grid  # noqa: E402
from channel_env.onboard import codec, payloads  # noqa: E402
from channel_env.onboard.estimators import make_estimator  # noqa: E402
from channel_env.onboard.fusion.kernel_precision import dense_fuse, kernel_precision  # noqa: E402
from channel_env.onboard.geometry import MapGeometry  # noqa: E402


def _best(f, n=20):
    best = np.inf
    for _ in range(n):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best * 1e3


def bench_fusion(g):
    rng = np.random.default_rng(0)
    m = g.n_cells
    xy = g.centers_xy
    C = np.exp(-0.005 * ((xy[:, None] - xy[None]) ** 2).sum(-1))
    z = rng.normal(12, 4, (4, m))
    v = np.exp(rng.uniform(np.log(0.004), 0, (4, m)))
    w = np.array([1, 1 / 3, 1 / 3, 1 / 3])
    kp = kernel_precision(g.shape, g.cell_size_m, 0.005)
    ms = _best(lambda: kp.fuse(z, v, w, rtol=1e-8))
    z1, v1 = kp.fuse(z, v, w, rtol=1e-8)
    z2, v2 = dense_fuse(C, z, v, w)
    msg = payloads.pack({"round": 1, "it": 0, "mu": 3, "z": z[0], "var": v[0]},
                        {"round": "i4", "it": "i4", "mu": "i4", "z": "f4", "var": "f4"})
    wire = codec.wire_bytes(codec.encode("usv_0", "mdkc", msg, 0))
    print(f"fusion (1 vehicle, 1 iteration, 3 neighbours, m={m}): {ms:.2f} ms; max |dz| vs dense "
          f"{np.abs(z1 - z2).max():.1e} ft, max rel dvar {np.abs(v1 / v2 - 1).max():.1e}; "
          f"message {len(msg)} B payload, {wire} B on the wire")


def lawnmower(b, g, name, seed=1):
    t, xy = boustrophedon(g)
    d, idx = soundings(b, g, xy, np.random.default_rng(0))
    t, xy, d, idx = thin_half_second(t, xy, d, idx)
    est = make_estimator(name, g, rng=np.random.default_rng(seed))
    i0, out, last_ms = 0, None, 0.0
    for T in np.arange(40.0, t[-1] + 40.0, 40.0):
        j = np.searchsorted(t, T)
        est.add(t[i0:j], xy[i0:j], d[i0:j])
        i0 = j
        t1 = time.perf_counter()
        out = est.estimate(T)
        last_ms = (time.perf_counter() - t1) * 1e3
    mean, var = out
    tr = np.asarray(b.depth_ft).ravel()
    nav = ~np.isnan(tr)
    meas = nav & (np.bincount(idx[idx >= 0], minlength=g.n_cells) > 0)
    rm = np.sqrt(np.mean((mean[meas] - tr[meas]) ** 2))
    ra = np.sqrt(np.mean((mean[nav] - tr[nav]) ** 2))
    cal = np.mean(np.abs(mean[nav] - tr[nav]) <= 2 * np.sqrt(var[nav]))
    print(f"{name:12s} lawnmower pass ({len(t)} soundings): RMSE measured {rm:.2f} ft, all {ra:.2f} ft, "
          f"within 2 sigma {cal:.1%}; last estimate {last_ms:.1f} ms")
    return mean


def main():
    b = channel_env.make_scenario("paper-1")
    g = MapGeometry.from_bathymetry(b)
    bench_fusion(g)
    belief = lawnmower(b, g, "exact_gp")
    passable = g.navigable & (belief.reshape(g.shape) >= g.threshold_ft)
    ms = _best(lambda: grid.shortest_path(passable, g.start_mask, g.goal_mask), 50)
    print(f"channel test on a {g.shape[0]}x{g.shape[1]} belief: {ms:.2f} ms")
    lawnmower(b, g, "cell_kalman")
    lawnmower(b, g, "fast_gpr")
    print("env-level mission goals: see bench_env_mission() (needs channel_env.parallel_env)")


def bench_env_mission(estimator="exact_gp", seed=0):
    """8000 s 4-vehicle mission with random legal actions (enable once the env takes `estimator`)."""
    import tracemalloc
    env = channel_env.parallel_env(scenario="paper-1", n_vehicles=4, estimator=estimator)
    obs, _ = env.reset(seed=seed)
    tracemalloc.start()
    t = time.perf_counter()
    while env.agents:
        acts = {a: env.action_space(a).sample(mask=obs[a]["action_mask"]) for a in env.agents}
        obs, *_ = env.step(acts)
    wall = time.perf_counter() - t
    peak = tracemalloc.get_traced_memory()[1] / 2 ** 20
    tracemalloc.stop()
    print(f"{estimator} + mdkc mission: {wall:.1f} s wall, peak traced {peak:.0f} MiB")


if __name__ == "__main__":
    main()
    if "--env" in sys.argv:
        bench_env_mission("exact_gp")
        bench_env_mission("fast_gpr")
