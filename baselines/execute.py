"""Running the benchmark's runs: :func:`execute`, :func:`run_one` (their output folder: :mod:`baselines.result_store`).

Runs go to a local process pool (``spawn`` context; ``workers=1`` runs in this process) or, with
``dask_scheduler=ADDRESS``, to a Dask distributed cluster (``pip install "channel-env[dist]"``; the
workers must be able to import ``channel_env``, ``agents`` and ``baselines``). Results stream back as
runs finish, in any order.

Files in the output folder
--------------------------
``results.csv``
    One row per finished run, columns :data:`COLUMNS`, appended as each run finishes and made
    durable at once (``flush`` + ``fsync``), so Ctrl-C or a crash loses only the runs in flight.
``channels.jsonl``
    One JSON line per finished run: its key, ``found``, ``valid``, the found channel's cells and its
    ``[lon, lat]`` vertices (through ``Bathymetry.cell_latlon``). Written before the run's csv row.
``errors.jsonl``
    Runs that raised (key and traceback); they have no row and are retried on the next invocation.

Resuming: the same command with the same ``--out`` loads ``results.csv`` (a torn last line from a
crash is cut off), skips every run whose key ``(scenario, policy, vehicles, run)`` has a row, and runs
the rest. ``channels.jsonl`` is compacted to the keys that have a row. A lock file stops two
invocations from writing one folder at once (``.lock``, removed when the run ends). The rows never
hold a key twice.

Threads: the pool's workers start with ``OMP_NUM_THREADS`` / ``OPENBLAS_NUM_THREADS`` /
``MKL_NUM_THREADS`` = 1 (set before they import numpy) and each run also calls
``threadpoolctl.threadpool_limits(1)`` where threadpoolctl is installed, after loading numpy's and
scipy's BLAS (Dask workers and ``workers=1`` too).

``lower_bound_s`` = ``L / (vehicles * speed_mps)``, ``L`` = the polyline length in metres of the
shortest true channel (``grid.path_length_cells(bathy.true_channel(threshold)) * cell_size_m``): the
team must sound every cell of some true channel and together cover at least ``L``. NaN when the map
has no true channel. ``bound_s`` (a tighter bound: also the shortest route to a goal-edge channel cell,
rounded up to a map epoch) and ``oracle_s`` (a feasible plan of a team that knows the truth):
:mod:`baselines.bounds`. A ``results.csv`` written before those two columns (:data:`LEGACY_COLUMNS`)
is read with them NaN (the report computes them) and, when a run resumes into it, rewritten with them.
"""

from __future__ import annotations

import math
import os
import time
import traceback

from baselines.result_store import (  # noqa: F401  (re-exported: the runner's callers read them here)
    COLUMNS,
    LEGACY_COLUMNS,
    ResultStore,
    key_of,
    parse_row,
)

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
                "NUMEXPR_NUM_THREADS")
DIST_HINT = 'Dask is not installed: pip install "channel-env[dist]"'


