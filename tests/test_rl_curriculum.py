"""``python -m baselines.rl.curriculum``: stages chained through ``--init-model``, one command end to end."""

from __future__ import annotations

import json
import os

import pytest

from baselines.rl.curriculum import STAGES, stage_commands


def _arg(argv, flag):
    return argv[argv.index(flag) + 1]


def test_stages_chain_each_from_the_previous_model(tmp_path):
    cmds = stage_commands(str(tmp_path), seed=7, eval_maps=["random:4000"], scale=0.5)
    assert [name for name, _ in cmds] == [s[0] for s in STAGES]
    assert "--init-model" not in cmds[0][1]                         # the first stage starts from scratch
    for (prev, _), (_, argv) in zip(cmds, cmds[1:]):
        assert _arg(argv, "--init-model") == os.path.join(str(tmp_path), prev, "model.zip")
    for (name, argv), (_, _, steps) in zip(cmds, STAGES):
        assert _arg(argv, "--out") == os.path.join(str(tmp_path), name)
        assert int(_arg(argv, "--timesteps")) == steps // 2
        assert _arg(argv, "--seed") == "7"
    assert _arg(cmds[-1][1], "--eval-maps") == "random:4000"
    for _, a in cmds[:-1]:                                          # earlier stages: no evaluation
        after = a[a.index("--eval-maps") + 1:]
        assert not after or after[0].startswith("--")
    assert [_arg(a, "--vehicles") for _, a in cmds] == ["1", "1", "3"]


def test_bad_scale_is_refused(tmp_path):
    with pytest.raises(ValueError, match="scale"):
        stage_commands(str(tmp_path), scale=0)


def test_one_command_trains_every_stage(tmp_path):
    pytest.importorskip("sb3_contrib", reason="the rl extra (sb3-contrib) is not installed")
    from agents.learned_file import read_meta
    from baselines.rl.curriculum import main

    out = tmp_path / "curr"
    assert main(["--out", str(out), "--scale", "0.0001", "--eval-maps", "none"]) == 0
    with open(out / "curriculum.json") as f:
        stages = json.load(f)["stages"]
    assert [s["stage"] for s in stages] == [s[0] for s in STAGES]
    final = read_meta(str(out / "model.zip"))
    assert final["train"]["vehicles"] == 3 and final["train"]["maps"] == ["random"]
    assert final["env_config"]["estimator"] == "cell_kalman"
    assert final["train"]["init_model"].endswith(os.path.join("random1", "model.zip"))
    assert read_meta(str(out / "random1" / "model.zip"))["train"]["init_model"].endswith(
        os.path.join("small1", "model.zip"))
