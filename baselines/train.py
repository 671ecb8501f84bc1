"""The training command line: ``channel-train`` / ``python -m baselines.train`` (``pip install "channel-env[rl]"``).

Examples
--------
``python -m baselines.train --algo maskable_ppo --vehicles 3 --timesteps 200000 --out runs/train``
    MaskablePPO with parameter sharing on the random map generator (a new map every episode).
``python -m baselines.train --maps random --min-cell-m 20 --max-wall-s 3000 --out runs/ship``
    Random maps with cells of 20 m or more only (the paper's maps have 20 m cells), stopped
    cleanly after 50 minutes.
``python -m baselines.train --algo ppo --maps paper-2 paper-4 --eval-maps paper-1 --timesteps 5000``
    Plain PPO on a fixed list of maps, evaluated on another.
``python -m baselines.train --bc-policy pbacs --bc-episodes 40 --learning-rate 1e-4 ...``
    Warm start: clone PBACS's decisions (each vehicle's own observation -> its move), then PPO.
``python -m baselines.train --bc-policy pursuit --bc-episodes 24 --dagger-iters 3 ...``
    The same, then three DAgger rounds: missions driven partly by the clone, labelled by pursuit.
``python -m baselines.train --env comms_range_m=500 ...``
    An env option (as ``channel-bench --env``); the model records it and the benchmark runs the
    model under it.

The run's folder (``--out``) holds ``model.zip``, checkpoints, ``eval.csv``, ``train_episodes.csv``,
``learning_curve.png`` and TensorBoard logs (:mod:`baselines.rl.training`). ``channel-bench
--policies maskable_ppo:OUT/model.zip`` benchmarks the result.

Exit codes: 0 done; 2 bad arguments or the RL extra is missing.
"""

from __future__ import annotations

import argparse
import os
import sys

from channel_env.cli import ArgumentParser  # argparse's, with "did you mean" on a mistyped flag

#: Env workers start with one BLAS thread; this process limits its own at run time
#: (:func:`baselines.rl.training.train`), since ``import baselines`` has loaded numpy already.
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

from baselines.rl.train_config import DEFAULT_EVAL_MAPS, TRAIN_KEYS, check_train_config  # noqa: E402

_D = {k: st.default for k, st in TRAIN_KEYS.items()}        # the defaults: one source (train_config)


