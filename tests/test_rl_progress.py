"""What ``channel-train`` says while it runs (``baselines.rl.progress``) and the learning curve's empty panel.

The display and the summary need nothing; the short CLI run skips without torch / Stable-Baselines3.
"""

from __future__ import annotations

import io

import pytest

from baselines.rl.progress import TrainProgress, rollout_note, rollout_steps, summary


def test_timesteps_round_up_to_whole_rollouts_and_the_note_says_why():
    assert rollout_steps(2000, 512, 3) == 3072                  # the README's case: 2 rollouts of 512 x 3
    assert rollout_steps(1536, 512, 3) == 1536 and rollout_steps(1537, 512, 3) == 3072
    note = rollout_note(2000, 512, 3, vehicles=3, copies=1)
    assert "--timesteps 2,000 runs 3,072 agent-steps" in note and "n_steps 512 x 3 sub-environments" in note
    assert "(3 vehicles x 1 env copy) = 1,536" in note
    assert rollout_note(3072, 512, 3, vehicles=3, copies=1) is None


def test_plain_progress_lines_carry_steps_episodes_found_rate_and_eta():
    now = [0.0]
    out = io.StringIO()
    p = TrainProgress(400, stream=out, every_s=30.0, bar=False, clock=lambda: now[0])
    p.episode(True)
    p.episode(False)
    p.episode(True)
    now[0] = 10.0
    p.update(100)
    assert out.getvalue() == ""                                 # not yet 30 s since the start
    now[0] = 40.0
    p.update(200)                                               # 200 of 400 in 40 s: 40 s left
    line = out.getvalue().strip()
    assert line == ("channel-train: 200/400 agent-steps (50 %), 3 episodes, found 67 %, 40 s elapsed, "
                    "ETA 40 s")
    now[0] = 50.0
    p.update(300)                                               # 10 s after the last line: silent
    assert out.getvalue().count("\n") == 1
    p.close()                                                   # the closing line, always
    assert out.getvalue().strip().splitlines()[-1].startswith("channel-train: 300/400 agent-steps (75 %)")
    p.close()                                                   # once (Ctrl-C closes it too)
    assert out.getvalue().count("\n") == 2
    assert TrainProgress(10, stream=io.StringIO(), bar=False).line().endswith("found -, 0 s elapsed, ETA -")


def test_the_summary_names_the_held_out_result():
    rows = [{"found": True, "valid": True, "timed_out": False, "mission_time_s": 1000.0},
            {"found": True, "valid": False, "timed_out": False, "mission_time_s": 2000.0},
            {"found": False, "valid": False, "timed_out": True, "mission_time_s": 8000.0}]
    s = summary(wall_s=125.0, steps=3072, episodes=4, found=1, eval_rows=rows, max_time_s=8000.0)
    assert s == ("channel-train: done in 2 min 05 s; 3,072 PPO agent-steps, 4 training episodes (1 found the "
                 "channel); held-out maps: found 1/3, mean mission time 3,667 s (1 timed out, counted at the "
                 "8,000 s limit)")
    assert summary(wall_s=5, steps=0, episodes=0, found=0, eval_rows=[], max_time_s=1.0).endswith(
        "no held-out evaluation (--eval-maps none)")


def test_an_empty_training_episodes_panel_says_why():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from baselines.rl.training import _plot_training_episodes

    fig, ax = plt.subplots()
    note = _plot_training_episodes(ax, [], 3072)
    assert "no training episode ended in the 3,072 agent-steps" in note
    assert [t.get_text() for t in ax.texts] == [note]
    assert _plot_training_episodes(ax, [{"timesteps": "10", "mission_time_s": "50"}], 3072) is None
    plt.close(fig)


def test_a_short_channel_train_run_says_the_rounding_shows_progress_and_sums_up(tmp_path, capsys):
    pytest.importorskip("stable_baselines3", reason="the rl extra (stable-baselines3) is not installed")
    pytest.importorskip("sb3_contrib", reason="the rl extra (sb3-contrib) is not installed")
    from baselines.train import main

    code = main(["--maps", "test-straight", "--eval-maps", "test-straight", "--vehicles", "1", "--timesteps", "100",
                 "--n-steps", "64", "--env", "estimator=cell_kalman", "--env", "max_time_s=300",
                 "--no-tensorboard", "--out", str(tmp_path / "run")])
    assert code == 0
    cap = capsys.readouterr()
    assert "--timesteps 100 runs 128 agent-steps" in cap.out and "n_steps 64 x 1 sub-environments" in cap.out
    assert "128/128" in cap.err          # the display's closing state (a tqdm bar or the plain line)
    done = [ln for ln in cap.out.splitlines() if ln.startswith("channel-train: done in")]
    assert len(done) == 1 and "128 PPO agent-steps" in done[0] and "held-out maps: found " in done[0]
