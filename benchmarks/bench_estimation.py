"""Benchmark of the onboard estimation: fusion, Fast GPR, channel test, estimator accuracy.

Run: ``python benchmarks/bench_estimation.py`` (one core: BLAS threads are pinned to 1 before numpy
loads; prints one line per figure, each a median of several runs): fusion, ExactGP per estimate over a
lawnmower pass, a late-mission Fast GPR estimate (one vehicle after an 8000 s repeated lawnmower, N ~ 14k),
channel test, accuracy (RMSE measured / all cells, 2-sigma calibration) per estimator, and both env
missions (4 vehicles, ``paper-1``, random legal actions, 8000 s, MDKC): ``exact_gp`` (the default: its
dense form on this map), ``exact_gp`` local and ``cell_kalman`` interleaved in one process, twice, with the ratio of
wall time per mission-second (goal <= 2x), then ``fast_gpr``; with the process's peak RSS
(``resource.getrusage(...).ru_maxrss``). ``--quick`` skips the env missions, ``--missions`` runs only them,
``--missions --no-local`` only ``exact_gp`` and ``cell_kalman``, alternately (no local form, no Fast GPR);
``--fusion`` only the fusion lines; ``--against REV`` adds this tree's fusion against that of git revision
``REV`` (its ``kernel_precision.py``), interleaved in one process, first in the fresh process, then after
the dense reference has freed its large arrays (malloc's reuse of freed memory differs; e.g.
``--fusion --against main``).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import resource  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from utils_tracks import boustrophedon, soundings, thin_half_second  # noqa: E402

import channel_env  # noqa: E402
from channel_env import grid  # noqa: E402
from channel_env.bathymetry import Bathymetry  # noqa: E402
from channel_env.maps import make_scenario  # noqa: E402
from channel_env.onboard import codec, payloads  # noqa: E402
from channel_env.onboard.estimators import make_estimator  # noqa: E402
from channel_env.onboard.fusion.kernel_precision import dense_fuse, kernel_precision  # noqa: E402
from channel_env.onboard.geometry import MapGeometry  # noqa: E402


def _best(f, n=20):
    """Median wall time of ``n`` calls, ms (the machine is shared: medians, not minima)."""
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)) * 1e3


def _rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench_fusion(g):
    rng = np.random.default_rng(0)
    m = g.n_cells
    xy = g.centers_xy
    z = rng.normal(12, 4, (4, m))
    v = np.exp(rng.uniform(np.log(0.004), 0, (4, m)))
    w = np.array([1, 1 / 3, 1 / 3, 1 / 3])
    kp = kernel_precision(g.shape, g.cell_size_m, 0.005)
    rev = sys.argv[sys.argv.index("--against") + 1] if "--against" in sys.argv else None
    if rev:                                     # first in a fresh process: no large array freed yet
        kps = _against(kp, rev)
        if kps:
            _interleaved(kps, z, v, w, "in a fresh process")
    C = np.exp(-0.005 * ((xy[:, None] - xy[None]) ** 2).sum(-1))
    ms = _best(lambda: kp.fuse(z, v, w, rtol=1e-8))
    z1, v1 = kp.fuse(z, v, w, rtol=1e-8)
    z2, v2 = dense_fuse(C, z, v, w)
    msg = payloads.pack({"round": 1, "it": 0, "mu": 3, "z": z[0], "var": v[0]},
                        {"round": "i4", "it": "i4", "mu": "i4", "z": "f4", "var": "f4"})
    wire = codec.wire_bytes(codec.encode("usv_0", "mdkc", msg, 0))
    print(f"fusion (1 vehicle, 1 iteration, 3 neighbours, m={m}): {ms:.2f} ms [goal <= 1 ms]; max |dz| vs "
          f"dense {np.abs(z1 - z2).max():.1e} ft (rel {np.abs(z1 / z2 - 1).max():.1e}), max rel dvar "
          f"{np.abs(v1 / v2 - 1).max():.1e} [goal <= 1e-4]; "
          f"message {len(msg)} B payload, {wire} B on the wire")
    if rev and kps:
        _interleaved(kps, z, v, w, "after the dense reference (large arrays freed)")
        for k, kk in kps.items():
            zf, vf = kk.fuse(z, v, w, rtol=1e-8)
            print(f"  {k} vs dense: |dz| {np.abs(zf - z2).max():.1e} ft, rel dvar {np.abs(vf / v2 - 1).max():.1e}")


def _against(kp, rev):
    """``{"this tree": kp, rev: the same structure from git revision rev's kernel_precision.py}``."""
    import importlib.util
    import subprocess
    import tempfile

    path = "channel_env/onboard/fusion/kernel_precision.py"
    root = Path(__file__).resolve().parents[1]
    try:
        src = subprocess.run(["git", "show", f"{rev}:{path}"], cwd=root, capture_output=True, text=True,
                             check=True).stdout
    except (OSError, subprocess.CalledProcessError) as e:
        print(f"fusion against {rev}: not run (git show {rev}:{path} failed: {e})")
        return None
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as f:
        f.write(src)
    spec = importlib.util.spec_from_file_location("kernel_precision_then", f.name)
    then = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(then)
    os.unlink(f.name)
    return {"this tree": kp, rev: then.KernelPrecision(kp.shape, 20.0, 0.005)}


def _interleaved(kps, z, v, w, when, rounds=9):
    """This tree's fusion against another revision's, interleaved: median ms per fusion of each round and
    the ratio (``--fusion --against REV``)."""
    ms = {k: [] for k in kps}
    for _ in range(rounds):
        for k, kk in kps.items():
            ms[k].append(_best(lambda kk=kk: kk.fuse(z, v, w, rtol=1e-8), 15))
    this, rev = list(kps)
    ratios = np.array(ms[rev]) / np.array(ms[this])
    print(f"fusion {when}: this tree {np.median(ms[this]):.2f} ms, {rev} {np.median(ms[rev]):.2f} ms (median of "
          f"{rounds} interleaved rounds); {rev} / this tree {np.median(ratios):.2f}x (rounds {ratios.min():.2f}-"
          f"{ratios.max():.2f})")


def lawnmower(b, g, name, seed=1, label=None, **options):
    t, xy = boustrophedon(g)
    d, idx = soundings(b, g, xy, np.random.default_rng(0))
    t, xy, d, idx = thin_half_second(t, xy, d, idx)
    est = make_estimator(name, g, rng=np.random.default_rng(seed), **options)
    i0, out, ms = 0, None, []
    for T in np.arange(40.0, t[-1] + 40.0, 40.0):
        j = np.searchsorted(t, T)
        est.add(t[i0:j], xy[i0:j], d[i0:j])
        i0 = j
        t1 = time.perf_counter()
        out = est.estimate(T)
        ms.append((time.perf_counter() - t1) * 1e3)
    mean, var = out
    tr = np.asarray(b.depth_ft).ravel()
    nav = ~np.isnan(tr)
    meas = nav & (np.bincount(idx[idx >= 0], minlength=g.n_cells) > 0)
    rm = np.sqrt(np.mean((mean[meas] - tr[meas]) ** 2))
    ra = np.sqrt(np.mean((mean[nav] - tr[nav]) ** 2))
    cal = np.mean(np.abs(mean[nav] - tr[nav]) <= 2 * np.sqrt(var[nav]))
    print(f"{label or name:12s} lawnmower pass ({len(t)} soundings): RMSE measured {rm:.2f} ft, all {ra:.2f} ft, "
          f"within 2 sigma {cal:.1%}; estimates every 40 s: mean {np.mean(ms):.2f} ms, median "
          f"{np.median(ms):.2f} ms, last {ms[-1]:.1f} ms")
    return mean


def bench_fast_gpr_late(b, g, t_end=8000.0, every=400.0, label="authors' literal 5 m thinning", **options):
    """One vehicle, the lawnmower pass repeated (alternating direction) to ``t_end``; estimates every
    ``every`` s (for speed of the benchmark), then the timed full estimate (25 subsets) at the end.
    Default options: the authors' literal 5 m thinning (the largest N, the worst case)."""
    options = options or {"thin_radius_m": 5.0}
    import copy
    t, xy = boustrophedon(g)
    d, _ = soundings(b, g, xy, np.random.default_rng(0))
    t, xy, d = thin_half_second(t, xy, d)
    ts, xs, ds, off, k = [], [], [], 0.0, 0
    while off < t_end:
        ts.append(t + off)
        xs.append(xy if k % 2 == 0 else xy[::-1])
        ds.append(d if k % 2 == 0 else d[::-1])
        off, k = off + t[-1] + 0.5, k + 1
    T, XY, D = np.concatenate(ts), np.concatenate(xs), np.concatenate(ds)
    keep = T < t_end
    T, XY, D = T[keep], XY[keep], D[keep]
    est = make_estimator("fast_gpr", g, rng=np.random.default_rng(1), **options)
    i0 = 0
    for tt in np.arange(every, t_end, every):
        j = np.searchsorted(T, tt)
        est.add(T[i0:j], XY[i0:j], D[i0:j])
        i0 = j
        est.estimate(tt)
    est.add(T[i0:], XY[i0:], D[i0:])

    def fresh(solver):
        e = copy.deepcopy(est)
        e.solver = solver
        return e

    ms = _best(lambda: fresh("banded").estimate(t_end), 7)
    dense_ms = _best(lambda: fresh("dense").estimate(t_end), 3)
    e = fresh("banded")
    m1, v1 = e.estimate(t_end)
    m2, v2 = fresh("dense").estimate(t_end)
    print(f"fast_gpr ({label}) full estimate late in a mission (t={t_end:.0f} s, {e.last_info}): {ms:.0f} ms "
          f"banded [goal <= 15 ms], {dense_ms:.0f} ms dense; banded vs dense max |dmean| "
          f"{np.abs(m1 - m2).max():.1e} ft, max |dvar| {np.abs(v1 - v2).max():.1e}")


def main(quick=False):
    b = channel_env.make_scenario("paper-1")
    g = MapGeometry.from_bathymetry(b)
    bench_fusion(g)
    if "--fusion" in sys.argv:
        return
    belief = lawnmower(b, g, "exact_gp")
    passable = g.navigable & (belief.reshape(g.shape) >= g.threshold_ft)
    ms = _best(lambda: grid.shortest_path(passable, g.start_mask, g.goal_mask), 50)
    print(f"channel test on a {g.shape[0]}x{g.shape[1]} belief: {ms:.2f} ms [goal <= 1 ms]")
    lawnmower(b, g, "exact_gp", label="exact_gp calibrated", calibrated=True)
    lawnmower(b, g, "cell_kalman")
    lawnmower(b, g, "fast_gpr", label="fast_gpr (authors' literal: 5 m thinning)", thin_radius_m=5.0)
    lawnmower(b, g, "fast_gpr", label="fast_gpr (default: half-cell thinning)")
    lawnmower(b, g, "fast_gpr", label="fast_gpr combine=rbcm", combine="rbcm")
    bench_fast_gpr_late(b, g)
    bench_fast_gpr_late(b, g, label="default half-cell thinning", thin_radius_m=0.5 * g.cell_size_m)
    print(f"peak RSS so far {_rss_mib():.0f} MiB")


def bench_env_mission(estimator="exact_gp", seed=0, goal_s=4.0, estimator_options=None, label=None):
    """8000 s 4-vehicle mission on ``paper-1`` with random legal actions (seeded), MDKC fusion. The
    channel test must never end the mission early (the full 8000 s always run; the estimation workload
    does not depend on it): ``paper-1``'s relief with one isolated cell of 40 ft in a corner, and the
    threshold at 30 ft (a valid threshold, but a single deep cell joins no start to a goal)."""
    base = make_scenario("paper-1")
    d = np.array(base.depth_ft, float)
    d[0, 0] = 40.0
    bathy = Bathymetry(d, base.cell_size_m, origin_xy_m=base.origin_xy_m, rotation_deg=base.rotation_deg,
                       threshold_ft=30.0, name="paper-1 (no channel at 30 ft)")
    env = channel_env.parallel_env(scenario=bathy, n_vehicles=4, estimator=estimator, threshold_ft=30.0,
                                   estimator_options=estimator_options or {})
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    t = time.perf_counter()
    steps = 0
    while env.agents:
        acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
        obs, *_ = env.step(acts)
        steps += 1
    wall = time.perf_counter() - t
    est = env.unwrapped.onboard(env.possible_agents[0]).stats if hasattr(env.unwrapped, "onboard") else {}
    sim = float(env.unwrapped.mission_time_s)
    fusion = env.unwrapped.config["fusion"] or "default"
    print(f"{label or estimator} + {fusion} fusion mission (seed {seed}, {sim:.0f} s simulated, {steps} steps, "
          f"fusion stats of usv_0 {est}): {wall:.1f} s wall, {1e3 * wall / sim:.3f} ms per mission-second "
          f"[goal <= {goal_s:g} s]; peak RSS {_rss_mib():.0f} MiB [goal <= 1024 MiB]", flush=True)
    return wall / sim


def bench_ratio(repeats=2, local=True):
    """The default estimator's 4-vehicle ``paper-1`` mission against the same mission with
    ``cell_kalman`` (its own default fusion), interleaved in this process: wall time per mission-second
    and the ratio (goal <= 2x); ``exact_gp``'s local form (``form="local"``) beside it."""
    per = {"exact_gp": [], "exact_gp local": [], "cell_kalman": []}
    for _ in range(repeats):
        per["exact_gp"].append(bench_env_mission("exact_gp", goal_s=4.0))
        if local:
            per["exact_gp local"].append(bench_env_mission("exact_gp", goal_s=4.0, estimator_options={"form": "local"},
                                                           label="exact_gp form=local"))
        per["cell_kalman"].append(bench_env_mission("cell_kalman", goal_s=4.0))
    med = {k: float(np.median(v)) * 1e3 if v else float("nan") for k, v in per.items()}
    print(f"per mission-second (median of {repeats}): exact_gp (default: dense on this map) {med['exact_gp']:.3f} ms, "
          f"exact_gp form=local {med['exact_gp local']:.3f} ms, cell_kalman {med['cell_kalman']:.3f} ms; exact_gp / "
          f"cell_kalman {med['exact_gp'] / med['cell_kalman']:.2f}x [goal <= 2x], local / dense "
          f"{med['exact_gp local'] / med['exact_gp']:.2f}x")


if __name__ == "__main__":
    quick = "--quick" in sys.argv or "--fusion" in sys.argv
    if "--missions" not in sys.argv:
        main(quick)
    if not quick:
        bench_ratio(local="--no-local" not in sys.argv)
        if "--no-local" not in sys.argv:
            bench_env_mission("fast_gpr", goal_s=20.0)
