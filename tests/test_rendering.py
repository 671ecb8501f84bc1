"""Rendering: headless frames, map shapes, a finished mission, the render_mode guards, the GIF example."""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import pathlib

os.environ.setdefault("MPLBACKEND", "Agg")  # never a GUI backend in the tests

import numpy as np
import pytest

import channel_env
from channel_env.render_state import RenderState
from channel_env.rendering import Renderer
from tests.conftest import simulator

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _map(rows=15, cols=10, channel=(4, 5), rotation_deg=0.0, nan_corners=False):
    d = np.full((rows, cols), 12.0)
    d[:, list(channel)] = 23.0
    if nan_corners:
        d[0, 0] = d[0, -1] = d[-1, 0] = d[-1, -1] = np.nan
        d[1, 0] = d[-2, -1] = np.nan
    return channel_env.Bathymetry(d, cell_size_m=20.0, rotation_deg=rotation_deg, name="render-test")


def _env(bathy, **cfg):
    cfg.setdefault("estimator", "cell_kalman")
    cfg.setdefault("n_vehicles", 3)
    cfg.setdefault("render_mode", "rgb_array")
    return channel_env.parallel_env(scenario=bathy, **cfg)


def _play(env, seed=0, render_every=None, max_steps=10_000):
    """Random legal actions to the end; returns the frames rendered on the way (every N steps)."""
    obs, _ = env.reset(seed=seed)
    for i, a in enumerate(env.possible_agents):
        env.action_space(a).seed(seed + i)
    frames = []
    steps = 0
    while env.agents and steps < max_steps:
        acts = {a: env.action_space(a).sample(mask=obs[a]["action_mask"]) for a in env.agents}
        obs, *_ = env.step(acts)
        steps += 1
        if render_every and steps % render_every == 0:
            frames.append(env.render())
    return frames


def _check_frame(frame):
    assert isinstance(frame, np.ndarray)
    assert frame.dtype == np.uint8
    assert frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[0] > 100 and frame.shape[1] > 100
    assert frame.std() > 5  # not a blank canvas


def test_rgb_array_frame_changes_between_start_and_end():
    env = _env(_map())
    env.reset(seed=0)
    first = env.render()
    _check_frame(first)
    frames = _play(env, seed=0, render_every=10)
    last = env.render()
    _check_frame(last)
    assert all(f.shape == first.shape for f in frames)
    assert last.shape == first.shape
    assert (first != last).any(axis=2).mean() > 0.01
    env.close()


def test_figure_is_reused_and_rebuilt_for_a_new_map():
    env = _env(_map())
    env.reset(seed=0)
    env.render()
    fig = env._renderer.fig
    env.reset(seed=1)
    env.render()
    assert env._renderer.fig is fig
    env.close()
    assert env._renderer is None
    env.reset(seed=1)
    _check_frame(env.render())  # renders again after close()
    env.close()


def test_blitted_frame_equals_a_fresh_full_draw():
    env = _env(_map())
    env.reset(seed=2)
    env.render()
    _play(env, seed=2, render_every=3, max_steps=25)
    blitted = env.render()
    fresh = Renderer("rgb_array").render(env)
    assert blitted.shape == fresh.shape
    assert np.array_equal(blitted, fresh)
    env.close()


def test_the_renderer_draws_a_render_state_and_reads_nothing_else():
    # The env's frame is the drawing of the mission's RenderState; a fresh renderer given only the
    # state draws the same frame, and a state with another belief draws another one.
    env = _env(_map())
    _play(env, seed=4, max_steps=12)
    frame = env.render()
    state = RenderState.from_mission(simulator(env), 0, env.possible_agents)
    assert np.array_equal(Renderer("rgb_array").draw(state), frame)
    shallow = dataclasses.replace(state, belief_mean=np.zeros_like(state.belief_mean),
                                  belief_version=state.belief_version + 1)
    assert not np.array_equal(Renderer("rgb_array").draw(shallow), frame)
    moved = dataclasses.replace(state, channel=((0, 4), (1, 4)), valid=False)
    r = Renderer("rgb_array")
    r.draw(moved)
    assert "NOT valid" in r.title.get_text()
    assert np.allclose(r.channel_lines[0].get_xydata(), [[4, 0], [4, 1]])
    env.close()


@pytest.mark.parametrize("rows, cols, channel", [(6, 20, (9, 10)), (30, 6, (2, 3))])
def test_non_square_maps(rows, cols, channel):
    env = _env(_map(rows, cols, channel), n_vehicles=2)
    env.reset(seed=0)
    frame = env.render()
    _check_frame(frame)
    _play(env, seed=0, max_steps=15)
    assert env.render().shape == frame.shape
    env.close()


