"""Inference without SB3 (``agents.learned``): the rebuilt network equals SB3's own prediction, model files
are read without unpickling, and the bridge's import path loads neither Gymnasium nor ``baselines``.

The import checks need nothing; the model tests skip without torch (and the SB3 comparison without
sb3-contrib), naming the missing module.
"""

from __future__ import annotations

import io
import json
import os
import pathlib
import subprocess
import sys
import zipfile

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
MODEL = ROOT / "baselines" / "models" / "maskable_ppo_channel.zip"
#: The model shipped before channel_search_v1 (v0 observations, the CNN extractor, no 'network' record).
LEGACY = ROOT / "tests" / "fixtures" / "maskable_ppo_v0.zip"


def _loaded_after(statement: str) -> list[str]:
    code = f"import json, sys\n{statement}\nprint(json.dumps(sorted(sys.modules)))"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                         check=True, timeout=120)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _top(mods) -> set[str]:
    return {m.split(".")[0] for m in mods}


def test_the_backseat_and_the_observation_builder_load_no_gymnasium():
    # Breaks if channel_env.observation imports gymnasium again, or the bridge's policy path reaches baselines.
    for statement in ("import bridge.backseat", "import bridge.policy_loader",
                      "import channel_env.observation", "import agents.learned, agents.learned_file"):
        top = _top(_loaded_after(statement))
        assert not top & {"gymnasium", "pettingzoo", "baselines", "stable_baselines3", "sb3_contrib"}, statement
    # the space is still there, in the PettingZoo layer
    assert "gymnasium" in _top(_loaded_after("import channel_env.observation_space"))


def test_loading_a_model_for_the_bridge_imports_no_sb3_and_no_baselines():
    pytest.importorskip("torch", reason="the rl extra (torch) is not installed")
    mods = _loaded_after("from bridge.policy_loader import check_spec\nfrom agents.learned import load_model\n"
                         f"check_spec('maskable_ppo:{MODEL}')\n"
                         f"net = load_model('maskable_ppo', {str(MODEL)!r})\nassert net.observation_size == 2704")
    assert not _top(mods) & {"stable_baselines3", "sb3_contrib", "baselines", "gymnasium"}
    assert "torch" in _top(mods)


@pytest.fixture(scope="module")
def observations():
    """Observations of a 3-vehicle mission on paper-1 (random legal moves, seeded; the cheap estimator:
    the comparison needs realistic inputs, not the model's training estimator), in the shipped model's
    observation layout."""
    import channel_env
    from agents.learned_file import read_meta

    layout = read_meta(MODEL)["env_config"]["observation"]
    env = channel_env.parallel_env(scenario="paper-1", n_vehicles=3, estimator="cell_kalman", observation=layout)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    out = []
    for _ in range(12):
        out += [obs[a] for a in env.agents]
        obs, *_ = env.step({a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents})
    env.close()
    return out


def test_the_rebuilt_network_equals_sb3s_prediction_on_the_shipped_model(observations):
    # Breaks if the network, its weights or the logits' normalisation differ from SB3's own in any bit.
    pytest.importorskip("sb3_contrib", reason="the rl extra (sb3-contrib) is not installed")
    import torch
    from sb3_contrib import MaskablePPO

    from agents.learned import load_model, masked_action, masked_logits

    net = load_model("maskable_ppo", MODEL)
    sb3 = MaskablePPO.load(MODEL, device="cpu")
    masks = {tuple(o["action_mask"]) for o in observations}
    assert len(masks) >= 2                                  # some moves were masked
    for o in observations:
        batch = {"observation": o["observation"][None], "action_mask": o["action_mask"][None]}
        with torch.no_grad():
            t, _ = sb3.policy.obs_to_tensor(batch)
            ref = sb3.policy.get_distribution(t).distribution.logits[0].numpy().astype(np.float64)
        ref = np.where(o["action_mask"].astype(bool), ref, -np.inf)
        assert np.array_equal(masked_logits(net, o), ref)
        action, _ = sb3.predict({k: v for k, v in o.items()}, deterministic=True, action_masks=o["action_mask"])
        assert masked_action(net, o) == int(action)
    # a live SB3 model (training's evaluation) goes through the same network
    from agents.learned import as_network

    live = as_network(sb3)
    assert all(np.array_equal(masked_logits(live, o), masked_logits(net, o)) for o in observations[:6])


