"""The paper's myopic MDP planner, vectorized over the states reachable from the vehicle.

State = ``(cell, heading)``; actions 0 ahead-left, 1 ahead, 2 ahead-right (the env's); the children
of a state are the three cells of :class:`~channel_env.kinematics.MoveTable` (``outcome`` slot ``o``
= the move of action ``o``; under a forced turn only slot 1, the forced child). The planner builds
the graph of the states reachable within ``depth`` moves of the root (one node per distinct
``(cell, heading)``, with its smallest depth); a state at depth ``depth`` is a leaf (U = R).

Transition model: the env's actuation noise, :data:`channel_env.kinematics.ACTUATION_PROBS`
(algorithms.md, "Baselines"; 0.818 / 0.091 keeping the heading, 0.7 / 0.2 / 0.1 changing it),
renormalised over the valid children; at a forced turn only the forced child (probability 1).
The children are :attr:`channel_env.routes.RouteGraph.child` (the one state graph).

Value iteration: ``U(s) = R(s) + gamma max_a sum_o P(o|s,a) U(child(s,o))`` (leaves: ``U = R``),
Jacobi sweeps from ``U = 0``, stopped when the largest change of a sweep is below ``epsilon`` or
after ``max_sweeps`` sweeps.

Choice of the next move (``choose``): ``"reward"`` (default, the implementation's quirk): the legal
action whose intended child has the highest reward; ``"utility"`` (the paper's formula):
``argmax_a sum_o P(o|s,a) U(child)``. Near-ties (relative 1e-9) are broken with the caller's rng.

Pure functions for tests: :func:`transition_probs`, :func:`value_iteration`. :func:`state_graph`
gives the whole map's child table (flat state id = ``flat_cell * 8 + heading``); :class:`MyopicMDP`
caches one reachable-state graph per root state and plans on a reward vector over cells.

Options of :class:`MyopicMDP`: ``depth`` (6), ``gamma`` (0.9), ``epsilon`` (0.1), ``max_sweeps``
(50), ``choose`` (``"reward"`` | ``"utility"``), ``run_vi`` (True: with ``choose="reward"`` value
iteration still runs, as in the implementation, though its result does not change the move; False
skips it: the same moves, faster).
"""

from __future__ import annotations

import collections

import weakref

import numpy as np

from channel_env.kinematics import ACTUATION_PROBS, outcome_probs
from channel_env.routes import RouteGraph

CHOICES = ("reward", "utility")
_GRAPHS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def transition_probs(mask, forced: bool = False) -> np.ndarray:
    """``(3, 3)`` array ``P[action, outcome_slot]`` for a state with legal-move mask ``mask``.

    The env's actuation noise (:func:`channel_env.kinematics.outcome_probs`): rows of illegal actions
    are zero; each legal row sums to 1; ``forced``: only action 1, whose single child has probability 1.
    """
    return outcome_probs(mask, forced)


def state_graph(moves):
    """Whole-map tables for a MoveTable (cached): ``(child, probs)``.

    ``child``: int64 ``(rows*cols*8, 3)``: flat state id of the child in each outcome slot, -1 where
    none (:attr:`channel_env.routes.RouteGraph.child`). ``probs``: ``(rows*cols*8, 3, 3)``:
    :func:`transition_probs` of every state.
    """
    got = _GRAPHS.get(moves)
    if got is not None:
        return got
    child = RouteGraph.for_moves(moves).child
    mask = moves.mask.astype(float).reshape(-1, 3)
    forced = moves.forced.reshape(-1)
    p = ACTUATION_PROBS[None, :, :] * mask[:, None, :]
    s = p.sum(axis=2, keepdims=True)
    p = np.divide(p, s, out=np.zeros_like(p), where=s > 0)
    p *= mask[:, :, None]
    p[forced] = 0.0
    p[forced, 1, 1] = 1.0
    p.flags.writeable = False
    _GRAPHS[moves] = (child, p)
    return child, p


