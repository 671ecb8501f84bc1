"""A PPO curriculum in one command: ``python -m baselines.rl.curriculum --out DIR`` (``pip install "channel-env[rl]"``).

Runs ``channel-train`` (:func:`baselines.train.main`) stage after stage; each stage starts from the
previous stage's model (``--init-model``), so one policy is trained from scratch over growing maps and
teams. The shipped model ``baselines/models/maskable_ppo_channel.zip`` is this command's output with its
defaults (``docs/rl.md``, "The shipped model").

Stages (:data:`STAGES`; every stage also gets :data:`COMMON` and ``--seed``):

| stage | maps | vehicles | missions stepped together | agent-steps |
|---|---|---|---|---|
| ``small1`` | ``test-straight`` (10 x 15 cells) | 1 | 48 | 30,000 |
| ``random1`` | ``random`` (a new generator map per mission) | 1 | 48 | 30,000 |
| ``random3`` | ``random`` | 3 | 16 | 60,000 (evaluated every 30,000 on ``--eval-maps``) |

MaskablePPO on the vector core (``cell_kalman``), ``n_steps`` 64, learning rate 3e-4, the v1 observation
and network (``channel-train``'s defaults otherwise). The model records its env config; the run's
folder holds each stage's ``channel-train`` folder (``DIR/STAGE/``), ``DIR/model.zip`` (a copy of the
last stage's) and ``DIR/curriculum.json`` (every stage's command line).

Arguments: ``--out DIR`` (required), ``--seed`` (0), ``--eval-maps`` (the last stage's evaluation maps;
``none`` for none), ``--scale F`` (multiply every stage's agent-steps, e.g. 0.1 for a quick try; SB3
still collects whole rollouts of 3,072 agent-steps). Exit code: 0 done; else the failing stage's.
"""

from __future__ import annotations

import json
import os
import shutil

#: Arguments every stage gets.
COMMON = ("--algo", "maskable_ppo", "--estimator", "cell_kalman", "--n-steps", "64", "--learning-rate", "3e-4",
          "--no-progress", "--no-tensorboard")
#: ``(name, arguments, agent-steps)`` of each stage, in order.
STAGES = (
    ("small1", ("--maps", "test-straight", "--vehicles", "1", "--envs", "48"), 30000),
    ("random1", ("--maps", "random", "--vehicles", "1", "--envs", "48"), 30000),
    ("random3", ("--maps", "random", "--vehicles", "3", "--envs", "16"), 60000),
)
#: The last stage's evaluation maps by default (the maps the curriculum was chosen on; docs/rl.md).
EVAL_MAPS = tuple(f"random:{s}" for s in range(4000, 4008))


def stage_commands(out: str, *, seed: int = 0, eval_maps=EVAL_MAPS, scale: float = 1.0) -> list[tuple[str, list[str]]]:
    """``[(stage, channel-train argv), ...]``: each stage writes ``out/STAGE`` and starts from the one before."""
    if not scale > 0:
        raise ValueError(f"scale must be > 0 (got {scale!r})")
    cmds, prev = [], None
    for i, (name, args, steps) in enumerate(STAGES):
        n = max(1, int(round(steps * scale)))
        argv = [*COMMON, *args, "--timesteps", str(n), "--seed", str(seed), "--checkpoint-every", str(n),
                "--out", os.path.join(out, name)]
        last = i == len(STAGES) - 1
        if last and eval_maps:
            argv += ["--eval-every", str(max(1, n // 2)), "--eval-maps", *eval_maps]
        else:
            argv += ["--eval-maps"]
        if prev is not None:
            argv += ["--init-model", os.path.join(out, prev, "model.zip")]
        cmds.append((name, argv))
        prev = name
    return cmds


def main(argv=None) -> int:
    from channel_env.cli import ArgumentParser

    p = ArgumentParser(prog="python -m baselines.rl.curriculum", description="Train MaskablePPO from scratch "
                       "over growing maps and teams (channel-train stage after stage).")
    p.add_argument("--out", required=True, metavar="DIR", help="run folder (one sub-folder per stage)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--eval-maps", nargs="*", default=list(EVAL_MAPS), metavar="NAME",
                   help="the last stage's evaluation maps (default random:4000 ... random:4007; none: no evaluation)")
    p.add_argument("--scale", type=float, default=1.0, help="multiply every stage's agent-steps (default 1)")
    args = p.parse_args(argv)
    if not args.scale > 0:
        p.error(f"--scale must be > 0 (got {args.scale})")
    eval_maps = [m for m in args.eval_maps if m != "none"]
    from baselines.train import main as train_main

    cmds = stage_commands(args.out, seed=args.seed, eval_maps=eval_maps, scale=args.scale)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "curriculum.json"), "w") as f:
        json.dump({"stages": [{"stage": s, "command": ["channel-train", *a]} for s, a in cmds]}, f, indent=2)
    for name, stage_argv in cmds:
        print(f"curriculum: stage {name}: channel-train {' '.join(stage_argv)}", flush=True)
        rc = train_main(stage_argv)
        if rc:
            print(f"curriculum: stage {name} failed (exit {rc})", flush=True)
            return rc
    final = os.path.join(args.out, "model.zip")
    shutil.copyfile(os.path.join(args.out, cmds[-1][0], "model.zip"), final)
    print(f"model: {final}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