def _parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="channel-train", description="Train a PPO / MaskablePPO policy shared by "
                                "every vehicle of channel_search_v1 (Stable-Baselines3).")
    p.add_argument("--algo", choices=TRAIN_KEYS["algorithm"].choices, default=_D["algorithm"],
                   help="maskable_ppo (sb3-contrib; never samples a masked move; default) or ppo")
    p.add_argument("--vehicles", type=int, default=_D["vehicles"], help=f"vehicles per env copy (default {_D['vehicles']})")
    p.add_argument("--maps", nargs="+", default=list(_D["maps"]), metavar="NAME",
                   help="training maps: 'random' (a new random map every episode; default) and/or scenario "
                        "names (paper-2, random:7, ...), one drawn per episode")
    p.add_argument("--min-cell-m", type=float, default=None, metavar="M",
                   help="keep only random maps with cells of at least M metres (default: all)")
    p.add_argument("--eval-maps", nargs="*", default=list(DEFAULT_EVAL_MAPS), metavar="NAME",
                   help=f"maps for the periodic evaluation, not trained on (default {' '.join(DEFAULT_EVAL_MAPS)}; "
                        "none: no evaluation)")
    p.add_argument("--eval-every", type=int, default=_D["eval_every"], metavar="STEPS", help="agent-steps between evaluations")
    p.add_argument("--checkpoint-every", type=int, default=_D["checkpoint_every"], metavar="STEPS",
                   help="agent-steps between checkpoints (model.zip is rewritten at each)")
    p.add_argument("--estimator", default=None, help="the env's estimator (default: the env's, exact_gp)")
    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE", help="an env option (repeatable)")
    p.add_argument("--timesteps", type=int, default=_D["timesteps"],
                   help="agent-steps of PPO (default 200000; 0 with --bc-policy: imitation only)")
    p.add_argument("--max-wall-s", type=float, default=None, metavar="S",
                   help="stop cleanly after S seconds of wall time (a final model is saved)")
    p.add_argument("--envs", type=int, default=_D["envs"],
                   help="missions stepped together by the vector core (channel_env.vector) when the config is one "
                        "it runs (one --maps entry, no --min-cell-m, cell_kalman, heading moves); otherwise env "
                        "copies: 1 runs in this process, more run one worker process each (default 1)")
    p.add_argument("--env-workers", type=int, default=_D["env_workers"], metavar="W",
                   help="worker processes that step the vector core's --envs missions, each a share of them, all "
                        f"at once (at most --envs; 1: in this process; default {_D['env_workers']}, one per core of a "
                        "2-core machine); the run is the same whatever W")
    p.add_argument("--torch-threads", type=int, default=_D["torch_threads"], metavar="T",
                   help=f"torch threads for the policy's passes and PPO's updates (default {_D['torch_threads']})")
    p.add_argument("--seed", type=int, default=_D["seed"], help="seed of the model, the maps and the missions (default 0)")
    p.add_argument("--n-steps", type=int, default=None, help="PPO rollout length per sub-environment (default 512)")
    p.add_argument("--learning-rate", type=float, default=None, help="PPO learning rate (default 3e-4)")
    p.add_argument("--batch-size", type=int, default=None, help="PPO minibatch size (default 256)")
    p.add_argument("--n-epochs", type=int, default=None, help="PPO epochs per rollout (default 5)")
    p.add_argument("--gamma", type=float, default=None, help="discount (default 0.995; per step, or per "
                   "--semi-mdp-tau-s seconds)")
    p.add_argument("--semi-mdp-tau-s", type=float, default=None, metavar="S",
                   help="discount each transition by gamma ** (dt_s / S) (semi-MDP; default: gamma per step)")
    p.add_argument("--init-model", default=None, metavar="PATH",
                   help="start the policy from this model file's weights (same algorithm, env config, network)")
    p.add_argument("--bc-policy", default=None, metavar="NAME",
                   help="warm start: clone this scripted policy's decisions (e.g. pbacs) before PPO "
                        "(baselines.rl.imitation); default none")
    p.add_argument("--bc-option", action="append", default=[], metavar="KEY=VALUE",
                   help="an option of --bc-policy (repeatable), e.g. sweep=false")
    p.add_argument("--bc-episodes", type=int, default=_D["bc_episodes"],
                   help=f"missions of --bc-policy recorded (default {_D['bc_episodes']})")
    p.add_argument("--bc-epochs", type=int, default=_D["bc_epochs"],
                   help=f"epochs of the behaviour-cloning fit (default {_D['bc_epochs']})")
    p.add_argument("--bc-vehicles", type=int, nargs="+", default=None, metavar="N",
                   help="team sizes of the imitation missions (clone and DAgger), taken in turn, e.g. 1 2 3 4 "
                        "(default: --vehicles; PPO and the held-out evaluation use --vehicles)")
    p.add_argument("--dagger-iters", type=int, default=_D["dagger_iters"], metavar="N",
                   help="with --bc-policy: N DAgger rounds after the clone (its missions driven by the clone "
                        "with probability 1 - 0.5^k, labelled by the scripted policy; default 0)")
    p.add_argument("--dagger-episodes", type=int, default=None, metavar="N",
                   help="missions per DAgger round (default: --bc-episodes)")
    p.add_argument("--network-grids", action="store_true",
                   help="v1 observations: the network also reads the window and summary grids (default: the "
                        "per-action features only)")
    p.add_argument("--out", default=None, help="output folder (default runs/train-YYYYmmdd-HHMMSS)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress display (default: a tqdm bar with the progress extra, else a line on stderr every 30 s)")
    p.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard logs")
    return p


