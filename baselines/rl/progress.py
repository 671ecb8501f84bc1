"""What ``channel-train`` says while it runs: the PPO step budget, a progress display and the end summary.

:func:`rollout_steps` is the number of agent-steps PPO really runs: Stable-Baselines3 collects whole
rollouts of ``n_steps`` x (sub-environments) agent-steps, so a ``--timesteps`` that is not a multiple
is rounded up (``--timesteps 2000`` with 3 vehicles runs 2 x 512 x 3 = 3,072); :func:`rollout_note`
says so, with the reason. :class:`TrainProgress` shows agent-steps, finished training episodes, the
share of them that found the channel (a true one) and the ETA: a tqdm bar when tqdm is installed (the
``progress`` extra), else one plain line on stderr every ``every_s`` seconds. :func:`summary` is the
closing line: steps, episodes and the held-out evaluation of the final model (found, mean mission time).

Arguments of :class:`TrainProgress`: ``total`` (agent-steps), ``stream`` (default stderr), ``every_s``
(plain lines; default 30), ``bar`` (``None``: tqdm if installed; ``False``: plain lines), ``clock``.
"""

from __future__ import annotations

import math
import sys
import time


def rollout_steps(requested: int, n_steps: int, n_envs: int) -> int:
    """The agent-steps ``model.learn(requested)`` runs: whole rollouts of ``n_steps * n_envs``."""
    per = int(n_steps) * int(n_envs)
    return int(math.ceil(int(requested) / per)) * per if requested > 0 else 0


def rollout_note(requested: int, n_steps: int, n_envs: int, vehicles: int, copies: int) -> str | None:
    """The sentence saying that PPO runs more agent-steps than asked, and why; None when it does not."""
    done = rollout_steps(requested, n_steps, n_envs)
    if done == requested:
        return None
    per = int(n_steps) * int(n_envs)
    return (f"PPO: --timesteps {requested:,} runs {done:,} agent-steps: Stable-Baselines3 collects whole rollouts "
            f"of n_steps {n_steps} x {n_envs} sub-environments ({vehicles} vehicle{'s' if vehicles != 1 else ''} x {copies} env "
            f"cop{'y' if copies == 1 else 'ies'}) = {per:,} agent-steps, {done // per} of them")


def _duration(s: float) -> str:
    s = max(0, int(round(s)))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class TrainProgress:
    """See the module docstring."""

    def __init__(self, total: int, *, stream=None, every_s: float = 30.0, bar: bool | None = None,
                 clock=time.monotonic):
        self.total, self.stream, self.every_s, self.clock = int(total), stream or sys.stderr, float(every_s), clock
        self.steps = self.episodes = self.found = 0
        self.t0 = self.last_line = clock()
        self.bar, self.closed = None, False
        if bar is not False:
            try:
                from tqdm import tqdm
            except ImportError:
                tqdm = None
            if tqdm is not None:
                self.bar = tqdm(total=self.total, unit="step", smoothing=0.05, file=self.stream)
            elif bar:
                raise ImportError('the progress bar needs tqdm: pip install "channel-env[progress]"')

    def episode(self, found: bool) -> None:
        """One training episode finished (``found``: it found a true channel)."""
        self.episodes += 1
        self.found += bool(found)

    def found_text(self) -> str:
        return f"found {100.0 * self.found / self.episodes:.0f} %" if self.episodes else "found -"

    def eta_s(self) -> float | None:
        """Seconds left at the mean rate so far (None before the first step)."""
        elapsed = self.clock() - self.t0
        if self.steps <= 0 or elapsed <= 0:
            return None
        return max(0.0, (self.total - self.steps) * elapsed / self.steps)

    def line(self) -> str:
        eta = self.eta_s()
        pct = 100.0 * self.steps / self.total if self.total else 100.0
        return (f"channel-train: {self.steps:,}/{self.total:,} agent-steps ({pct:.0f} %), {self.episodes} episodes, "
                f"{self.found_text()}, {_duration(self.clock() - self.t0)} elapsed, "
                f"ETA {'-' if eta is None else _duration(eta)}")

    def update(self, steps: int) -> None:
        """``steps`` agent-steps done so far."""
        self.steps = int(steps)
        if self.bar is not None:
            self.bar.set_postfix_str(f"{self.episodes} episodes, {self.found_text()}", refresh=False)
            self.bar.update(self.steps - self.bar.n)
        elif self.clock() - self.last_line >= self.every_s:
            print(self.line(), file=self.stream, flush=True)
            self.last_line = self.clock()

    def close(self) -> None:
        """End the display (the plain form prints its last line); a second call does nothing."""
        if self.closed:
            return
        self.closed = True
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        else:
            print(self.line(), file=self.stream, flush=True)


def summary(*, wall_s: float, steps: int, episodes: int, found: int, eval_rows, max_time_s: float) -> str:
    """The closing line: what ran, and how the final model did on the held-out maps."""
    parts = [f"channel-train: done in {_duration(wall_s)}"]
    if steps:
        parts.append(f"{steps:,} PPO agent-steps, {episodes} training episodes"
                     + (f" ({found} found the channel)" if episodes else ""))
    rows = list(eval_rows or [])
    if rows:
        ok = sum(bool(r["found"] and r["valid"]) for r in rows)
        tout = sum(bool(r["timed_out"]) for r in rows)
        mean = sum(float(r["mission_time_s"]) for r in rows) / len(rows)
        parts.append(f"held-out maps: found {ok}/{len(rows)}, mean mission time {mean:,.0f} s"
                     + (f" ({tout} timed out, counted at the {max_time_s:,.0f} s limit)" if tout else ""))
    else:
        parts.append("no held-out evaluation (--eval-maps none)")
    return "; ".join(parts)
