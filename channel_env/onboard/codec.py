"""The radio codec: one wire format for the simulator and a MOOS hardware link.

A logical message (source, destination, topic, payload bytes) is cut into text-safe chunks of at
most ``chunk_chars`` characters (default 1000, uFldNodeComms' ``max_msg_length``), each of which
travels as the ``string_val`` of one NODE_MESSAGE. The bytes the simulator counts are the bytes of
these chunks, i.e. the bytes on the wire behind the bridge.

Chunk grammar (ASCII; no commas, quotes or ``#`` so it survives a NODE_MESSAGE spec)::

    CE1|<src>|<dest>|<topic>|<msg_id>|<index>/<count>|<crc32 hex of payload>|<base64 piece>

``src``, ``dest`` and ``topic`` are names of ``[A-Za-z0-9_.-]`` characters; ``dest`` is ``all`` for a
broadcast. :class:`Reassembler` turns chunks back into :class:`Message` objects and raises
:class:`CodecError`, naming the problem, for a garbled chunk or a payload whose CRC fails.
"""

from __future__ import annotations

import base64
import binascii
import dataclasses
import re
import zlib

WIRE_TAG = "CE1"
BROADCAST = "all"
_NAME = re.compile(r"^[A-Za-z0-9_.\-]{1,64}$")
_B64 = re.compile(r"^[A-Za-z0-9+/=]*$")
_CRC_CHARS = 8  # the payload's CRC32, 8 hex digits


class CodecError(ValueError):
    """A chunk or message that cannot be decoded; the message names the problem."""


@dataclasses.dataclass(frozen=True)
class Message:
    """One logical radio message as delivered to a receiver."""

    src: str
    dest: str
    topic: str
    payload: bytes
    msg_id: int
    t_sent: float = float("nan")
    t_received: float = float("nan")


_GOOD_NAMES: set[str] = set()


def check_name(value: str, what: str) -> str:
    if value in _GOOD_NAMES:
        return value
    if not isinstance(value, str) or not _NAME.match(value):
        raise CodecError(f"{what} {value!r} is not a name of 1-64 characters [A-Za-z0-9_.-]")
    if len(_GOOD_NAMES) < 4096:
        _GOOD_NAMES.add(value)
    return value