def _limit_threads():
    """One BLAS thread in this process. threadpoolctl limits the libraries loaded when it is called, and
    scipy.linalg loads its own OpenBLAS: both are loaded first (a second BLAS left at 2 threads on this 2-core
    machine under load made one MDKC band factor 1 to 300 ms instead of 0.7 ms, measured 2026-12-22)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401

    threadpool_limits(1)


def task_of(spec, env: dict, settings: str = "default", options: dict | None = None) -> dict:
    """A picklable task: the run's fields plus its env options and policy options under ``settings``
    and ``options`` (``{policy: {key: value}}``; :func:`baselines.protocol.policy_settings`)."""
    from baselines.protocol import policy_settings

    env, options = policy_settings(settings, spec.policy, env, options)
    task = {"scenario": spec.scenario, "policy": spec.policy, "vehicles": spec.vehicles, "run": spec.run,
            "seed": spec.seed, "env": env, "options": options}
    if ":" not in spec.policy:  # a registered name: its class travels as "module:Class" (run-time registrations)
        from agents import policy_spec

        task["policy_spec"] = policy_spec(spec.policy)
    return task



def lower_bound_s(bathy, vehicles: int, speed_mps: float, threshold_ft=None) -> float:
    """See the module docstring."""
    from channel_env.grid import path_length_cells

    path = bathy.true_channel(threshold_ft)
    if path is None:
        return math.nan
    return path_length_cells(path) * bathy.cell_size_m / (int(vehicles) * float(speed_mps))


def _policy_of(task: dict) -> tuple:
    """``(policy, options)`` for :func:`agents.run_episode`: a learned ``KIND:PATH`` becomes
    ``LearnedPolicy`` with its spec's options, the task's merged over them (the spec's own keys refused)."""
    policy, options = task["policy"], dict(task.get("options") or {})
    if task.get("policy_spec"):  # a worker process learns a policy registered at run time in the parent
        import agents

        if policy not in agents.POLICIES:
            agents.register(policy, task["policy_spec"])
    if ":" in policy:  # a learned policy KIND:PATH (agents.learned; needs torch)
        from agents.learned import learned_policy

        policy, base = learned_policy(policy)
        fixed = sorted(set(options) & set(base))
        if fixed:
            raise ValueError(f"learned policy {task['policy']!r}: option(s) {fixed} come from its spec "
                             "KIND:PATH and cannot be set")
        options = {**base, **options}
    return policy, options


def is_map_file(name) -> bool:
    """A scenario entry that names a bathymetry file, not a built-in map: it holds a path separator
    or ends in an extension the loaders read (``.npz``, ``.tif``, ``.csv``, ...)."""
    from channel_env.loaders import FORMATS

    s = str(name)
    return "/" in s or os.sep in s or os.path.splitext(s)[1].lower() in FORMATS


def scenario_map(name):
    """What the env takes as ``scenario`` for a benchmark scenario entry: a file's
    :class:`channel_env.Bathymetry` (``channel_env.load_bathymetry``), else the name itself. The file
    is read where the run runs: every worker (a Dask worker too) must reach it at that path."""
    if not is_map_file(name):
        return name
    from channel_env import load_bathymetry

    return load_bathymetry(name)


def run_env(env: dict, policy) -> dict:
    """The env options a run of ``policy`` (a name, ``KIND:PATH`` or a class) gets from its options ``env``:
    with ``observation="mask"`` (no observation vector is built: the same missions, faster) when the policy
    declares ``reads_observation = False`` (every scripted one) and ``env`` does not set ``observation``;
    a learned policy, or one that reads the vector, gets ``env`` unchanged."""
    from agents import policy_class

    env = dict(env)
    learned = isinstance(policy, str) and ":" in policy
    if "observation" not in env and not learned and not policy_class(policy).reads_observation:
        env["observation"] = "mask"
    return env


def check_options(task: dict) -> str | None:
    """Build the task's team once (its env reset, every vehicle's policy with the task's options):
    None, or the error naming the policy. The benchmark calls it before any run starts, so a bad
    ``--option`` (an unknown key, a wrong value) fails once, not in every run."""
    import numpy as np

    import channel_env
    from agents import policy_class
    from agents.team import make_team

    def error(e):
        return f"policy {task['policy']!r} with options {task.get('options') or {}}: {e}"

    try:
        policy, options = _policy_of(task)
    except (TypeError, ValueError) as e:
        return error(e)
    env = channel_env.parallel_env(scenario=scenario_map(task["scenario"]), n_vehicles=int(task["vehicles"]),
                                   **run_env(task["env"], policy))
    try:
        env.reset(seed=int(task["seed"]))
        make_team(env, policy_class(policy), np.random.SeedSequence(int(task["seed"])), **options)
    except (TypeError, ValueError) as e:
        return error(e)
    finally:
        env.close()
    return None


def run_one(task: dict) -> tuple[dict, dict]:
    """Run one mission; returns ``(row, channel_record)``. Deterministic in the task (but ``wall_s``)."""
    _limit_threads()
    import channel_env
    from agents.runner import run_episode
    from baselines.bounds import mission_bounds

    t0 = time.perf_counter()

    policy, options = _policy_of(task)
    env = channel_env.parallel_env(scenario=scenario_map(task["scenario"]), n_vehicles=int(task["vehicles"]),
                                   **run_env(task["env"], policy))
    try:
        res = run_episode(env, policy, seed=int(task["seed"]), **options)
        u = env.unwrapped
        bathy, thr = u.bathymetry, u.episode_summary().threshold_ft
        lb = lower_bound_s(bathy, int(task["vehicles"]), float(u.config["speed_mps"]), thr)
        bounds = mission_bounds(u.mission, poses=u.mission.default_poses())  # run_episode's reset poses
    finally:
        env.close()
    lonlat = []
    if res.channel:
        rows, cols = zip(*res.channel)
        lat, lon = bathy.cell_latlon(list(rows), list(cols))
        lonlat = [[float(a), float(b)] for a, b in zip(lon, lat)]
    row = {"scenario": task["scenario"], "policy": task["policy"], "vehicles": int(task["vehicles"]),
           "run": int(task["run"]), "seed": int(task["seed"]), "found": res.found, "valid": res.valid,
           "mission_time_s": res.mission_time_s, "timed_out": res.timed_out,
           "time_on_channel_frac": res.time_on_channel_frac, "distance_m": res.distance_m,
           "messages": res.messages, "bytes": res.bytes, "lower_bound_s": lb,
           "bound_s": bounds["bound_s"], "oracle_s": bounds["oracle_s"], "wall_s": time.perf_counter() - t0}
    rec = {k: row[k] for k in ("scenario", "policy", "vehicles", "run", "seed", "found", "valid",
                               "mission_time_s")}
    rec["map"] = bathy.name
    rec["channel"] = [list(c) for c in res.channel]
    rec["lonlat"] = lonlat
    return row, rec


# --------------------------------------------------------------------------- backends
def _local(tasks, workers: int):
    """Yield ``(task, (row, rec) | None, traceback | None)`` as runs finish."""
    if workers <= 1:
        for t in tasks:
            try:
                yield t, run_one(t), None
            except Exception:  # noqa: BLE001 - recorded, the run is retried next time
                yield t, None, traceback.format_exc()
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    saved = {k: os.environ.get(k) for k in _THREAD_VARS}
    os.environ.update({k: "1" for k in _THREAD_VARS})  # inherited by the spawned workers
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
    futs = {}
    try:
        futs = {ex.submit(run_one, t): t for t in tasks}
        for fut in as_completed(futs):
            try:
                yield futs[fut], fut.result(), None
            except Exception:  # noqa: BLE001
                yield futs[fut], None, traceback.format_exc()
    finally:
        unfinished = not all(f.done() for f in futs)
        procs = list((getattr(ex, "_processes", None) or {}).values())
        ex.shutdown(wait=False, cancel_futures=True)
        if unfinished:  # interrupted: do not wait for the runs in flight (they are rerun on resume)
            for proc in procs:
                proc.terminate()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _dask(tasks, address):
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise RuntimeError(DIST_HINT) from None
    client = Client(address)
    try:
        futs = client.map(run_one, tasks, pure=False)
        owner = dict(zip(futs, tasks))
        for fut in as_completed(futs):
            try:
                yield owner[fut], fut.result(), None
            except Exception:  # noqa: BLE001
                yield owner[fut], None, traceback.format_exc()
            fut.release()
    finally:
        client.close()


class _Progress:
    def __init__(self, total: int, initial: int, enabled: bool):
        self.total, self.n, self.t0, self.bar = total, initial, time.perf_counter(), None
        self.start = initial
        self.enabled = enabled
        if enabled:
            try:
                from tqdm import tqdm

                self.bar = tqdm(total=total, initial=initial, unit="run", dynamic_ncols=True, smoothing=0.1)
            except ImportError:
                pass

    def update(self, label: str):
        self.n += 1
        if self.bar is not None:
            self.bar.set_postfix_str(label, refresh=False)
            self.bar.update(1)
        elif self.enabled:
            el = time.perf_counter() - self.t0
            rate = (self.n - self.start) / el if el > 0 else 0.0
            left = (self.total - self.n) / rate if rate > 0 else float("nan")
            print(f"[{self.n}/{self.total}] {label}  {rate * 60:.1f} runs/min, ~{left / 60:.1f} min left",
                  flush=True)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def execute(runs, env: dict, out, *, workers: int = 1, dask_scheduler=None, progress: bool = True,
            limit: int | None = None, settings: str = "default", options: dict | None = None,
            reuse=()) -> dict:
    """Run every run of ``runs`` without a row in ``out``; returns counts (done, ran, failed, skipped).

    ``limit`` stops after that many new runs (an interruption for tests). ``reuse``: ``(row, channel
    record)`` pairs of identical runs from another folder (``channel-bench --reuse``), written first.
    """
    store = ResultStore(out)
    done = store.open()
    try:
        wanted = {s.key for s in runs}
        for row, rec in reuse:
            if key_of(row) in wanted and store.append(row, rec):
                done.add(key_of(row))
        todo = [task_of(s, env, settings, options) for s in runs if s.key not in done]
        if limit is not None:
            todo = todo[:int(limit)]
        skipped = len(runs) - len([s for s in runs if s.key not in done])
        bar = _Progress(len(runs), skipped, progress)
        ran = failed = 0
        source = _dask(todo, dask_scheduler) if dask_scheduler else _local(todo, int(workers))
        try:
            for task, result, tb in source:
                label = f"{task['scenario']} {task['policy']} n={task['vehicles']} run={task['run']}"
                if result is None:
                    failed += 1
                    store.error(task, tb)
                    print(f"run failed: {label}:\n{tb}", flush=True)
                    continue
                row, rec = result
                if store.append(row, rec):
                    ran += 1
                bar.update(f"{label} {row['wall_s']:.1f}s")
        finally:
            bar.close()
            close = getattr(source, "close", None)
            if close is not None:
                close()
        return {"total": len(runs), "skipped": skipped, "ran": ran, "failed": failed}
    finally:
        store.close()
