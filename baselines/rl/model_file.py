"""The model file of ``channel-train``: the Stable-Baselines3 zip plus ``channel_env.json`` inside it.

``channel_env.json`` records what the model was trained with and is read without torch
(:func:`agents.learned_file.read_meta`; inference reads the file there, without SB3 and without
unpickling anything):

| key | meaning |
|---|---|
| ``format`` | ``1`` |
| ``algorithm`` | ``"ppo"`` or ``"maskable_ppo"`` |
| ``env_config`` | the env config of training (:func:`channel_env.config.make_config`), less :data:`PER_RUN_KEYS` |
| ``observation_size`` | length of ``obs["observation"]`` |
| ``network`` | the actor's network (:mod:`agents.learned_net`), rebuilt from it for inference |
| ``train`` | the training run: command, seed, vehicles, maps, timesteps done, versions |

:func:`env_options_for` gives the env options a benchmark must run a model with: the recorded
config where the user said nothing, and a :class:`ConfigMismatch` naming every key where the user's
``--env`` (or another model) contradicts it. Keys that never change what a vehicle observes or how
the mission runs (:data:`PER_RUN_KEYS`) are not compared.
"""

from __future__ import annotations

import json
import os
import zipfile

from agents.learned_file import FORMAT, META_NAME

#: Config keys set per run (map, team size) or only for rendering / error handling: not compared.
PER_RUN_KEYS = ("scenario", "n_vehicles", "render_vehicle", "illegal_action")


class ConfigMismatch(ValueError):
    """A model would run under an env config other than the one it was trained with."""


def recorded_config(config) -> dict:
    """``config`` (a dict or the env's read-only ``EnvConfig``) less :data:`PER_RUN_KEYS`, as JSON values."""
    if hasattr(config, "to_dict"):
        config = config.to_dict()
    return json.loads(json.dumps({k: v for k, v in config.items() if k not in PER_RUN_KEYS}))


def write_meta(path, meta: dict) -> None:
    """Add (or replace) ``channel_env.json`` in the saved SB3 zip at ``path``."""
    path = os.fspath(path)
    with zipfile.ZipFile(path) as z:
        items = [(i, z.read(i.filename)) for i in z.infolist() if i.filename != META_NAME]
    tmp = path + ".tmp"
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for info, data in items:
            z.writestr(info, data)
        z.writestr(META_NAME, json.dumps({"format": FORMAT, **meta}, indent=2, default=str))
    os.replace(tmp, path)


def mismatches(trained: dict, config: dict) -> list[str]:
    """``"key: trained V, here W"`` for every compared key where ``config`` differs from ``trained``.

    A key the model's record lacks (added to the env after it was trained, e.g. ``move_model``) counts as
    its default: the env's defaults keep the behaviour the model was trained with."""
    from channel_env.config import default_config

    here = recorded_config(config)
    defaults = recorded_config(default_config())
    out = []
    for k in sorted(set(trained) | set(here)):
        if k in PER_RUN_KEYS:
            continue
        if k not in trained and k in defaults and here.get(k) == defaults[k]:
            continue
        if trained.get(k) != here.get(k):
            out.append(f"{k}: trained {trained.get(k)!r}, here {here.get(k)!r}")
    return out


def env_options_for(metas: dict, explicit: dict, base: dict | None = None) -> dict:
    """Env options for running the models ``metas`` (``{spec: meta}``) with the user's ``explicit`` options.

    Returns ``base`` (the protocol's options) + ``explicit`` + every recorded key that differs from the
    env's default; raises :class:`ConfigMismatch` when ``explicit`` or two models disagree.
    """
    from channel_env.config import default_config, make_config

    defaults = recorded_config(default_config())
    out = {**(base or {}), **explicit}
    chosen = recorded_config(make_config(out))
    owner = {}
    for spec, meta in metas.items():
        for k, v in meta["env_config"].items():
            if k in PER_RUN_KEYS:
                continue
            if k in explicit:
                if recorded_config({k: explicit[k]})[k] != v:
                    raise ConfigMismatch(f"{spec} was trained with {k}={v!r}, but --env sets {k}={explicit[k]!r}; "
                                         "a learned policy runs only under its training config")
                continue
            if k in owner and owner[k][1] != v:
                raise ConfigMismatch(f"{owner[k][0]} was trained with {k}={owner[k][1]!r} and {spec} with "
                                     f"{k}={v!r}; benchmark them in separate runs")
            owner[k] = (spec, v)
            if v != defaults.get(k) or chosen.get(k) != v:
                out[k] = v
    make_config(out)
    return out


def load_initial_weights(model, path, env_config) -> dict:
    """Start ``model`` (a fresh SB3 model of :func:`baselines.rl.training.build_model`) from the policy of
    the model file ``path``: actor, critic and feature extractor (``policy.pth``, read with
    ``weights_only=True``; the optimizer starts afresh). The file must be of the same algorithm, trained
    under the same env config (:class:`ConfigMismatch` naming every differing key) and hold the same
    network (``ValueError`` naming both records). Returns the file's ``channel_env.json``."""
    from agents.learned_file import read_meta, read_weights
    from agents.learned_net import PolicyNetwork

    path = os.fspath(path)
    meta = read_meta(path)
    algorithm = "maskable_ppo" if type(model).__name__ == "MaskablePPO" else "ppo"
    if meta.get("algorithm") != algorithm:
        raise ValueError(f"init model {path!r} was trained with {meta.get('algorithm')!r}, this run is {algorithm!r}")
    diff = mismatches(meta.get("env_config") or {}, env_config)
    if diff:
        raise ConfigMismatch(f"init model {path!r} was trained under another env config ({'; '.join(diff)}); "
                             "pass its config with --env / --estimator")
    ours = PolicyNetwork.from_sb3(model.policy).spec
    theirs = meta.get("network")
    if theirs is not None and {**theirs, "distribution": None} != {**ours, "distribution": None}:
        raise ValueError(f"init model {path!r} holds the network {theirs}, this run builds {ours} "
                         "(same --network-grids and observation needed)")
    try:
        model.policy.load_state_dict(read_weights(path), strict=True)
    except RuntimeError as e:
        raise ValueError(f"init model {path!r}: its weights do not fit this run's policy ({e})") from None
    return meta