def test_tilted_map_plots_in_grid_frame():
    bathy = _map(12, 9, (4, 5), rotation_deg=20.0, nan_corners=True)
    env = _env(bathy)
    env.reset(seed=0)
    frame = env.render()
    _check_frame(frame)
    r = env._renderer
    # grid frame: the axes span the grid's columns and rows, row 0 at the top
    assert r.axes[0].get_xlim() == pytest.approx((-0.5, 8.5))
    assert r.axes[0].get_ylim() == pytest.approx((11.5, -0.5))
    # vehicles start on the start edge (row 0 or 1 here): plotted at their cell centres
    pos = r.dots[0].get_offsets()
    poses = np.array(env.unwrapped.episode_summary().poses)
    assert np.allclose(pos[:, 1], poses[:, 0])
    assert np.allclose(pos[:, 0], poses[:, 1])
    _play(env, seed=0, max_steps=20)
    _check_frame(env.render())
    env.close()


def test_finished_mission_with_found_channel():
    env = _env(_map(), render_vehicle=1)
    _play(env, seed=0)
    s = env.unwrapped.episode_summary()
    assert s.done and s.found and s.valid
    frame = env.render()
    _check_frame(frame)
    r = env._renderer
    xy = r.channel_lines[0].get_xydata()
    assert len(xy) == len(s.channel)
    assert np.allclose(xy[:, ::-1], np.asarray(s.channel, dtype=float))
    assert "usv_1" in r.axes[1].get_title()
    title = r.title.get_text()
    assert "found" in title and "valid" in title and "NOT" not in title
    assert f"v{env.unwrapped.onboard('usv_1').version}" in title
    env.close()


def test_links_drawn_only_in_range():
    env = _env(_map(), comms_range_m=1.0)  # vehicles start apart: no links
    env.reset(seed=0)
    env.render()
    assert len(env._renderer.links[0].get_segments()) == 0
    env.close()
    env = _env(_map())  # default range covers the map: every pair linked
    env.reset(seed=0)
    env.render()
    assert len(env._renderer.links[0].get_segments()) == 3
    env.close()


def test_render_without_mode_warns_and_returns_none():
    env = _env(_map(), render_mode=None)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_render_guards():
    with pytest.raises(ValueError, match="render_mode"):
        Renderer("ansi")
    with pytest.raises(ValueError, match="render_mode"):
        _env(_map(), render_mode="rgb")
    r = Renderer("human")  # constructing opens no window
    assert r.fig is None
    r.close()
    env = _env(_map())
    with pytest.raises(RuntimeError, match="reset"):
        env.render()


def _load_example():
    path = ROOT / "examples" / "mission_gif.py"
    spec = importlib.util.spec_from_file_location("mission_gif_example", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_gif_example_end_to_end(tmp_path, capsys):
    from PIL import Image

    mod = _load_example()
    out = tmp_path / "mission.gif"
    rc = mod.main(["--out", str(out), "--every", "4", "--max-frames", "5", "--vehicles", "2", "--seed", "1"])
    assert rc == 0
    printed = capsys.readouterr().out
    # the frame cap thins the frames, it does not cut the mission short: it ran to the channel
    assert "wrote" in printed and "channel found: True, valid: True" in printed
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert 3 <= im.n_frames <= 5
        assert im.size[0] > 100 and im.size[1] > 100


def test_human_mode_draws_a_pyplot_figure_at_the_env_frame_rate(monkeypatch):
    # "human" (Gymnasium's convention): reset() and step() draw into a pyplot figure (a window on a GUI
    # backend; Agg here), pausing 1 / render_fps s per frame; render() returns None; close() closes the
    # figure. Breaks if human mode returns frames, never draws, ignores render_fps or leaks the figure.
    import matplotlib.pyplot as plt

    pauses = []
    monkeypatch.setattr(plt, "pause", lambda s: pauses.append(s))
    env = _env(_map(), render_mode="human")
    before = set(plt.get_fignums())
    env.reset(seed=0)
    fig = env.unwrapped._renderer.fig
    assert fig.number in set(plt.get_fignums()) - before
    env.step(dict.fromkeys(env.agents, 1))
    assert env.render() is None and env.unwrapped._renderer.fig is fig  # the same window, updated
    assert pauses == [pytest.approx(1 / env.metadata["render_fps"])] * 3  # reset, step, render
    env.close()
    assert fig.number not in plt.get_fignums()
