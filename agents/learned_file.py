"""Reading a ``channel-train`` model file safely: its recorded config, its network and its weights.

A model file is a Stable-Baselines3 zip with ``channel_env.json`` added (written by
:mod:`baselines.rl.model_file`). SB3's own loader unpickles the Python objects the zip carries (the
policy class, the spaces, the schedules), so a model from elsewhere could run any code when loaded that
way. Inference here reads three members of the zip and never unpickles:

| member | read as | what |
|---|---|---|
| ``channel_env.json`` | JSON | the env config of training, the algorithm, ``observation_size``, ``network`` |
| ``policy.pth`` | ``torch.load(..., weights_only=True)`` | the weights (tensors only) |
| ``data`` | JSON, only the readable entries | for a file without ``network``: SB3's readable ``policy_kwargs`` |

:func:`network_record` says which network to rebuild (:class:`agents.learned_net.PolicyNetwork`):
``channel_env.json``'s ``network`` entry, or for a file written before it existed, the one network
``channel-train`` has always built (``ChannelFeatures`` with the recorded ``window`` / ``summary_cells``,
its sizes read from the weights' shapes, SB3's default tanh layers, the recorded algorithm's
distribution), checked against the readable part of
SB3's ``policy_kwargs``. :data:`KINDS`, :func:`parse_spec`, :func:`read_meta` and :func:`check_kind` need
neither torch nor SB3.
"""

from __future__ import annotations

import io
import json
import os
import pickle
import zipfile

META_NAME = "channel_env.json"
WEIGHTS_NAME = "policy.pth"
SB3_DATA_NAME = "data"
FORMAT = 1
KINDS = ("ppo", "maskable_ppo")
#: The feature extractor every ``channel-train`` model uses (the name SB3 records for it).
EXTRACTOR = "baselines.rl.features.ChannelFeatures"

#: Config keys renamed since a model could have been saved: old name -> new name (applied on read).
RENAMED_KEYS = {"summary": "summary_cells"}
#: Config keys added since a model could have been saved, with the value a model saved before them was
#: trained under (filled in on read when missing): the fault keys at their defaults, which
#: are the behaviour before they existed (no faults); ``outlier_gate_k`` at its default 5.0: the gate
#: it enables changed no result on outlier-free missions (docs/faults.md), so an older model runs
#: under the default config as before; ``channel_test`` / ``channel_confidence`` at their defaults, the
#: paper's mean-only test, the only one before they existed; ``channel_sounded`` at its default True: on
#: cells of 20 m and more (the shipped model's ``--min-cell-m 20``) an unsounded cell's GP mean stays far
#: below any threshold, so the rule changed no result there (the 16 quick-protocol missions are identical);
#: ``observation`` at ``"v0"``, the only layout before ``channel_search_v1``.
ADDED_KEYS = {"sonar_outlier_ft": None, "sonar_bias_ft": {}, "nav_jitter_std_m": 0.0, "outlier_gate_k": 5.0,
              "comms_range_schedule": None, "link_blackouts": [], "vehicle_failures": {},
              "failure_rate_per_h": 0.0, "channel_test": "mean", "channel_confidence": 0.95,
              "channel_sounded": True, "observation": "v0"}


def _zip(path) -> zipfile.ZipFile:
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"model file {path!r} does not exist")
    try:
        return zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise ValueError(f"{path!r} is not a model zip file") from None


def read_meta(path) -> dict:
    """The ``channel_env.json`` of a model file; ``ValueError`` naming the problem otherwise."""
    with _zip(path) as z:
        if META_NAME not in z.namelist():
            raise ValueError(f"{os.fspath(path)!r} has no {META_NAME}: not a channel-train model (train one with "
                             "channel-train, or add the env config with baselines.rl.model_file.write_meta)")
        meta = json.loads(z.read(META_NAME))
    if meta.get("format") != FORMAT:
        raise ValueError(f"{os.fspath(path)!r}: {META_NAME} format {meta.get('format')!r}, "
                         f"this version reads {FORMAT}")
    cfg = meta.get("env_config", {})
    for old, new in RENAMED_KEYS.items():
        if old in cfg and new not in cfg:
            cfg[new] = cfg.pop(old)
    if cfg:
        for k, v in ADDED_KEYS.items():
            cfg.setdefault(k, v)
    return meta


def parse_spec(spec: str) -> tuple[str, str]:
    """``"ppo:PATH"`` -> ``("ppo", PATH)``; ``ValueError`` for another kind or no path."""
    kind, sep, path = str(spec).partition(":")
    if not sep or not path:
        raise ValueError(f"learned policy {spec!r} must be KIND:PATH with KIND one of {list(KINDS)}")
    if kind not in KINDS:
        raise ValueError(f"learned policy {spec!r}: unknown kind {kind!r}; choose one of {list(KINDS)}")
    return kind, path


def check_kind(spec: str) -> dict:
    """Parse ``spec``, read its model's metadata and check the kind matches the algorithm trained."""
    kind, path = parse_spec(spec)
    meta = read_meta(path)
    if meta.get("algorithm") != kind:
        raise ValueError(f"{spec!r}: the model was trained with {meta.get('algorithm')!r}; "
                         f"use {meta.get('algorithm')}:{path}")
    return meta


def read_weights(path) -> dict:
    """The policy's tensors (``policy.pth``), loaded with ``weights_only=True``: no object is unpickled."""
    import torch

    with _zip(path) as z:
        if WEIGHTS_NAME not in z.namelist():
            raise ValueError(f"{os.fspath(path)!r} has no {WEIGHTS_NAME}: not a Stable-Baselines3 model file")
        raw = z.read(WEIGHTS_NAME)
    try:
        return torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError) as e:  # anything but tensors, or a broken file
        raise ValueError(f"{os.fspath(path)!r}: {WEIGHTS_NAME} is not plain weights ({e})") from None


def sb3_policy_kwargs(path) -> dict:
    """The readable entries of SB3's recorded ``policy_kwargs`` (JSON; the pickled copy is left alone)."""
    with _zip(path) as z:
        if SB3_DATA_NAME not in z.namelist():
            return {}
        data = json.loads(z.read(SB3_DATA_NAME))
    kw = data.get("policy_kwargs") or {}
    return {k: v for k, v in kw.items() if not k.startswith(":")}


def network_record(path, meta: dict, weights: dict) -> dict:
    """The network of a model file (see the module docstring): ``meta["network"]``, or derived."""
    from agents.learned_net import KIND_DISTRIBUTION, spec_from_weights

    if meta.get("network"):
        return dict(meta["network"])
    kw = sb3_policy_kwargs(path)
    extractor = kw.get("features_extractor_class")
    if extractor is not None and EXTRACTOR not in str(extractor):
        raise ValueError(f"{os.fspath(path)!r}: feature extractor {extractor}, not {EXTRACTOR}; "
                         "this loader rebuilds channel-train's network only")
    unknown = sorted(set(kw) - {"features_extractor_class", "features_extractor_kwargs", "net_arch"})
    if unknown:
        raise ValueError(f"{os.fspath(path)!r}: policy_kwargs {unknown} are not channel-train's; the network "
                         f"cannot be rebuilt without them (record it as {META_NAME}'s 'network')")
    cfg = meta.get("env_config") or {}
    fe = kw.get("features_extractor_kwargs") or {}
    window = int(fe.get("window", cfg.get("window", 11)))
    summary = int(fe.get("summary", cfg.get("summary_cells", 16)))
    return spec_from_weights(weights, window=window, summary=summary, activation="tanh",
                             distribution=KIND_DISTRIBUTION[meta["algorithm"]])
