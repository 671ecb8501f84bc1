"""``ucb`` and ``mvi``: the paper's myopic MDP baselines as decentralized vehicle policies.

Each vehicle replans at every cell (every :meth:`act` call) from its own pose (``ctx.pose()``) and
its own onboard belief (``ctx.view.mean``, ``ctx.view.var``): the rewards of all cells are computed
from the belief (once per belief version for MVI, once per planning round for UCB, whose
``beta_t`` grows with the round), then :class:`agents.mdp.MyopicMDP` plans over the states reachable
within ``depth`` moves (cached per root state) and returns the move. Nothing else is read: no
radio, no teammates, no ground truth.

Options (keyword arguments of ``run_episode`` / ``make_team``)
--------------------------------------------------------------
Both: ``depth`` (6), ``gamma`` (0.9), ``epsilon`` (0.1), ``max_sweeps`` (50), ``choose``
(``"reward"``: the implementation's next cell = the child with the highest reward, default;
``"utility"``: argmax of expected utility), ``run_vi`` (False: with ``choose="reward"`` the value
iteration, whose result that choice ignores, is skipped; True runs it as the implementation did, the same
moves at its cost), ``var_scale`` (``"auto"``: the scale that keeps the
paper's balance for the vehicle's own estimator, :func:`agents.rewards.balanced_var_scale` of
``ctx.view.unmeasured_var``: 10000 for Fast GPR's authors' ``combine="mean"``, 400 for ``exact_gp`` and
Fast GPR's default; or a number, e.g. 10000 for
the implementation's factor on any estimator), ``form
(``"implementation"`` default | ``"textbook"``; see :mod:`agents.rewards`).
``ucb`` only: ``delta`` (0.1). ``mvi`` only: ``n_samples`` (M = 20), ``noise`` (1.0).

Ties between equally rewarded moves (common on an unmeasured map) are broken with ``ctx.rng``.

Move models: the MDP plans heading-constrained moves (the paper's planner model). On a waypoint
vehicle (config ``move_model="waypoint"``) the planned move is sent as the waypoint of the same
neighbouring cell.
"""

from __future__ import annotations

import numpy as np

from agents.base import VehiclePolicy
from agents.mdp import MyopicMDP
from agents.rewards import FORMS, balanced_var_scale, mvi_reward, ucb_reward
from channel_env.kinematics import make_moves


class _MDPPolicy(VehiclePolicy):
    name = "mdp"
    reads_observation = False
    state_attrs = ("round",)      # a restart resumes UCB's beta_t (the rewards are recomputed)

    def __init__(self, ctx, *, depth: int = 6, gamma: float = 0.9, epsilon: float = 0.1, max_sweeps: int = 50,
                 choose: str = "reward", run_vi: bool = False, var_scale="auto", form: str = "implementation",
                 **options):
        extra = self._take_options(options)
        super().__init__(ctx, **options)
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        self.form = form
        if isinstance(var_scale, str):
            if var_scale != "auto":
                raise ValueError(f"var_scale must be 'auto' or a positive number, got {var_scale!r}")
            self.var_scale = balanced_var_scale(ctx.view.unmeasured_var)
        else:
            self.var_scale = float(var_scale)
            if not (np.isfinite(self.var_scale) and self.var_scale > 0):
                raise ValueError(f"var_scale must be 'auto' or a positive number, got {var_scale!r}")
        self.opts = extra
        self.waypoint = getattr(ctx.moves, "model", "heading") == "waypoint"
        self.plan_moves = make_moves(ctx.geometry.navigable, "heading") if self.waypoint else ctx.moves
        self.mdp = MyopicMDP(self.plan_moves, depth=depth, gamma=gamma, epsilon=epsilon, max_sweeps=max_sweeps,
                             choose=choose, run_vi=run_vi)
        self.nav = np.asarray(ctx.geometry.navigable, dtype=bool).ravel()
        self.n_cells = int(self.nav.sum())
        self.round = 0
        self._key = None
        self._reward = None

    def _take_options(self, options: dict) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self._key = self._reward = None

    def _compute(self, mean, var) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _reward_key(self):
        return self.ctx.view.version

    def cell_rewards(self) -> np.ndarray:
        """Rewards of every flat cell from the own belief (-inf off the navigable area)."""
        key = self._reward_key()
        if key != self._key or self._reward is None:
            v = self.ctx.view
            mean = np.where(self.nav, np.asarray(v.mean, dtype=float).ravel(), np.nan)
            var = np.where(self.nav, np.asarray(v.var, dtype=float).ravel(), np.nan)
            self._reward = self._compute(mean, var)
            self._key = key
        return self._reward

    def act(self, obs, t):
        self.round += 1
        r, c, h = self.ctx.pose()
        a = self.mdp.plan(r, c, h, self.cell_rewards(), rng=self.ctx.rng)
        if self.waypoint:  # the planned heading-constrained move, sent as a waypoint to the same cell
            a = int(self.plan_moves.next_heading[r, c, h, a])
        mask = obs["action_mask"]
        if not mask[a]:  # belt and braces: the pose is the vehicle's own, the table the env's rule
            a = self.ctx.moves.nearest_legal(r, c, h, a) if self.ctx.moves.mask[r, c, h].any() else 1
            if not mask[a]:
                a = int(np.flatnonzero(mask)[0])
        return int(a)


class UCBPolicy(_MDPPolicy):
    """Myopic MDP with the GP-UCB reward."""

    name = "ucb"

    def _take_options(self, options):
        self.delta = float(options.pop("delta", 0.1))
        return {"delta": self.delta}

    def _reward_key(self):
        return (self.ctx.view.version, self.round)

    def _compute(self, mean, var):
        return ucb_reward(mean, var, max(self.round, 1), delta=self.delta, form=self.form,
                          var_scale=self.var_scale, n_cells=self.n_cells)


class MVIPolicy(_MDPPolicy):
    """Myopic MDP with the max-value information reward."""

    name = "mvi"

    def _take_options(self, options):
        self.n_samples = int(options.pop("n_samples", 20))
        self.noise = float(options.pop("noise", 1.0))
        return {"n_samples": self.n_samples, "noise": self.noise}

    def _compute(self, mean, var):
        return mvi_reward(mean, var, m=self.n_samples, form=self.form, var_scale=self.var_scale,
                          noise=self.noise)
