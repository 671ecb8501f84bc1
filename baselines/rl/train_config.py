"""``channel-train``'s configuration: its 30 keys as typed settings, their defaults and checks.

:data:`TRAIN_SETTINGS` (:class:`~channel_env.onboard.settings.Setting`: type, default, bounds, meaning)
is the one source of the command line's defaults (:mod:`baselines.train`), of the checks of
:func:`check_train_config` (which :func:`baselines.rl.training.train` runs on the dict it is given) and
of the table below. Imports neither torch nor Stable-Baselines3.

| key | default | values | meaning |
|---|---|---|---|
| ``algorithm`` | ``"maskable_ppo"`` | 'maskable_ppo' or 'ppo' | ``maskable_ppo`` (sb3-contrib; never samples a masked move) or ``ppo`` |
| ``vehicles`` | 3 | an integer >= 1 and <= 16 | vehicles per env copy |
| ``maps`` | ``['random']`` | a list of map names | training maps: ``random`` (a new random map every episode) and/or scenario names, one drawn per episode |
| ``min_cell_m`` | None | a finite number > 0 or None | keep only random maps with cells of at least this many metres (None: all) |
| ``eval_maps`` | ``['random:100', 'random:105', 'random:109', 'random:141']`` | a list of fixed map names | maps of the periodic evaluation, not trained on (fixed maps; empty: no evaluation) |
| ``eval_seeds`` | ``[0]`` | a list of integers | mission seeds of each evaluation map |
| ``eval_every`` | 20000 | an integer >= 1 | agent-steps between evaluations |
| ``checkpoint_every`` | 10000 | an integer >= 1 | agent-steps between checkpoints (``model.zip`` rewritten at each) |
| ``env_options`` | ``{}`` | a table (dict) of options | env options (``channel_env.config``); the model records them |
| ``timesteps`` | 200000 | an integer >= 0 | agent-steps of PPO (0 with ``bc_policy``: imitation only) |
| ``max_wall_s`` | None | a finite number > 0 or None | stop cleanly after this many seconds of wall time (a final model is saved) |
| ``envs`` | 1 | an integer >= 1 | env copies; 1 runs in the training process, more one worker process each |
| ``env_workers`` | 2 | an integer >= 1 | worker processes stepping the vector core's ``envs`` missions (each a share of them, all at once; at most ``envs``; 1: in the training process); the same run whatever the count. The per-mission ``ParallelVecEnv`` ignores it |
| ``torch_threads`` | 1 | an integer >= 1 | torch threads of the training process (the policy's forward passes and PPO's updates) |
| ``seed`` | 0 | an integer >= 0 | seed of the model, the maps and the missions |
| ``out`` | None | a non-empty string | output folder (the command line: ``runs/train-YYYYmmdd-HHMMSS``) |
| ``progress`` | True | true or false | a progress bar |
| ``tensorboard`` | True | true or false | TensorBoard logs |
| ``hyperparameters`` | ``{}`` | a table (dict) of options | PPO hyperparameters over :data:`baselines.rl.training.HYPERPARAMETERS` |
| ``bc_policy`` | None | a non-empty string or None | warm start: clone this scripted policy's decisions before PPO |
| ``bc_options`` | ``{}`` | a table (dict) of options | options of ``bc_policy`` |
| ``bc_episodes`` | 40 | an integer >= 1 | missions of ``bc_policy`` recorded |
| ``bc_epochs`` | 10 | an integer >= 1 | epochs of the behaviour-cloning fit |
| ``bc_vehicles`` | None | a list of team sizes 1-16 or None | team sizes of the imitation missions, taken in turn (None: ``vehicles``) |
| ``dagger_iters`` | 0 | an integer >= 0 | DAgger rounds after the clone |
| ``dagger_episodes`` | None | an integer >= 1 or None | missions per DAgger round (None: ``bc_episodes``) |
| ``init_model`` | None | a non-empty string or None | warm start from a model file: its policy's weights (same algorithm, env config and network) before any imitation or PPO |
| ``semi_mdp_tau_s`` | None | a finite number > 0 or None | the semi-MDP discount: a transition of ``dt_s`` seconds is discounted by ``gamma ** (dt_s / tau)`` (:mod:`baselines.rl.semi_mdp`; None: ``gamma`` per step) |
| ``network_grids`` | False | true or false | a v1 (``observation="v1"``) model's network also reads the window and summary grids through the v0 convolutions (:mod:`agents.learned_action_net`) |
| ``command`` | None | a list of strings | the command line that started the run (recorded) |
"""

from __future__ import annotations

from channel_env.config import MAX_VEHICLES
from channel_env.onboard.settings import Setting, by_name, defaults, markdown_table, unknown_keys

DEFAULT_EVAL_MAPS = ("random:100", "random:105", "random:109", "random:141")
_ANY = "any"

