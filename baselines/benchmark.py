"""The benchmark's command line: ``channel-bench`` / ``python -m baselines.benchmark``.

Examples
--------
``python -m baselines.benchmark --protocol quick``
    The README's main command: 16 runs (see :mod:`baselines.protocol`).
``python -m baselines.benchmark --protocol paper --workers 2 --out runs/paper``
    The paper's 640 runs; rerun the same command after Ctrl-C or a crash to resume.
``python -m baselines.benchmark --scenarios paper-4 --policies pbacs --vehicles 1 2 --runs 10 --env comms_range_m=200``
    A custom sweep with an env option.
``python -m baselines.benchmark --dask-scheduler tcp://10.0.0.5:8786 --protocol paper``
    The same runs on a Dask cluster (``pip install "channel-env[dist]"``).
``python -m baselines.benchmark --report-only --out runs/paper``
    Rebuild ``report.md`` and the figures from existing results.

Options: see ``--help``. The run list and seeds are :mod:`baselines.protocol`; running, resuming and
the output files :mod:`baselines.execute`; the report :mod:`baselines.report`; the profile
:mod:`baselines.profiling`.

Exit codes: 0 all runs done; 1 some runs failed (their tracebacks are in ``errors.jsonl``; rerun to
retry them); 2 bad arguments or an ``--out`` holding another configuration; 130 interrupted (rerun
to resume).

Version history
* v0: first release.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

from baselines.protocol import PROTOCOL_ENV, PROTOCOLS, QUICK_HELP, build_runs, parse_env_options

_PKGS = ("numpy", "scipy", "gymnasium", "pettingzoo", "channel-env", "matplotlib", "dask", "distributed", "tqdm")
#: config.json fields that must match to resume into an existing --out
_PINNED = ("seed", "env")


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="channel-bench",
        description="Monte Carlo benchmark of lawnmower, UCB, MVI and PBACS (the PBACS paper's comparison).",
        epilog="Rerunning the same command with the same --out resumes: finished runs are skipped.")
    p.add_argument("--protocol", choices=sorted(PROTOCOLS), default="paper",
                   help="paper = 10 scenarios (paper-1..paper-10) x 1-4 vehicles x (1 lawnmower + 5 each of "
                        f"pbacs, ucb, mvi) = 640 runs (default); {QUICK_HELP}")
    p.add_argument("--scenarios", nargs="+", metavar="NAME", help="replace the protocol's scenarios")
    p.add_argument("--policies", nargs="+", metavar="NAME",
                   help="replace the protocol's policies (names from agents.POLICIES)")
    p.add_argument("--vehicles", nargs="+", type=int, metavar="N", help="replace the vehicle counts")
    p.add_argument("--runs", type=int, metavar="R", help="runs per policy, scenario and vehicle count "
                   "(default: the protocol's: 1 lawnmower, 5 others for paper; 1 each for quick)")
    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                   help="an env option (repeatable), e.g. --env estimator=exact_gp --env comms_range_m=200")
    p.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    p.add_argument("--out", metavar="DIR", help="output folder (default runs/bench-YYYYmmdd-HHMMSS)")
    p.add_argument("--workers", type=int, default=_cores(),
                   help=f"local worker processes (default: all cores, {_cores()} here); BLAS threads 1 each")
    p.add_argument("--dask-scheduler", metavar="ADDRESS", help="run on a Dask distributed cluster at ADDRESS")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-profile", action="store_true", help="skip the profiled sample run")
    p.add_argument("--report-only", action="store_true", help="rebuild the report of an existing --out")
    return p


def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in _PKGS:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def _git_commit():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                             timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=5).stdout.strip() != ""
        return sha, dirty
    except (OSError, subprocess.SubprocessError):
        return None, None


def _check_policies(names) -> str | None:
    import agents

    for name in names:
        if ":" in name:
            return (f"policy {name!r}: learned policies (KIND:PATH, e.g. ppo:model.zip) are not supported yet; "
                    "the RL issue adds them")
        if name not in agents.POLICIES:
            return f"unknown policy {name!r}; registered: {', '.join(sorted(agents.POLICIES))}"
        try:
            agents.policy_class(name)
        except ImportError as e:
            return f"policy {name!r} is registered but cannot be imported ({e})"
    return None


def _check_scenarios(names) -> str | None:
    from channel_env import make_scenario

    for name in names:
        if str(name).strip() == "random":
            continue
        try:
            make_scenario(name)
        except (ValueError, TypeError) as e:
            return str(e)
    return None


def _write_config(out, args, env, runs) -> str | None:
    from channel_env.config import make_config

    path = os.path.join(out, "config.json")
    old = None
    if os.path.exists(path):
        with open(path) as f:
            old = json.load(f)
    sha, dirty = _git_commit()
    counts = {}
    for r in runs:
        counts[r.policy] = counts.get(r.policy, 0) + 1
    env_cfg = {k: v for k, v in make_config(env).items() if k not in ("scenario", "n_vehicles")}
    cfg = {"protocol": args.protocol, "scenarios": list(dict.fromkeys(r.scenario for r in runs)),
           "policies": list(counts), "vehicles": sorted({r.vehicles for r in runs}), "runs": args.runs,
           "runs_per_policy": counts, "n_runs": len(runs), "seed": args.seed, "env": env, "env_config": env_cfg,
           "workers": None if args.dask_scheduler else args.workers, "dask_scheduler": args.dask_scheduler,
           "command": [os.path.basename(sys.argv[0]), *sys.argv[1:]], "python": sys.version.split()[0],
           "platform": platform.platform(), "versions": _versions(), "git_commit": sha, "git_dirty": dirty,
           "started": time.strftime("%Y-%m-%dT%H:%M:%S"), "invocations": []}
    if old is not None:
        for k in _PINNED:
            if old.get(k) != cfg[k]:
                return (f"{out} holds results of another configuration ({k}: {old.get(k)!r} there, {cfg[k]!r} now); "
                        "use a new --out")
        cfg["started"] = old.get("started", cfg["started"])
        cfg["invocations"] = list(old.get("invocations", []))
    cfg["invocations"].append({"time": time.strftime("%Y-%m-%dT%H:%M:%S"), "command": cfg["command"],
                               "git_commit": sha})
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(cfg, f, indent=2, default=str)
    os.replace(tmp, path)
    return None


def _profile(out, runs, env):
    """Profile one finished run (the one with the median wall time) unless profile.json has it."""
    from baselines.execute import ResultStore, key_of, task_of
    from baselines.profiling import profile_run

    rows = ResultStore(out).read_rows()
    keys = {r.key: r for r in runs}
    rows = sorted((r for r in rows if key_of(r) in keys), key=lambda r: r["wall_s"])
    if not rows:
        return
    pick = rows[len(rows) // 2]
    path = os.path.join(out, "profile.json")
    if os.path.exists(path):
        with open(path) as f:
            if json.load(f).get("key") == list(key_of(pick)):
                return
    print(f"profiling one run {key_of(pick)} ...", flush=True)
    prof = profile_run(task_of(keys[key_of(pick)], env))
    prof["wall_s_unprofiled"] = pick["wall_s"]
    with open(path, "w") as f:
        json.dump(prof, f, indent=2)


def main(argv=None) -> int:
    p = _parser()
    args = p.parse_args(argv)
    if args.report_only:
        if not args.out or not os.path.isdir(args.out):
            p.error("--report-only needs --out DIR of an existing benchmark")
        from baselines.report import write_report

        print(f"report: {write_report(args.out)}")
        return 0
    try:
        env = {**PROTOCOL_ENV[args.protocol], **parse_env_options(args.env)}
    except ValueError as e:
        p.error(f"--env: {e}")
    if args.workers < 1:
        p.error("--workers must be >= 1")
    if args.runs is not None and args.runs < 1:
        p.error("--runs must be >= 1")
    if args.vehicles and any(not 1 <= v <= 16 for v in args.vehicles):
        p.error("--vehicles must be between 1 and 16")
    runs = build_runs(args.protocol, scenarios=args.scenarios, policies=args.policies, vehicles=args.vehicles,
                      runs=args.runs, seed=args.seed)
    err = _check_policies(list(dict.fromkeys(r.policy for r in runs))) or _check_scenarios(
        list(dict.fromkeys(r.scenario for r in runs)))
    if err:
        p.error(err)
    out = args.out or os.path.join("runs", time.strftime("bench-%Y%m%d-%H%M%S"))
    os.makedirs(out, exist_ok=True)
    err = _write_config(out, args, env, runs)
    if err:
        print(f"channel-bench: error: {err}", file=sys.stderr)
        return 2
    from baselines.execute import execute
    from baselines.report import write_report

    print(f"{len(runs)} runs -> {out}", flush=True)
    try:
        res = execute(runs, env, out, workers=args.workers, dask_scheduler=args.dask_scheduler,
                      progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished runs are saved in {out}; rerun the same command to resume", file=sys.stderr)
        return 130
    except RuntimeError as e:
        print(f"channel-bench: error: {e}", file=sys.stderr)
        return 2
    print(f"done: {res['ran']} run, {res['skipped']} already done, {res['failed']} failed", flush=True)
    if not args.no_profile and not res["failed"]:
        try:
            _profile(out, runs, env)
        except KeyboardInterrupt:
            print("profile interrupted; writing the report without it", file=sys.stderr)
    print(f"report: {write_report(out)}")
    return 1 if res["failed"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