def _layout(src: str, topic: str, payload, msg_id: int, dest: str | None, chunk_chars: int) -> tuple[str, int, int]:
    """The checks and the chunk layout of :func:`encode`: ``(head, room, n)``, the header every chunk
    starts with, the base64 characters a chunk carries, and the number of chunks."""
    check_name(src, "source")
    check_name(topic, "topic")
    dest = BROADCAST if dest is None else check_name(dest, "destination")
    if not isinstance(payload, (bytes, bytearray, memoryview)):
        raise CodecError(f"payload must be bytes, got {type(payload).__name__}")
    if int(msg_id) < 0:
        raise CodecError(f"msg_id must be >= 0, got {msg_id}")
    n_body = 4 * (-(-len(payload) // 3))  # base64 length
    head = f"{WIRE_TAG}|{src}|{dest}|{topic}|{int(msg_id)}|"
    # Room left for "<i>/<n>|<crc>|": count digits conservatively.
    for digits in range(1, 10):
        room = chunk_chars - len(head) - (2 * digits + 2) - _CRC_CHARS - 1
        if room < 4:
            raise CodecError(f"chunk_chars={chunk_chars} is too small for the header of {len(head)} chars")
        room -= room % 4
        n = max(1, -(-n_body // room))
        if len(str(n)) <= digits:
            break
    return head, room, n


def encode(src: str, topic: str, payload: bytes, msg_id: int, dest: str | None = None,
           chunk_chars: int = 1000) -> list[str]:
    """Cut one logical message into wire chunks of at most ``chunk_chars`` characters."""
    head, room, n = _layout(src, topic, payload, msg_id, dest, chunk_chars)
    payload = bytes(payload)
    body = base64.b64encode(payload).decode("ascii")
    crc = f"{zlib.crc32(payload) & 0xFFFFFFFF:08x}"
    return [f"{head}{i}/{n}|{crc}|{body[i * room:(i + 1) * room]}" for i in range(n)]


def encoded_bytes(src: str, topic: str, payload: bytes, msg_id: int, dest: str | None = None,
                  chunk_chars: int = 1000) -> int:
    """``wire_bytes(encode(...))`` without building the chunks (the simulator's byte count): the same
    checks and layout (:func:`_layout`), the lengths summed."""
    head, room, n = _layout(src, topic, payload, msg_id, dest, chunk_chars)
    # per chunk: head, "<i>/<n>|", crc, "|", then its piece of the body (all pieces: the whole body)
    return n * (len(head) + 1 + len(str(n)) + 1 + _CRC_CHARS + 1) + _digits_below(n) + 4 * (-(-len(payload) // 3))


def wire_bytes(chunks: list[str]) -> int:
    """Bytes these chunks take on the wire."""
    return sum(len(c) for c in chunks)


def _digits_below(n: int) -> int:
    """Decimal digits of 0, 1, ..., n - 1 together."""
    total, lo, d = 0, 0, 1
    while lo < n:
        hi = min(n, 10 ** d)
        total += (hi - lo) * d
        lo, d = hi, d + 1
    return total


def parse_chunk(chunk: str) -> tuple[str, str, str, int, int, int, str, str]:
    """Split a chunk into ``(src, dest, topic, msg_id, index, count, crc, piece)`` or raise."""
    if not isinstance(chunk, str):
        raise CodecError(f"chunk must be str, got {type(chunk).__name__}")
    parts = chunk.split("|")
    if len(parts) != 8 or parts[0] != WIRE_TAG:
        raise CodecError(f"garbled chunk (expected 8 '|' fields starting {WIRE_TAG}): {chunk[:60]!r}")
    _, src, dest, topic, mid, pos, crc, piece = parts
    for v, what in ((src, "source"), (dest, "destination"), (topic, "topic")):
        check_name(v, what)
    try:
        msg_id = int(mid)
        i, n = (int(x) for x in pos.split("/"))
    except ValueError:
        raise CodecError(f"garbled chunk header (msg id / index): {chunk[:60]!r}") from None
    if not (0 <= i < n) or msg_id < 0:
        raise CodecError(f"garbled chunk index {pos!r} in {chunk[:60]!r}")
    if len(crc) != 8 or not _B64.match(piece):
        raise CodecError(f"garbled chunk body in {chunk[:60]!r}")
    return src, dest, topic, msg_id, i, n, crc, piece


class Reassembler:
    """Collects chunks per (source, msg_id) and yields complete messages.

    ``feed`` returns a :class:`Message` when the last missing chunk of one arrives, else ``None``;
    a garbled chunk raises :class:`CodecError` and leaves the other partial messages intact.
    ``prune(t, max_age_s)`` forgets partial messages whose first chunk is older than ``max_age_s``.
    """

    def __init__(self):
        self._partial: dict[tuple[str, int], dict] = {}

    def feed(self, chunk: str, t: float = float("nan"), t_sent: float = float("nan")) -> Message | None:
        src, dest, topic, msg_id, i, n, crc, piece = parse_chunk(chunk)
        key = (src, msg_id)
        entry = self._partial.get(key)
        if entry is None:
            entry = self._partial[key] = {"n": n, "crc": crc, "pieces": {}, "t": t,
                                          "dest": dest, "topic": topic}
        elif entry["n"] != n or entry["crc"] != crc or entry["topic"] != topic:
            del self._partial[key]
            raise CodecError(f"chunk {i}/{n} of message {msg_id} from {src} does not match its other chunks")
        entry["pieces"][i] = piece
        if len(entry["pieces"]) < n:
            return None
        del self._partial[key]
        body = "".join(entry["pieces"][k] for k in range(n))
        try:
            payload = base64.b64decode(body, validate=True)
        except (binascii.Error, ValueError) as e:
            raise CodecError(f"message {msg_id} from {src}: payload is not valid base64 ({e})") from None
        if f"{zlib.crc32(payload) & 0xFFFFFFFF:08x}" != crc:
            raise CodecError(f"message {msg_id} from {src}: CRC mismatch, payload corrupted")
        return Message(src, dest, topic, payload, msg_id, t_sent, t)

    def prune(self, t: float, max_age_s: float) -> int:
        old = [k for k, e in self._partial.items() if t - e["t"] > max_age_s]
        for k in old:
            del self._partial[k]
        return len(old)

    @property
    def pending(self) -> int:
        return len(self._partial)