TRAIN_SETTINGS: tuple[Setting, ...] = (
    Setting("algorithm", "maskable_ppo", "``maskable_ppo`` (sb3-contrib; never samples a masked move) or ``ppo``",
            "choice", choices=("maskable_ppo", "ppo")),
    Setting("vehicles", 3, "vehicles per env copy", "int", lo=1, hi=MAX_VEHICLES),
    Setting("maps", ["random"], "training maps: ``random`` (a new random map every episode) and/or scenario names, "
            "one drawn per episode", _ANY, what="a list of map names"),
    Setting("min_cell_m", None, "keep only random maps with cells of at least this many metres (None: all)",
            lo=0, lo_open=True, none_ok=True),
    Setting("eval_maps", list(DEFAULT_EVAL_MAPS), "maps of the periodic evaluation, not trained on (fixed maps; "
            "empty: no evaluation)", _ANY, what="a list of fixed map names"),
    Setting("eval_seeds", [0], "mission seeds of each evaluation map", _ANY, what="a list of integers"),
    Setting("eval_every", 20_000, "agent-steps between evaluations", "int", lo=1),
    Setting("checkpoint_every", 10_000, "agent-steps between checkpoints (``model.zip`` rewritten at each)", "int",
            lo=1),
    Setting("env_options", {}, "env options (``channel_env.config``); the model records them", "dict"),
    Setting("timesteps", 200_000, "agent-steps of PPO (0 with ``bc_policy``: imitation only)", "int", lo=0),
    Setting("max_wall_s", None, "stop cleanly after this many seconds of wall time (a final model is saved)",
            lo=0, lo_open=True, none_ok=True),
    Setting("envs", 1, "env copies; 1 runs in the training process, more one worker process each", "int", lo=1),
    Setting("env_workers", 2, "worker processes stepping the vector core's ``envs`` missions (each a share of "
            "them, all at once; at most ``envs``; 1: in the training process); the same run whatever the count. "
            "The per-mission ``ParallelVecEnv`` ignores it", "int", lo=1),
    Setting("torch_threads", 1, "torch threads of the training process (the policy's forward passes and PPO's "
            "updates)", "int", lo=1),
    Setting("seed", 0, "seed of the model, the maps and the missions", "int", lo=0),
    Setting("out", None, "output folder (the command line: ``runs/train-YYYYmmdd-HHMMSS``)", "str"),
    Setting("progress", True, "a progress bar", "bool"),
    Setting("tensorboard", True, "TensorBoard logs", "bool"),
    Setting("hyperparameters", {}, "PPO hyperparameters over :data:`baselines.rl.training.HYPERPARAMETERS`",
            "dict"),
    Setting("bc_policy", None, "warm start: clone this scripted policy's decisions before PPO", "str",
            none_ok=True),
    Setting("bc_options", {}, "options of ``bc_policy``", "dict"),
    Setting("bc_episodes", 40, "missions of ``bc_policy`` recorded", "int", lo=1),
    Setting("bc_epochs", 10, "epochs of the behaviour-cloning fit", "int", lo=1),
    Setting("bc_vehicles", None, "team sizes of the imitation missions, taken in turn (None: ``vehicles``)", _ANY,
            what="a list of team sizes 1-16 or None"),
    Setting("dagger_iters", 0, "DAgger rounds after the clone", "int", lo=0),
    Setting("dagger_episodes", None, "missions per DAgger round (None: ``bc_episodes``)", "int", lo=1,
            none_ok=True),
    Setting("init_model", None, "warm start from a model file: its policy's weights (same algorithm, env config "
            "and network) before any imitation or PPO", "str", none_ok=True),
    Setting("semi_mdp_tau_s", None, "the semi-MDP discount: a transition of ``dt_s`` seconds is discounted by "
            "``gamma ** (dt_s / tau)`` (:mod:`baselines.rl.semi_mdp`; None: ``gamma`` per step)", lo=0, lo_open=True,
            none_ok=True),
    Setting("network_grids", False, "a v1 (``observation=\"v1\"``) model's network also reads the window and "
            "summary grids through the v0 convolutions (:mod:`agents.learned_action_net`)", "bool"),
    Setting("command", None, "the command line that started the run (recorded)", _ANY, what="a list of strings"),
)
TRAIN_KEYS = by_name(TRAIN_SETTINGS)


def flag(key: str) -> str:
    """The command-line flag of a key (``eval_every`` -> ``--eval-every``; ``algorithm`` -> ``--algo``)."""
    return "--algo" if key == "algorithm" else "--" + key.replace("_", "-")


def check_train_config(cfg: dict, name=flag) -> dict:
    """``cfg`` with the defaults filled in and every typed key checked; ``ValueError`` naming the key
    (``name(key)``: the flag by default) for an unknown key or a bad value."""
    extra = unknown_keys(cfg, TRAIN_SETTINGS)
    if extra:
        raise ValueError(f"unknown training config key(s) {', '.join(extra)}")
    out = {**defaults(TRAIN_SETTINGS), **cfg}
    for st in TRAIN_SETTINGS:
        try:
            out[st.name] = st.check(out[st.name])
        except ValueError as e:
            raise ValueError(f"{name(st.name)} {e}") from None
    if out["timesteps"] < (0 if out["bc_policy"] else 1):
        raise ValueError(f"{name('timesteps')} must be >= 1 (or 0 with {name('bc_policy')}: imitation only)")
    bv = out["bc_vehicles"]
    if bv is not None and not (isinstance(bv, (list, tuple)) and bv and
                               all(isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= MAX_VEHICLES
                                   for n in bv)):
        raise ValueError(f"{name('bc_vehicles')} must be team sizes between 1 and {MAX_VEHICLES}, got {bv}")
    return out


def docs_table() -> str:
    """The module docstring's table, from :data:`TRAIN_SETTINGS`."""
    return markdown_table(TRAIN_SETTINGS)
