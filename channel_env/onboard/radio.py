"""The radio interface onboard code and policies talk through.

The simulator gives each vehicle a :class:`Radio` (``env.unwrapped.radio(agent)``); the hardware
bridge (``bridge.node_messages.MOOSRadio``) gives the same interface over MOOS NODE_MESSAGEs. Payloads are bytes; the
:mod:`~channel_env.onboard.codec` cuts them into wire chunks, and the bytes counted are the chunks'.

* ``send(payload, topic, dest=None) -> bool``: queue one logical message (``dest=None`` broadcasts);
  False when it was refused (over ``max_message_bytes``).
* ``receive(topic) -> list[Message]``: messages on that topic that have arrived, oldest first; each is
  returned once.
* ``wake_at(t)``: ask to be woken at simulated time ``t`` (ends an env step early when a policy asks).
* ``now() -> float``: the current mission time in seconds.
* ``send_node_report(x_m, y_m, heading)``: broadcast this vehicle's position and heading as a MOOS NODE_REPORT
  (uFldNodeComms shares these natively, outside the message codec; same range rule).
* ``node_reports() -> dict``: the last report heard from each teammate, name -> (t, x_m, y_m, heading).
"""

from __future__ import annotations

import abc
import math

from channel_env.onboard.codec import Message


class Radio(abc.ABC):
    """Abstract per-vehicle radio. Implementations keep arrived messages in ``self.ready`` (topic ->
    list, oldest first) and may use :meth:`take` and :meth:`finite_time`."""

    name: str
    ready: dict

    def take(self, topic: str) -> list[Message]:
        """Every arrived message on ``topic``, oldest first, each returned once."""
        q = self.ready.get(topic)
        if not q:
            return []
        out = list(q)
        q.clear()
        return out

    @staticmethod
    def finite_time(t) -> float:
        """``t`` as a float; a clear error for NaN or infinity (``wake_at``)."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"wake_at needs a finite time, got {t}")
        return t

    @abc.abstractmethod
    def send(self, payload: bytes, topic: str, dest: str | None = None) -> bool: ...

    @abc.abstractmethod
    def receive(self, topic: str) -> list[Message]: ...

    @abc.abstractmethod
    def wake_at(self, t: float) -> None: ...

    @abc.abstractmethod
    def now(self) -> float: ...

    @abc.abstractmethod
    def send_node_report(self, x_m: float, y_m: float, heading: int) -> None: ...

    @abc.abstractmethod
    def node_reports(self) -> dict[str, tuple[float, float, float, int]]: ...