def value_iteration(reward, children, probs, terminal=None, *, gamma: float = 0.9, epsilon: float = 0.1,
                    max_sweeps: int = 50):
    """Value iteration on given arrays; returns ``(U, sweeps)``.

    ``reward`` ``(S,)``; ``children`` int ``(S, 3)`` (local state index per outcome slot, -1 none);
    ``probs`` ``(S, 3, 3)`` ``P[s, action, slot]`` (zero rows = illegal actions); ``terminal`` bool
    ``(S,)`` (leaves, ``U = R``; default: states without a legal action).
    """
    ch, p, bias = _prepare(children, probs, terminal)
    return _sweeps(np.asarray(reward, dtype=float), ch, p, bias, gamma, epsilon, max_sweeps)


def _prepare(children, probs, terminal=None):
    """Arrays for :func:`_sweeps`: children with -1 -> S (a zero pad), probs with leaf rows zeroed,
    an additive action bias (0 legal, -inf illegal; a leaf keeps one zero action so ``U = R``)."""
    children = np.asarray(children, dtype=np.int64)
    probs = np.array(probs, dtype=float)
    n = len(children)
    legal = probs.sum(axis=2) > 0
    term = ~legal.any(axis=1)
    if terminal is not None:
        term |= np.asarray(terminal, dtype=bool)
    probs[term] = 0.0
    legal[term] = False
    legal[term, 1] = True
    bias = np.where(legal, 0.0, -np.inf)
    ch = np.where(children >= 0, children, n)
    return ch, probs, bias


def _sweeps(reward, ch, probs, bias, gamma, epsilon, max_sweeps):
    """Jacobi sweeps from U = 0 until the largest change is below ``epsilon`` (or ``max_sweeps``)."""
    n = len(reward)
    u = np.zeros(n + 1)
    sweeps = 0
    for sweeps in range(1, int(max_sweeps) + 1):
        q = np.einsum("sao,so->sa", probs, u[ch]) + bias
        new = reward + gamma * q.max(axis=1)
        delta = float(np.abs(new - u[:n]).max()) if n else 0.0
        u[:n] = new
        if delta < epsilon:
            break
    return u[:n].copy(), sweeps


class _Tree:
    """The reachable-state graph of one root: local arrays for :func:`value_iteration`."""

    __slots__ = ("states", "cells", "children", "probs", "terminal", "root_children", "vi", "nbytes")

    def __init__(self, root: int, child: np.ndarray, probs: np.ndarray, depth: int):
        levels = [np.array([root], dtype=np.int64)]
        seen = levels[0]
        for _ in range(depth):
            nxt = np.unique(child[levels[-1]].ravel())
            nxt = np.setdiff1d(nxt[nxt >= 0], seen, assume_unique=True)
            if not nxt.size:
                break
            levels.append(nxt)
            seen = np.union1d(seen, nxt)
        states = np.concatenate(levels)
        depth_of = np.concatenate([np.full(len(v), k) for k, v in enumerate(levels)])
        order = np.argsort(states)
        sorted_states = states[order]
        ch = child[states]
        where = np.clip(np.searchsorted(sorted_states, ch), 0, len(states) - 1)
        found = (ch >= 0) & (sorted_states[where] == ch)
        loc = np.where(found, order[where], -1)
        terminal = depth_of >= depth
        loc[terminal] = -1
        self.states = states
        self.cells = states // 8
        self.children = loc
        self.probs = probs[states]
        self.terminal = terminal
        self.root_children = loc[0]
        self.vi = _prepare(loc, self.probs, terminal)
        parts = [states, self.cells, loc, self.probs, terminal]
        parts += list(self.vi) if isinstance(self.vi, (tuple, list)) else [self.vi]
        self.nbytes = int(sum(getattr(a, "nbytes", 0) for a in parts))