def _rewrite(src, dst, replace: dict) -> None:
    with zipfile.ZipFile(src) as z:
        items = {n: z.read(n) for n in z.namelist()}
    items.update(replace)
    with zipfile.ZipFile(dst, "w") as z:
        for n, data in items.items():
            z.writestr(n, data)


class _Boom:
    def __reduce__(self):
        return (os.system, ("echo pwned > boom.txt",))


def test_a_model_file_that_carries_code_is_refused_and_the_code_never_runs(tmp_path):
    # Breaks if policy.pth is unpickled with weights_only=False (the payload would write boom.txt).
    torch = pytest.importorskip("torch", reason="the rl extra (torch) is not installed")
    from agents.learned import load_model

    buf = io.BytesIO()
    torch.save({"action_net.weight": _Boom()}, buf)
    bad = tmp_path / "bad.zip"
    _rewrite(MODEL, bad, {"policy.pth": buf.getvalue()})
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        with pytest.raises(ValueError, match="not plain weights"):
            load_model("maskable_ppo", bad)
    finally:
        os.chdir(cwd)
    assert not (tmp_path / "boom.txt").exists()
    broken = tmp_path / "broken.zip"
    _rewrite(MODEL, broken, {"policy.pth": b"not a torch file"})
    with pytest.raises(ValueError, match="not plain weights"):
        load_model("maskable_ppo", broken)


def test_the_network_record_is_checked_and_a_wrong_kind_or_extractor_is_refused(tmp_path):
    pytest.importorskip("torch", reason="the rl extra (torch) is not installed")
    from agents.learned import load_model
    from agents.learned_file import network_record, read_meta, read_weights

    meta, weights = read_meta(LEGACY), read_weights(LEGACY)
    spec = network_record(LEGACY, meta, weights)             # derived: the v0-era file has no "network" entry
    assert spec == {"extractor": "channel", "window": 11, "summary": 16, "channels": 32, "features_dim": 128,
                    "n_mask": 3, "pi": [64], "activation": "tanh", "n_actions": 3,
                    "distribution": "maskable_categorical"}
    with pytest.raises(ValueError, match="trained with 'maskable_ppo'"):
        load_model("ppo", LEGACY)
    # a recorded network that does not fit the weights is refused by name
    wrong = tmp_path / "wrong.zip"
    _rewrite(LEGACY, wrong, {"channel_env.json": json.dumps({**meta, "network": {**spec, "pi": [32]}})})
    with pytest.raises(ValueError, match="do not fit the recorded network"):
        load_model("maskable_ppo", wrong)
    # another feature extractor (as SB3's readable policy_kwargs name it) cannot be rebuilt
    with zipfile.ZipFile(LEGACY) as z:
        data = json.loads(z.read("data"))
    data["policy_kwargs"]["features_extractor_class"] = "<class 'mypkg.Other'>"
    other = tmp_path / "other.zip"
    _rewrite(LEGACY, other, {"data": json.dumps(data)})
    with pytest.raises(ValueError, match="mypkg.Other"):
        load_model("maskable_ppo", other)


def test_a_model_saved_before_v1_reads_as_v0_and_runs_on_that_layout_only():
    # Breaks if a model file without 'observation' were read under the v1 default (its input size differs).
    pytest.importorskip("torch", reason="the rl extra (torch) is not installed")
    import channel_env
    from agents.learned import load_model, masked_action
    from agents.learned_file import read_meta

    assert read_meta(LEGACY)["env_config"]["observation"] == "v0"
    assert read_meta(MODEL)["env_config"]["observation"] == "v1"
    net = load_model("maskable_ppo", LEGACY)
    assert net.observation_size == 2652
    env = channel_env.parallel_env(scenario="test-straight", n_vehicles=2, estimator="cell_kalman", observation="v0")
    obs, _ = env.reset(seed=0)
    assert obs["usv_0"]["action_mask"][masked_action(net, obs["usv_0"])] == 1
