"""A real-size survey: a 100,000-cell synthetic GeoTIFF read back through ``load_bathymetry``, and a
4-vehicle team finding its channel with the default estimator (``exact_gp``, local form, MDKC).

    python examples/real_size_survey.py [--policies pbacs pursuit] [--vehicles 4] [--seed 0]
        [--rows 400] [--cols 252] [--cell-m 5] [--tif PATH] [--max-steps N] [--fusion-options JSON]
        [--observation v0|v1]

The map: ``rows x cols`` cells of ``cell-m`` metres (default 400 x 252 of 5 m: 2.0 x 1.26 km; read back
as 400 x 251 = 100,400 cells, the loader's grid of the raster's extent), flats of 11-16 ft (smoothed seeded noise), one meandering channel 60 m wide (floor 24 ft, banks
from 19 ft to the flats), start edge the first row, goal edge the last; threshold 20 ft. It is written
as a GeoTIFF (UTM zone 19N, depths in feet positive down; needs the ``geo`` extra) and loaded back with
:func:`channel_env.load_bathymetry`. Each policy runs in its own process (its peak RSS is its own).
Printed per policy: found / valid / mission time, wall time, wall per mission-second, peak RSS, and the
fusion's share (wall time of the four vehicles' fusions; cells fused against cells asked for, where MDKC
reuses the round before: :mod:`channel_env.onboard.fusion.round_reuse`). ``--max-steps`` stops each
mission early (a partial run, for comparisons); ``--fusion-options`` passes MDKC options (e.g.
``'{"reuse": false}'``). ``--rss-every`` (60 s of wall time): how often each policy's process samples its
resident memory (``VmRSS``), the mission time, the estimators' local tiles (``LocalGP.nbytes``, the four
vehicles) and the least-cost search's graph cache (:data:`channel_env.grid._GRAPHS`), printed as a memory
profile over the mission. ``--observation`` (default ``v0``): the scripted policies read only the action
mask, and the default ``v1`` layout's per-action features search the whole route graph (803,200
states here) whenever the vehicle's candidate channel changes (81 % of a PBACS run's wall time on
this map in a py-spy profile, 2026-12-22), so the example asks for the layout without them.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402


def synthetic_depth_ft(rows: int, cols: int, cell_m: float, seed: int = 0) -> np.ndarray:
    """Flats 11-16 ft and one meandering channel 60 m wide (floor 24 ft), seeded."""
    from scipy.ndimage import gaussian_filter

    rng = np.random.default_rng(seed)
    noise = gaussian_filter(rng.normal(size=(rows, cols)), 12.0 * 20.0 / cell_m)
    flats = 13.5 + 2.5 * noise / max(1e-9, np.abs(noise).max())
    r = np.arange(rows)[:, None] * cell_m
    c = np.arange(cols)[None, :] * cell_m
    w_m, h_m = cols * cell_m, rows * cell_m
    centre = 0.5 * w_m + 0.25 * w_m * np.sin(2 * np.pi * r / h_m * 1.3 + rng.uniform(0, 2 * np.pi))
    d = np.abs(c - centre)
    half, bank = 30.0, 40.0
    floor = 24.0 - 3.0 * (d / half) ** 2
    edge = np.clip((d - half) / bank, 0.0, 1.0)
    smooth = edge * edge * (3 - 2 * edge)
    banks = 19.0 + (flats - 19.0) * smooth
    return np.where(d <= half, floor, np.minimum(banks, 19.0))


def write_geotiff(path: Path, depth_ft: np.ndarray, cell_m: float) -> None:
    try:
        import rasterio
        from rasterio.transform import from_origin
    except ImportError as e:
        raise ImportError('writing the GeoTIFF needs rasterio: pip install "channel-env[geo]"') from e
    rows, cols = depth_ft.shape
    with rasterio.open(path, "w", driver="GTiff", height=rows, width=cols, count=1, dtype="float32",
                       crs="EPSG:32619", transform=from_origin(327000.0, 4692000.0, cell_m, cell_m),
                       nodata=-9999.0) as ds:
        ds.write(depth_ft.astype("float32"), 1)


def _vm_rss_mib() -> float:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:  # not Linux: the peak instead
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _memory_sampler(env, every_s: float):
    """A daemon thread appending ``(mission s, RSS MiB, tiles MiB, search cache MiB)`` every ``every_s``."""
    from channel_env import grid

    samples, stop = [], threading.Event()

    def sizes():
        u = env.unwrapped
        tiles = 0
        for ob in list(getattr(u.mission, "onboard", []) or []):
            local = getattr(ob.estimator, "_local", None)
            tiles += local.nbytes if local is not None else 0
        cache = sum(grid._graph_bytes(h) for h in list(grid._GRAPHS.values()))
        return float(u.mission_time_s), tiles / 2 ** 20, cache / 2 ** 20

    def loop():
        while not stop.wait(every_s):
            try:
                t, tiles, cache = sizes()
            except (RuntimeError, AttributeError):  # a dict resized under us, or no mission yet: next time
                continue
            samples.append((round(t), round(_vm_rss_mib()), round(tiles, 1), round(cache, 1)))

    th = threading.Thread(target=loop, daemon=True)
    th.start()
    return samples, stop


def run_policy(tif: str, policy: str, vehicles: int, seed: int, cell_m: float, max_steps: int | None = None,
               fusion_options: dict | None = None, observation: str = "v0", rss_every_s: float = 60.0) -> dict:
    import agents
    import channel_env

    t0 = time.perf_counter()
    bathy = channel_env.load_bathymetry(tif, units="ft", positive="down", threshold_ft=20.0, cell_size_m=cell_m)
    load_s = time.perf_counter() - t0
    env = channel_env.parallel_env(scenario=bathy, n_vehicles=vehicles, fusion_options=fusion_options or {},
                                   observation=observation)
    samples, stop = _memory_sampler(env, rss_every_s)
    r = agents.run_episode(env, policy, seed=seed, max_steps=max_steps)
    stop.set()
    st = [env.unwrapped.onboard(a).stats for a in env.possible_agents]
    return {"policy": policy, "vehicles": vehicles, "cells": int(np.prod(bathy.depth_ft.shape)),
            "shape": list(bathy.depth_ft.shape), "estimator": env.unwrapped.config["estimator"],
            "found": bool(r.found), "valid": bool(r.valid), "timed_out": bool(r.timed_out),
            "mission_time_s": float(r.mission_time_s), "wall_s": float(r.wall_s), "load_s": load_s,
            "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "fusion_wall_s": float(sum(s.get("fusion_wall_s", 0.0) for s in st)),
            "fusions": int(sum(s.get("fusions", 0) for s in st)),
            "fusion_cells_recomputed": int(sum(s.get("fusion_cells_recomputed", 0) for s in st)),
            "memory": samples}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policies", nargs="+", default=["pbacs", "pursuit"])
    p.add_argument("--vehicles", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rows", type=int, default=400)
    p.add_argument("--cols", type=int, default=252)
    p.add_argument("--cell-m", type=float, default=5.0)
    p.add_argument("--tif", type=Path, default=None, help="where to write the GeoTIFF (default: a temp dir)")
    p.add_argument("--max-steps", type=int, default=None, help="stop each mission after this many env steps")
    p.add_argument("--fusion-options", type=json.loads, default=None, help="MDKC options, JSON")
    p.add_argument("--observation", choices=["v0", "v1"], default="v0",
                   help="observation layout (the scripted policies read only the action mask)")
    p.add_argument("--rss-every", type=float, default=60.0, help="seconds of wall time between memory samples")
    p.add_argument("--one", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.one:
        print(json.dumps(run_policy(**json.loads(a.one))))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        tif = a.tif or Path(tmp) / "survey.tif"
        write_geotiff(tif, synthetic_depth_ft(a.rows, a.cols, a.cell_m, a.seed), a.cell_m)
        print(f"wrote {a.rows} x {a.cols} cells of {a.cell_m:g} m ({a.rows * a.cols:,} cells) to {tif}", flush=True)
        ok = True
        for pol in a.policies:
            spec = {"tif": str(tif), "policy": pol, "vehicles": a.vehicles, "seed": a.seed, "cell_m": a.cell_m,
                    "max_steps": a.max_steps, "fusion_options": a.fusion_options, "observation": a.observation,
                    "rss_every_s": a.rss_every}
            out = subprocess.run([sys.executable, __file__, "--one", json.dumps(spec)], capture_output=True, text=True)
            if out.returncode:
                print(f"{pol}: failed\n{out.stderr[-3000:]}")
                ok = False
                continue
            r = json.loads(out.stdout.strip().splitlines()[-1])
            print(f"{pol} x{r['vehicles']} on {r['shape'][0]}x{r['shape'][1]} ({r['cells']:,} cells, {r['estimator']}): "
                  f"found={r['found']} valid={r['valid']} timed_out={r['timed_out']} mission {r['mission_time_s']:.0f} s; "
                  f"wall {r['wall_s']:.1f} s ({1e3 * r['wall_s'] / max(r['mission_time_s'], 1e-9):.1f} ms per "
                  f"mission-second; GeoTIFF load {r['load_s']:.2f} s); peak RSS {r['peak_rss_mib']:.0f} MiB; fusion "
                  f"{r['fusion_wall_s']:.1f} s wall in {r['fusions']} fusions, cells fused "
                  f"{r['fusion_cells_recomputed'] / max(1, r['fusions'] * r['cells']):.1%} of those asked for "
                  f"(fusion_options {a.fusion_options or {}}, observation {a.observation})", flush=True)
            if r["memory"]:
                print(f"{pol} memory over the mission (mission s, RSS MiB, local GP tiles MiB, search cache MiB): "
                      + " ".join(f"({t}, {m}, {g}, {c})" for t, m, g, c in r["memory"]), flush=True)
            ok &= (r["found"] and r["valid"]) or a.max_steps is not None
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