class MyopicMDP:
    """Planner over a MoveTable: :meth:`plan` returns the action for a root pose and cell rewards."""

    #: The look-ahead trees kept (bytes; one per root pose, rebuilt the same when evicted): a survey of a
    #: 100,000-cell map visits new poses all mission long, and every tree kept grew the process by
    #: hundreds of MiB over an 8,000 s PBACS mission (its vehicles survey with UCB between paths).
    TREE_BYTES = 32 * 2 ** 20

    def __init__(self, moves, *, depth: int = 6, gamma: float = 0.9, epsilon: float = 0.1,
                 max_sweeps: int = 50, choose: str = "reward", run_vi: bool = True):
        if choose not in CHOICES:
            raise ValueError(f"choose must be one of {CHOICES}, got {choose!r}")
        if int(depth) < 1:
            raise ValueError(f"depth must be >= 1, got {depth}")
        self.moves = moves
        self.depth, self.gamma, self.epsilon = int(depth), float(gamma), float(epsilon)
        self.max_sweeps, self.choose = int(max_sweeps), choose
        self.run_vi = bool(run_vi)
        self.child, self.probs = state_graph(moves)
        self.cols = moves.shape[1]
        self._trees: collections.OrderedDict = collections.OrderedDict()  # root -> _Tree, least recent first
        self._tree_bytes = 0
        self.last_sweeps = 0

    def tree(self, row: int, col: int, heading: int) -> _Tree:
        root = (int(row) * self.cols + int(col)) * 8 + int(heading)
        t = self._trees.get(root)
        if t is not None:
            self._trees.move_to_end(root)
            return t
        t = self._trees[root] = _Tree(root, self.child, self.probs, self.depth)
        self._tree_bytes += t.nbytes
        while self._tree_bytes > self.TREE_BYTES and len(self._trees) > 1:  # the least recently used first
            self._tree_bytes -= self._trees.popitem(last=False)[1].nbytes
        return t

    def plan(self, row: int, col: int, heading: int, cell_reward: np.ndarray, rng=None) -> int:
        """The next action at ``(row, col, heading)`` for rewards over flat cells."""
        if self.choose == "reward" and not self.run_vi:   # the root's children alone: no reachable-state graph
            root = (int(row) * self.cols + int(col)) * 8 + int(heading)
            r = np.asarray(cell_reward, dtype=float).ravel()
            legal = self.probs[root].sum(axis=1) > 0
            kids = self.child[root]
            score = np.full(3, -np.inf)
            for a in np.flatnonzero(legal):  # a forced turn's single child sits in slot 1
                score[a] = r[kids[a] // 8]
            self.last_sweeps = 0
            return _argmax(score, rng)
        t = self.tree(row, col, heading)
        r = np.asarray(cell_reward, dtype=float).ravel()[t.cells]
        legal = t.probs[0].sum(axis=1) > 0
        kids = t.root_children
        if self.choose == "reward":
            score = np.full(3, -np.inf)
            for a in np.flatnonzero(legal):  # a forced turn's single child sits in slot 1
                score[a] = r[kids[a]]
            self.last_sweeps = 0
            if self.run_vi:  # the implementation runs value iteration, then ignores U
                _, self.last_sweeps = _sweeps(r, *t.vi, self.gamma, self.epsilon, self.max_sweeps)
        else:
            u, self.last_sweeps = _sweeps(r, *t.vi, self.gamma, self.epsilon, self.max_sweeps)
            uc = np.where(kids >= 0, u[np.where(kids >= 0, kids, 0)], 0.0)
            score = np.where(legal, t.probs[0] @ uc, -np.inf)
        return _argmax(score, rng)


def _argmax(score: np.ndarray, rng=None) -> int:
    best = float(np.max(score))
    tol = 1e-9 * max(1.0, abs(best)) if np.isfinite(best) else 0.0
    ties = np.flatnonzero(score >= best - tol)
    if len(ties) == 1 or rng is None:
        return int(1 if 1 in ties else ties[0])
    return int(ties[rng.integers(len(ties))])
