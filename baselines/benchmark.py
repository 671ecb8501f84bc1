"""The benchmark's command line: ``channel-bench`` / ``python -m baselines.benchmark``.

Examples
--------
``channel-bench`` (no arguments) = ``python -m baselines.benchmark --protocol quick``
    The default is the quick protocol: 16 runs (see :mod:`baselines.protocol`; its time: the README's Figures table).
``python -m baselines.benchmark --protocol paper --workers 2 --out runs/paper``
    The paper's 640 runs (always asked for by name); rerun the same command after Ctrl-C or a crash
    to resume (an interrupted run prints the exact command, with its ``--out``).
``python -m baselines.benchmark --scenarios paper-4 --policies pbacs --vehicles 1 2 --runs 10 --env comms_range_m=200``
    A custom sweep with an env option.
``python -m baselines.benchmark --dask-scheduler tcp://10.0.0.5:8786 --protocol paper``
    The same runs on a Dask cluster (``pip install "channel-env[dist]"``).
``python -m baselines.benchmark --policies lawnmower maskable_ppo:baselines/models/maskable_ppo_channel.zip --out runs/rl``
    A trained model (``channel-train``; ``pip install "channel-env[rl]"``) beside the lawnmower, on
    the paper's maps; each vehicle acts on its own observation (:mod:`agents.learned`).
``python -m baselines.benchmark --sweep faults --runs 1 --out runs/faults``
    The fault figures (docs/faults.md): every method, 3 vehicles, success rate and mean mission time against
    message drop, comms range and the failure time of one vehicle (:mod:`baselines.sweep`).
``python -m baselines.benchmark --policies pbacs --vehicles 3 --sweep drop_prob 0 0.2 0.4 --out runs/drop``
    A sweep of any env option (``--sweep`` may repeat; each varies its key alone).
``python -m baselines.benchmark --report-only --out runs/paper``
    Rebuild ``report.md`` and the figures from existing results.

Options: see ``--help``. The run list and seeds are :mod:`baselines.protocol`; running, resuming and
the output files :mod:`baselines.execute`; the report :mod:`baselines.report`; the profile
:mod:`baselines.profiling`.

Options are never abbreviated (``--vehicle 2`` is an error, not ``--vehicles 2``). The console ends
with a summary: channels found / timed out per method and vehicle count, where the report is, and a
warning when no run found a channel.

Exit codes: 0 all runs done; 1 some runs failed (their tracebacks are in ``errors.jsonl``; rerun to
retry them); 2 bad arguments or an ``--out`` holding another configuration; 130 interrupted (rerun
to resume).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

from baselines import provenance
from baselines.protocol import (
    PROTOCOL_ENV,
    PROTOCOLS,
    QUICK_HELP,
    SETTINGS,
    build_runs,
    check_policy_options,
    parse_env_options,
    parse_policy_options,
    policy_settings,
    with_aligned,
)
from channel_env.cli import ArgumentParser  # argparse's, with "did you mean" on a mistyped flag

#: config.json fields that must match to resume into an existing --out
_PINNED = ("seed", "env", "settings", "options")


def _parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="channel-bench",
        description="Monte Carlo benchmark of lawnmower, UCB, MVI and PBACS (the PBACS paper's comparison), and "
                    "of any other registered policy (pursuit, our own; random) or a trained model. With no "
                    "arguments it runs the quick protocol (16 runs).",
        epilog="Rerunning the same command with the same --out resumes: finished runs are skipped.",
        allow_abbrev=False)
    p.add_argument("--protocol", choices=sorted(PROTOCOLS), default="quick",
                   help=f"{QUICK_HELP} (default); paper = 10 scenarios (paper-1..paper-10) x 1-4 vehicles x "
                        "(1 lawnmower + 5 each of pbacs, ucb, mvi) = 640 runs")
    p.add_argument("--scenarios", nargs="+", metavar="NAME", help="replace the protocol's scenarios: built-in "
                   "names, random:SEED, or bathymetry files (a path, read by channel_env.load_bathymetry)")
    import agents

    p.add_argument("--policies", nargs="+", metavar="NAME",
                   help=f"replace the protocol's policies ({', '.join(agents.POLICIES)}: agents.POLICIES; "
                        "or a trained model as ppo:PATH / maskable_ppo:PATH, e.g. maskable_ppo:baselines/models/maskable_ppo_channel.zip; "
                        "the model's training env config is used, a contradicting --env is refused)")
    p.add_argument("--vehicles", nargs="+", type=int, metavar="N", help="replace the vehicle counts")
    p.add_argument("--runs", type=int, metavar="R", help="runs per policy, scenario and vehicle count "
                   "(default: the protocol's: 1 lawnmower, 5 others for paper; 1 each for quick)")
    from channel_env.config import ENV_KEYS

    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                   help="an env option (repeatable), e.g. --env estimator=exact_gp --env comms_range_m=200; "
                        "'--env help' lists every key with its default and values. Keys: "
                        + ", ".join(k for k in ENV_KEYS if k not in ("scenario", "n_vehicles")))
    p.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    p.add_argument("--out", metavar="DIR", help="output folder (default runs/bench-YYYYmmdd-HHMMSS)")
    p.add_argument("--workers", type=int, default=provenance.cores(),
                   help=f"local worker processes (default: all cores, {provenance.cores()} here); BLAS threads 1 each")
    p.add_argument("--dask-scheduler", metavar="ADDRESS", help="run on a Dask distributed cluster at ADDRESS")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-profile", action="store_true", help="skip the profiled sample run")
    p.add_argument("--report-only", action="store_true", help="rebuild the report of an existing --out")
    p.add_argument("--map-figures", choices=("named", "all", "none"), default="named",
                   help="per-map figures of the found channels: built-in named maps (default), also every "
                        "random:SEED map (a PNG and an SVG each; with --report-only to add them later), or none")
    p.add_argument("--sweep", nargs="+", action="append", metavar="KEY VALUE",
                   help="repeat the run list for each value of env option KEY (repeatable; e.g. --sweep drop_prob "
                        "0 0.1 0.3); 'faults' = the preset of every method, 3 vehicles, paper-1/4/6, sweeping "
                        "drop_prob, comms_range_m and the failure time of usv_1 (baselines.sweep)")
    p.add_argument("--settings", choices=sorted(SETTINGS), default="default",
                   help="default: every policy with the env's and its own defaults; faithful: the paper-faithful "
                        "settings (lawnmower and PBACS on waypoint moves, PBACS's path following as Algorithm 1, "
                        "the MDPs heading-constrained; docs/faithful.md)")
    p.add_argument("--faithful", action="store_const", dest="settings", const="faithful",
                   help="the same as --settings faithful")
    p.add_argument("--option", action="append", default=[], metavar="POLICY.KEY=VALUE",
                   help="a policy option (repeatable), over the settings', e.g. --option pbacs.follow=extended")
    p.add_argument("--aligned", action="store_true",
                   help="add the aligned variant paper-K-aligned of every paper-K scenario (one lawnmower lane "
                        "down a channel; docs/scenarios.md)")
    p.add_argument("--reuse", metavar="DIR", help="copy the rows of DIR (a benchmark folder) for runs whose "
                   "policy ran there with identical effective settings (the same env config, options and seed) "
                   "instead of running them again; the report says how many")
    p.add_argument("--compare", metavar="DIR", help="a finished benchmark folder whose Table I and mean times the "
                   "report shows beside this run's (e.g. docs/results/paper-exact_gp)")
    return p


def _check_policies(names) -> str | None:
    import agents

    for name in names:
        if ":" in name:
            err = _check_learned(name)
            if err:
                return err
            continue
        if name not in agents.POLICIES:
            return f"unknown policy {name!r}; registered: {', '.join(sorted(agents.POLICIES))}"
        try:
            agents.policy_class(name)
        except ImportError as e:
            return f"policy {name!r} is registered but cannot be imported ({e})"
    return None


def _check_learned(spec) -> str | None:
    """A ``KIND:PATH`` learned policy: the file, its recorded config and the RL extra."""
    from agents.learned import TORCH_HINT
    from agents.learned_file import check_kind

    try:
        check_kind(spec)
    except ValueError as e:
        return str(e)
    try:
        import torch  # noqa: F401  (inference needs torch, not SB3: agents.learned)
    except ImportError as e:
        return f"policy {spec!r}: {TORCH_HINT} ({e})"
    return None


def _learned_env(policies, explicit: dict, env: dict) -> dict:
    """``env`` with the recorded training config of every learned policy (or ConfigMismatch)."""
    from agents.learned_file import read_meta
    from baselines.rl.model_file import env_options_for

    metas = {p: read_meta(p.partition(":")[2]) for p in policies if ":" in p}
    if not metas:
        return env
    return env_options_for(metas, explicit, base=env)


def _check_scenarios(names) -> str | None:
    from baselines.execute import is_map_file, scenario_map
    from channel_env import make_scenario

    for name in names:
        if str(name).strip() == "random":
            continue
        if is_map_file(name):
            try:
                scenario_map(name)
            except (OSError, ValueError, TypeError, ImportError) as e:
                return (f"--scenarios {name}: not a bathymetry file channel_env.load_bathymetry can read ({e}); "
                        "a file must carry its cell size (an .npz from channel_env.loaders.save_npz, a GeoTIFF, "
                        "BAG or NetCDF grid)")
            continue
        try:
            make_scenario(name)
        except (ValueError, TypeError) as e:
            return str(e)
    return None


def _effective(settings, pol, env, options) -> list:
    """``[env, options]`` a run of ``pol`` gets (``observation="mask"`` for a scripted policy: ``run_env``)."""
    from baselines.execute import run_env

    run_env_opts, opts = policy_settings(settings, pol, env, options)
    return [run_env(run_env_opts, pol), opts]


def write_config(out, args, env, runs, options=None) -> str | None:
    from channel_env.config import make_config

    path = os.path.join(out, "config.json")
    old = None
    if os.path.exists(path):
        with open(path) as f:
            old = json.load(f)
    sha, dirty = provenance.git_commit()
    counts = {}
    for r in runs:
        counts[r.policy] = counts.get(r.policy, 0) + 1
    env_cfg = {k: v for k, v in make_config(env).to_dict().items() if k not in ("scenario", "n_vehicles")}
    own = [r.key for r in build_runs(args.protocol, seed=args.seed)]
    cfg = {"protocol": args.protocol, "custom": [r.key for r in runs] != own,
           "scenarios": list(dict.fromkeys(r.scenario for r in runs)), "policies": list(counts), "vehicles": sorted({r.vehicles for r in runs}), "runs": args.runs,
           "runs_per_policy": counts, "n_runs": len(runs), "seed": args.seed, "env": env, "env_config": env_cfg,
           "settings": args.settings, "options": options or {},
           "policy_settings": {pol: _effective(args.settings, pol, env, options) for pol in counts},
           "compare": os.path.relpath(args.compare, out) if args.compare else None,
           "workers": None if args.dask_scheduler else args.workers, "dask_scheduler": args.dask_scheduler,
           "cores": provenance.cores(), "load_avg_at_start": provenance.load_avg(),
           "command": [os.path.basename(sys.argv[0]), *sys.argv[1:]], "python": sys.version.split()[0],
           "platform": platform.platform(), "versions": provenance.versions(), "git_commit": sha, "git_dirty": dirty,
           "started": time.strftime("%Y-%m-%dT%H:%M:%S"), "invocations": []}
    if old is not None:
        for k in _PINNED:
            if old.get(k, {"settings": "default", "options": {}}.get(k)) != cfg[k]:
                return (f"{out} holds results of another configuration ({k}: {old.get(k)!r} there, {cfg[k]!r} now); "
                        "use a new --out")
        cfg["started"] = old.get("started", cfg["started"])
        if old.get("reused"):
            cfg["reused"] = old["reused"]
        # a folder filled by several invocations (other --policies) keeps every policy's settings
        cfg["policy_settings"] = {**(old.get("policy_settings") or {}), **cfg["policy_settings"]}
        if cfg["compare"] is None:
            cfg["compare"] = old.get("compare")
        cfg["invocations"] = list(old.get("invocations", []))
    cfg["invocations"].append({"time": time.strftime("%Y-%m-%dT%H:%M:%S"), "command": cfg["command"],
                               "git_commit": sha})
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(cfg, f, indent=2, default=str)
    os.replace(tmp, path)
    return None


def _record_reuse(out, source, pairs, policies) -> None:
    from baselines.execute import key_of

    path = os.path.join(out, "config.json")
    with open(path) as f:
        cfg = json.load(f)
    with open(os.path.join(source, "config.json")) as f:
        src = json.load(f)
    old = {tuple(k) for k in (cfg.get("reused") or {}).get("keys", [])}
    keys = sorted(old | {key_of(r) for r, _ in pairs})
    cfg["reused"] = {"from": os.path.relpath(source, out), "policies": policies, "keys": [list(k) for k in keys],
                     "source_commits": sorted({i.get("git_commit") or "?" for i in src.get("invocations", [])})}
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(cfg, f, indent=2, default=str)
    os.replace(tmp, path)


def _profile(out, runs, env, settings="default", options=None):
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
    prof = profile_run(task_of(keys[key_of(pick)], env, settings, options))
    prof["wall_s_unprofiled"] = pick["wall_s"]
    with open(path, "w") as f:
        json.dump(prof, f, indent=2)


def reusable_rows(source, runs, env, settings, options, seed) -> tuple[list, list[str]]:
    """``(pairs, policies)``: the ``(row, channel record)`` of ``source`` for the runs of ``runs`` whose
    policy ran there with the same effective env config and options (and the same seed)."""
    from baselines.execute import ResultStore, key_of
    from channel_env.config import make_config

    with open(os.path.join(source, "config.json")) as f:
        cfg = json.load(f)
    if int(cfg.get("seed", -1)) != int(seed):
        return [], []
    src_settings, src_options = cfg.get("settings", "default"), cfg.get("options") or {}
    same = []
    for pol in dict.fromkeys(r.policy for r in runs):
        e1, o1 = policy_settings(src_settings, pol, cfg.get("env") or {}, src_options)
        e2, o2 = policy_settings(settings, pol, env, options)
        if make_config(e1).to_dict() == make_config(e2).to_dict() and o1 == o2:
            same.append(pol)
    keys = {r.key: r.seed for r in runs if r.policy in same}
    store = ResultStore(source)
    chans = store.read_channels()
    pairs = [(row, chans[key_of(row)]) for row in store.read_rows()
             if key_of(row) in keys and int(row["seed"]) == keys[key_of(row)] and key_of(row) in chans]
    return pairs, same


def resume_command(argv, out) -> str:
    """The command line that resumes this run: the same arguments, with ``--out`` set to ``out``."""
    import shlex

    argv = list(argv)
    has_out = any(a == "--out" or a.startswith("--out=") for a in argv)
    return shlex.join(["channel-bench", *argv, *([] if has_out else ["--out", str(out)])])


def console_summary(out, runs) -> list[str]:
    """Lines for the end of a run: found / timed out per method and vehicle count of ``runs``."""
    from baselines.execute import ResultStore, key_of

    keys = {r.key for r in runs}
    rows = [r for r in ResultStore(out).read_rows() if key_of(r) in keys]
    by = {}
    for r in rows:
        by.setdefault((r["policy"], r["vehicles"]), []).append(r)
    lines = ["summary (channels found valid / runs; timed out):"]
    for (m, n), g in sorted(by.items()):
        valid = sum(r["found"] and r["valid"] for r in g)
        wrong = sum(r["found"] and not r["valid"] for r in g)
        timed_out = sum(r["timed_out"] for r in g)
        lines.append(f"  {m:<10} {n} vehicle{'s' if n > 1 else ' '}: found {valid}/{len(g)}"
                     + (f" (+{wrong} not valid)" if wrong else "") + f"; timed out {timed_out}")
    if rows and not any(r["found"] for r in rows):
        lines.append(f"warning: no run found a channel (all {len(rows)} ended at the time limit or without "
                     "one); check --env max_time_s and the estimator")
    return lines


def main(argv=None) -> int:
    p = _parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = p.parse_args(argv)
    if args.report_only:
        if not args.out or not os.path.isdir(args.out):
            p.error("--report-only needs --out DIR of an existing benchmark")
        from baselines.report import write_report

        print(f"report: {write_report(args.out, compare=args.compare, map_figures=args.map_figures)}")
        return 0
    if "help" in args.env:
        from channel_env.config import env_keys_help

        print("env options (--env KEY=VALUE; channel_env.config):\n" + env_keys_help())
        return 0
    env, sweeps, options, runs = _settle(p, args)
    out = args.out or os.path.join("runs", time.strftime("bench-%Y%m%d-%H%M%S"))
    if sweeps is not None:
        from baselines.sweep import run_sweeps

        return run_sweeps(args, argv, out, env, runs, sweeps, options)
    return _run(args, argv, out, env, runs, options)


def _settle(p, args) -> tuple[dict, list | None, dict, list]:
    """Check every argument before any run: ``(env, sweeps, options, runs)``, or ``p.error``."""
    try:
        env = {**PROTOCOL_ENV[args.protocol], **parse_env_options(args.env)}
    except ValueError as e:
        p.error(f"--env: {e}")
    sweeps = None
    if args.sweep:
        from baselines.sweep import parse_sweeps

        try:
            sweeps = parse_sweeps(args.sweep)
        except ValueError as e:
            p.error(str(e))
        clash = sorted({k for k, _ in sweeps} & set(env))
        if clash:
            p.error(f"--sweep {clash[0]} and --env {clash[0]}=... both set it; drop one")
    if args.workers < 1:
        p.error("--workers must be >= 1")
    if args.runs is not None and args.runs < 1:
        p.error("--runs must be >= 1")
    if args.vehicles and any(not 1 <= v <= 16 for v in args.vehicles):
        p.error("--vehicles must be between 1 and 16")
    if args.sweep and ["faults"] in args.sweep:
        from baselines.protocol import METHODS
        from baselines.sweep import FAULT_SCENARIOS, FAULT_VEHICLES

        args.scenarios = args.scenarios or list(FAULT_SCENARIOS)
        args.vehicles = args.vehicles or list(FAULT_VEHICLES)
        args.policies = args.policies or list(METHODS)
    scenarios = args.scenarios
    if args.aligned:
        scenarios = with_aligned(scenarios or PROTOCOLS[args.protocol][0])
    try:
        options = parse_policy_options(args.option)
    except ValueError as e:
        p.error(str(e))
    if args.reuse and not os.path.isfile(os.path.join(args.reuse, "config.json")):
        p.error(f"--reuse {args.reuse}: no config.json there")
    if args.compare and not os.path.isfile(os.path.join(args.compare, "results.csv")):
        p.error(f"--compare {args.compare}: no results.csv there")
    runs = build_runs(args.protocol, scenarios=scenarios, policies=args.policies, vehicles=args.vehicles,
                      runs=args.runs, seed=args.seed)
    policies = list(dict.fromkeys(r.policy for r in runs))
    err = (_check_policies(policies) or check_policy_options(options, policies)
           or _check_scenarios(list(dict.fromkeys(r.scenario for r in runs))))
    if err:
        p.error(err)
    from baselines.rl.model_file import ConfigMismatch

    try:
        env = _learned_env(policies, parse_env_options(args.env), env)
    except (ConfigMismatch, ValueError) as e:
        p.error(str(e))
    from baselines.execute import check_options, task_of

    for pol in options:  # each policy given --option values built once, before any run
        err = check_options(task_of(next(r for r in runs if r.policy == pol), env, args.settings, options))
        if err:
            p.error(err)
    return env, sweeps, options, runs


def _run(args, argv, out, env, runs, options) -> int:
    """Run (or resume) ``runs`` into ``out``, profile one, write the report and the console summary."""
    os.makedirs(out, exist_ok=True)
    err = write_config(out, args, env, runs, options)
    if err:
        print(f"channel-bench: error: {err}", file=sys.stderr)
        return 2
    from baselines.execute import execute
    from baselines.report import write_report

    reuse = []
    if args.reuse:
        reuse, same = reusable_rows(args.reuse, runs, env, args.settings, options, args.seed)
        _record_reuse(out, args.reuse, reuse, same)
        print(f"reusing {len(reuse)} rows of {args.reuse} (identical settings for {', '.join(same) or 'no policy'})",
              flush=True)
    print(f"{len(runs)} runs -> {out}", flush=True)
    try:
        res = execute(runs, env, out, workers=args.workers, dask_scheduler=args.dask_scheduler,
                      progress=not args.no_progress, settings=args.settings, options=options, reuse=reuse)
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished runs are saved in {out}; to resume, run\n  {resume_command(argv, out)}",
              file=sys.stderr)
        return 130
    except RuntimeError as e:
        print(f"channel-bench: error: {e}", file=sys.stderr)
        return 2
    print(f"done: {res['ran']} run, {res['skipped']} already done, {res['failed']} failed", flush=True)
    if not args.no_profile and not res["failed"]:
        try:
            _profile(out, runs, env, args.settings, options)
        except KeyboardInterrupt:
            print("profile interrupted; writing the report without it", file=sys.stderr)
    report = write_report(out, map_figures=args.map_figures)
    print("\n".join(console_summary(out, runs)))
    print(f"report: {report}")
    return 1 if res["failed"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
