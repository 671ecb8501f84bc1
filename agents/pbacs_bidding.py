"""PBACS proposal bidding: the proposal message, the book of teammates' proposals, the win rule.

Message (radio topic ``"pbacs"``), packed with :mod:`channel_env.onboard.payloads`:

==========  =====  ==========================================================================
field       dtype  meaning
==========  =====  ==========================================================================
``path``    u2/u4  the path's flat cell indices, start cell first (u2 when the grid has < 65536
                   cells); empty = "I propose / hold nothing" (withdrawal)
``cost``    f4     distance from the sender to the nearest segment of the path (m)
``epoch``   u4     the sender's map version when it sent
``round``   u1     the proposal round within that map epoch (255 for a win announcement)
``held``    u1     1 when the sender holds (has won) this path
==========  =====  ==========================================================================

Win rule (:func:`wins`): a conflict is an identical path. Against a holder of the same path, a
vehicle proposing it for the first time loses; otherwise (both holders or both first proposals) the
lower cost wins, ties going to the lower vehicle index.

:class:`ProposalBook` keeps each teammate's latest message with the proposal window (own map epoch)
it was heard in; a teammate silent for more than ``release_after_windows`` windows is forgotten, so
its path is released.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from channel_env.onboard import payloads
from channel_env.onboard.codec import CodecError

TOPIC = "pbacs"
WIN_ROUND = 255


@dataclasses.dataclass(frozen=True)
class Proposal:
    index: int          # sender's vehicle index
    path: tuple         # flat cell indices (empty: nothing)
    cost: float
    held: bool
    epoch: int = 0
    round: int = 0
    t_sent: float = 0.0


def encode(path, cost: float, epoch: int, round_id: int, held: bool, n_cells: int) -> bytes:
    code = "u2" if n_cells < 65536 else "u4"
    return payloads.pack({"path": np.asarray(path, dtype=np.int64), "cost": float(cost),
                          "epoch": int(epoch), "round": int(round_id), "held": int(bool(held))},
                         {"path": code, "cost": "f4", "epoch": "u4", "round": "u1", "held": "u1"})


def decode(payload: bytes, index: int, t_sent: float = 0.0, n_cells: int | None = None) -> Proposal:
    """The proposal in ``payload``; a garbled one (a field missing or of the wrong size, a cell outside
    ``n_cells``) raises :class:`~channel_env.onboard.codec.CodecError` naming the problem."""
    d = payloads.unpack(payload)
    missing = [k for k in ("path", "cost", "epoch", "round", "held") if k not in d]
    if missing:
        raise CodecError(f"pbacs proposal lacks field(s) {missing}")
    if any(d[k].size != 1 for k in ("cost", "epoch", "round", "held")):
        raise CodecError("pbacs proposal: cost, epoch, round and held must be single values")
    if n_cells is not None and d["path"].size and not (0 <= int(d["path"].min()) and int(d["path"].max()) < n_cells):
        raise CodecError(f"pbacs proposal names a cell outside the map's {n_cells} cells")
    return Proposal(index=int(index), path=tuple(int(x) for x in d["path"]), cost=float(d["cost"][0]),
                    held=bool(d["held"][0]), epoch=int(d["epoch"][0]), round=int(d["round"][0]),
                    t_sent=float(t_sent))


def beats(a: Proposal, b: Proposal) -> bool:
    """True when ``a`` wins its conflict with ``b`` (same path assumed)."""
    if a.held != b.held:
        return a.held
    return (a.cost, a.index) < (b.cost, b.index)


def wins(mine: Proposal, others) -> bool:
    """The win rule: ``mine`` wins unless some other proposal of the identical path beats it."""
    if not mine.path:
        return False
    return not any(o.index != mine.index and o.path == mine.path and beats(o, mine) for o in others)


class ProposalBook:
    """Latest proposal heard from each teammate, with the window it was heard in."""

    def __init__(self, release_after_windows: int = 2):
        self.release_after = int(release_after_windows)
        self.latest: dict[int, Proposal] = {}
        self.window: dict[int, int] = {}
        self.released: list[tuple[int, tuple]] = []

    def add(self, p: Proposal, window: int) -> None:
        old = self.latest.get(p.index)
        if old is not None and p.t_sent < old.t_sent:
            return
        self.latest[p.index] = p
        self.window[p.index] = int(window)

    def release_silent(self, window: int) -> list[int]:
        """Forget teammates last heard more than ``release_after`` windows before ``window``."""
        gone = [j for j, w in self.window.items() if window - w > self.release_after]
        for j in gone:
            p = self.latest.pop(j)
            self.window.pop(j)
            if p.path:
                self.released.append((j, p.path))
        return gone

    def proposals(self) -> list[Proposal]:
        return [p for p in self.latest.values() if p.path]

    def obstacle_paths(self, before_t: float | None = None) -> list[tuple]:
        """Teammates' paths to treat as obstacles: every held path, and proposals sent before
        ``before_t`` (a proposal made in the same round is simultaneous, so not yet known)."""
        out = []
        for p in self.proposals():
            if p.held or before_t is None or p.t_sent < before_t - 1e-6:
                out.append(p.path)
        return out
