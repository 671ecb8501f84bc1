"""Write an animated GIF of one channel-search mission with random legal actions.

    python examples/mission_gif.py --scenario test-straight --vehicles 3 --out mission.gif --every 2

Each frame is ``env.render()`` in ``rgb_array`` mode (truth, one vehicle's belief mean and variance,
tracks, radio links, the found channel). The GIF always runs to the end of the mission: when it would
pass ``--max-frames``, every other frame is dropped and the rest of the mission rendered half as
often. Needs pillow: ``pip install "channel-env[gif]"``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import channel_env

DEFAULT_SCENARIO = "test-straight"


def fallback_map() -> channel_env.Bathymetry:
    """A small map (15 x 10 cells of 20 m, 12 ft deep, a 2-column 23 ft channel) for when the
    scenario registry lacks the default."""
    d = np.full((15, 10), 12.0)
    d[:, 4:6] = 23.0
    return channel_env.Bathymetry(d, cell_size_m=20.0, name="gif-straight")


def resolve_scenario(name: str):
    """The scenario to pass to ``parallel_env``: the name when the registry knows it, else the small
    fallback map for the default name."""
    try:
        known = list(channel_env.scenarios())
    except (ImportError, AttributeError):
        known = []
    if name in known or name == "random" or name.startswith("random:"):
        return name
    if name == DEFAULT_SCENARIO:
        return fallback_map()
    raise SystemExit(f"unknown scenario {name!r}; known: {known or '(no scenario registry)'}")


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, help="scenario name (default %(default)s)")
    p.add_argument("--vehicles", type=int, default=3, help="number of vehicles (default %(default)s)")
    p.add_argument("--estimator", default="cell_kalman", help="onboard estimator (default %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="reset and action seed (default %(default)s)")
    p.add_argument("--out", default="mission.gif", help="output GIF path (default %(default)s)")
    p.add_argument("--every", type=int, default=1, help="render every N env steps (default %(default)s)")
    p.add_argument("--max-frames", type=int, default=400,
                   help="at most this many frames; past it every other frame is dropped and the rest rendered "
                        "half as often, so the GIF still runs to the end of the mission (default %(default)s)")
    p.add_argument("--fps", type=float, default=8.0, help="GIF frame rate (default %(default)s)")
    p.add_argument("--render-vehicle", type=int, default=0, help="whose belief to show (default %(default)s)")
    a = p.parse_args(argv)
    if a.every < 1:
        p.error("--every must be >= 1")
    if a.max_frames < 2:
        p.error("--max-frames must be >= 2 (the first and the last frame)")
    if a.fps <= 0:
        p.error("--fps must be > 0")
    return a


def run_mission(args) -> tuple[list[np.ndarray], dict]:
    """Run the mission to its end; return at most ``args.max_frames`` frames (the first and the last
    among them, evenly spaced in steps) and the final infos of one agent."""
    env = channel_env.parallel_env(scenario=resolve_scenario(args.scenario), n_vehicles=args.vehicles,
                                   estimator=args.estimator, render_mode="rgb_array",
                                   render_vehicle=args.render_vehicle)
    obs, infos = env.reset(seed=args.seed)
    for i, a in enumerate(env.possible_agents):
        env.action_space(a).seed(args.seed + i)
    frames = [env.render()]
    final = {}
    step, every = 0, args.every
    try:
        while env.agents:
            actions = {a: env.action_space(a).sample(mask=obs[a]["action_mask"]) for a in env.agents}
            obs, _rewards, _terms, _truncs, infos = env.step(actions)
            step += 1
            if infos:
                final = next(iter(infos.values()))
            if step % every == 0 or not env.agents:
                frames.append(env.render())
                if len(frames) > args.max_frames and env.agents:
                    frames, every = frames[::2], every * 2  # frame k was step k * every
    finally:
        env.close()
    if len(frames) > args.max_frames:  # the last frame, off the step grid, pushed it over
        frames = frames[:-1][::2] + frames[-1:]
    return frames, final


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        from PIL import Image
    except ImportError:
        print('mission_gif.py needs pillow: pip install "channel-env[gif]"', file=sys.stderr)
        return 1
    frames, final = run_mission(args)
    # One shared palette (from the first, middle and last frames), no dithering: small and fast.
    sample = np.concatenate([frames[0], frames[len(frames) // 2], frames[-1]], axis=0)
    palette = Image.fromarray(sample).quantize(colors=128)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    duration = int(round(1000.0 / args.fps))
    durations = [duration] * len(images)
    durations[-1] = max(duration, 2000)  # hold the last frame
    images[0].save(args.out, save_all=True, append_images=images[1:], duration=durations, loop=0)
    found = final.get("found")
    summary = f"mission time {final.get('mission_time_s', float('nan')):.1f} s"
    if found is not None:
        summary += f", channel found: {bool(found)}, valid: {bool(final.get('valid'))}"
    print(f"wrote {args.out}: {len(images)} frames ({images[0].width} x {images[0].height}); {summary}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