def main(argv=None) -> int:
    import time

    p = _parser()
    args = p.parse_args(argv)
    from baselines.protocol import parse_env_options

    try:
        env = parse_env_options(args.env)
        if args.estimator is not None:
            env = {**env, **parse_env_options([f"estimator={args.estimator}"])}
    except ValueError as e:
        p.error(f"--env: {e}")
    from channel_env.maps import make_scenario

    for name in [*args.maps, *args.eval_maps]:
        if name.strip() != "random":
            try:
                make_scenario(name)
            except (ValueError, TypeError) as e:
                p.error(str(e))
    if args.bc_policy is not None:
        import agents

        if args.bc_policy not in agents.POLICIES:
            p.error(f"--bc-policy {args.bc_policy!r} is not one of {sorted(agents.POLICIES)}")
        from baselines.execute import check_options
        from baselines.protocol import parse_value

        bc_options = {}
        for item in args.bc_option:
            key, sep, value = item.partition("=")
            if not sep or not key.strip():
                p.error(f"--bc-option {item!r}: not KEY=VALUE with KEY an option of {args.bc_policy}")
            bc_options[key.strip()] = parse_value(value)
        if bc_options:  # the teacher built once with them, as the benchmark checks --option
            fixed = [m for m in args.maps if m.strip() != "random"]
            err = check_options({"scenario": fixed[0] if fixed else "paper-1", "policy": args.bc_policy,
                                 "vehicles": (args.bc_vehicles or [args.vehicles])[0], "run": 0,
                                 "seed": args.seed, "env": env, "options": bc_options})
            if err:
                p.error(f"--bc-option: not KEY=VALUE with KEY an option of {args.bc_policy} ({err})")
    elif args.dagger_iters or args.bc_option or args.bc_vehicles:
        p.error("--dagger-iters, --bc-option and --bc-vehicles need --bc-policy (the scripted policy that labels "
                "the missions)")
    if args.init_model is not None and not os.path.isfile(args.init_model):
        p.error(f"--init-model {args.init_model!r}: no such model file")
    if "random" in args.eval_maps:
        p.error("--eval-maps must name fixed maps (random:SEED), not 'random'")
    cfg = {"algorithm": args.algo, "vehicles": args.vehicles, "maps": args.maps, "min_cell_m": args.min_cell_m,
           "eval_maps": args.eval_maps, "eval_seeds": [0], "eval_every": args.eval_every,
           "checkpoint_every": args.checkpoint_every, "env_options": env, "timesteps": args.timesteps,
           "max_wall_s": args.max_wall_s, "envs": args.envs, "env_workers": args.env_workers,
           "torch_threads": args.torch_threads, "seed": args.seed,
           "out": args.out or os.path.join("runs", time.strftime("train-%Y%m%d-%H%M%S")),
           "progress": not args.no_progress, "tensorboard": not args.no_tensorboard,
           "hyperparameters": {k: v for k, v in (("n_steps", args.n_steps), ("learning_rate", args.learning_rate),
                                                 ("batch_size", args.batch_size), ("n_epochs", args.n_epochs),
                                                 ("gamma", args.gamma)) if v is not None},
           "semi_mdp_tau_s": args.semi_mdp_tau_s, "init_model": args.init_model,
           "bc_policy": args.bc_policy, "bc_options": bc_options if args.bc_policy else {},
           "bc_episodes": args.bc_episodes, "bc_epochs": args.bc_epochs, "bc_vehicles": args.bc_vehicles,
           "dagger_iters": args.dagger_iters, "dagger_episodes": args.dagger_episodes or args.bc_episodes,
           "network_grids": args.network_grids, "command": ["channel-train", *(sys.argv[1:] if argv is None else argv)]}
    try:
        cfg = check_train_config(cfg)          # the typed keys' checks (baselines.rl.train_config)
    except ValueError as e:
        p.error(str(e))
    try:
        from baselines.rl.training import train
    except ImportError as e:
        p.error(str(e))
    try:
        path = train(cfg)
    except ImportError as e:
        print(f"channel-train: error: {e}", file=sys.stderr)
        return 2
    print(f"model: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
