"""The MOOS wire protocol (client <-> MOOSDB over TCP): packets, messages, handshake.

Pure standard library; byte for byte what a MOOSDB built from core-moos 10.5 sends and accepts
(``tests/test_bridge_wire.py`` checks it against the recorded traffic in ``shared/fixtures/moos``).
All little-endian:

* handshake: 32 bytes ``ELKS CAN'T DANCE 2/8/10`` NUL-padded, then one packet with one ``i`` message
  (data type ``S``, key ``""`` for a synchronous client or ``"asynchronous"``, string = the name);
  the DB answers ``W`` (welcome, double = clock skew) or ``K`` (poison: the name is taken).
* packet: i32 total length (includes this 9-byte header), i32 message count, u8 compressed (0),
  then the messages back to back.
* message: i32 length (includes itself), i32 id, char type, char data type (``D`` double, ``S``
  string, ``B`` binary), strings source, source aux, community, key, f64 time, value, value2, then
  the string value. A string is an i32 byte count and the raw bytes (no terminator, no escaping).

Message types: ``N`` notify, ``R`` register, ``U`` unregister, ``*`` / ``/`` wildcard (un)register,
``.`` null, ``i`` data (handshake), ``K`` poison, ``W`` welcome, ``T`` timing.
"""

from __future__ import annotations

import dataclasses
import struct

PROTOCOL_STRING = b"ELKS CAN'T DANCE 2/8/10".ljust(32, b"\0")
HEADER = struct.Struct("<iib")
_HEAD = struct.Struct("<iicc")
_DOUBLES = struct.Struct("<ddd")
_I32 = struct.Struct("<i")
#: A packet larger than this is refused as garbled (a real DB caps packets far lower).
MAX_PACKET_BYTES = 64 * 1024 * 1024

NOTIFY, REGISTER, UNREGISTER, NULL, DATA, POISON, WELCOME, TIMING = "N", "R", "U", ".", "i", "K", "W", "T"
DOUBLE, STRING, BINARY = "D", "S", "B"


class WireError(ValueError):
    """Bytes that are not a MOOS packet or message; the message names the problem."""


@dataclasses.dataclass
class MOOSMessage:
    """One MOOS message: both value fields as on the wire (``dval`` double, ``sval`` str or, for
    binary data, bytes); :attr:`value` is the one the data type says."""

    type: str
    data_type: str
    key: str = ""
    dval: float = -1.0
    sval: object = ""
    time: float = -1.0
    source: str = ""
    source_aux: str = ""
    community: str = ""
    id: int = -1
    dval2: float = -1.0

    @property
    def value(self):
        return self.dval if self.data_type == DOUBLE else self.sval

    @property
    def text(self) -> str:
        """The string value as text (binary decoded as UTF-8 with replacement)."""
        return self.sval if isinstance(self.sval, str) else bytes(self.sval).decode("utf-8", "replace")


def notify(key: str, value, t: float, source: str, msg_id: int) -> MOOSMessage:
    """A NOTIFY as the C++ client writes it: a float posts ``D``, str ``S``, bytes ``B``."""
    if isinstance(value, bool):
        raise WireError(f"{key}: post a bool as the string 'true'/'false', not {value!r}")
    if isinstance(value, (int, float)):
        return MOOSMessage(NOTIFY, DOUBLE, key, float(value), "", t, source, id=msg_id)
    if isinstance(value, str):
        return MOOSMessage(NOTIFY, STRING, key, -1.0, value, t, source, id=msg_id)
    if isinstance(value, (bytes, bytearray, memoryview)):
        return MOOSMessage(NOTIFY, BINARY, key, -1.0, bytes(value), t, source, id=msg_id)
    raise WireError(f"{key}: cannot post a {type(value).__name__}")


def _s(b: bytes) -> bytes:
    return _I32.pack(len(b)) + b


def encode_message(m: MOOSMessage) -> bytes:
    """One message's bytes."""
    if len(m.type) != 1 or m.data_type not in (DOUBLE, STRING, BINARY):
        raise WireError(f"message type {m.type!r} / data type {m.data_type!r} is not valid")
    sval = m.sval.encode("utf-8") if isinstance(m.sval, str) else bytes(m.sval)
    dval = float(m.dval)
    body = (_s(m.source.encode()) + _s(m.source_aux.encode()) + _s(m.community.encode()) + _s(m.key.encode())
            + _DOUBLES.pack(float(m.time), dval, float(m.dval2)) + _s(sval))
    return _HEAD.pack(_HEAD.size + len(body), int(m.id), m.type.encode(), m.data_type.encode()) + body


def encode_packet(messages: list[MOOSMessage]) -> bytes:
    body = b"".join(encode_message(m) for m in messages)
    return HEADER.pack(HEADER.size + len(body), len(messages), 0) + body


def _read_str(buf: memoryview, off: int, end: int) -> tuple[bytes, int]:
    if off + 4 > end:
        raise WireError("message truncated inside a string length")
    (n,) = _I32.unpack_from(buf, off)
    if n < 0 or off + 4 + n > end:
        raise WireError(f"string length {n} runs past the message end")
    return bytes(buf[off + 4:off + 4 + n]), off + 4 + n


def decode_message(buf, off: int = 0) -> tuple[MOOSMessage, int]:
    """Decode the message at ``off``; returns it and the offset after it."""
    buf = memoryview(buf)
    if off + _HEAD.size > len(buf):
        raise WireError("message truncated inside its header")
    length, mid, typ, dtyp = _HEAD.unpack_from(buf, off)
    end = off + length
    if length < _HEAD.size + 16 + 24 + 4 or end > len(buf):
        raise WireError(f"message length {length} is impossible here (buffer {len(buf) - off} bytes)")
    typ, dtyp = typ.decode("latin-1"), dtyp.decode("latin-1")
    if dtyp not in (DOUBLE, STRING, BINARY):
        raise WireError(f"unknown data type {dtyp!r}")
    p = off + _HEAD.size
    src, p = _read_str(buf, p, end)
    aux, p = _read_str(buf, p, end)
    com, p = _read_str(buf, p, end)
    key, p = _read_str(buf, p, end)
    if p + 24 > end:
        raise WireError("message truncated inside its doubles")
    t, dval, dval2 = _DOUBLES.unpack_from(buf, p)
    sval, p = _read_str(buf, p + 24, end)
    if p != end:
        raise WireError(f"message has {end - p} trailing bytes")
    try:
        names = [x.decode("utf-8") for x in (src, aux, com, key)]
        text = sval if dtyp == BINARY else sval.decode("utf-8")
    except UnicodeDecodeError as e:
        raise WireError(f"message text is not UTF-8 ({e})") from None
    return MOOSMessage(typ, dtyp, names[3], dval, text, t, names[0], names[1], names[2], mid, dval2), end


def decode_packet(buf) -> list[MOOSMessage]:
    """All messages of one complete packet (``buf`` is exactly the packet)."""
    buf = memoryview(buf)
    if len(buf) < HEADER.size:
        raise WireError(f"packet of {len(buf)} bytes is shorter than its 9-byte header")
    total, count, comp = HEADER.unpack_from(buf, 0)
    if total != len(buf):
        raise WireError(f"packet header says {total} bytes, got {len(buf)}")
    if comp != 0:
        raise WireError("compressed MOOS packets are not supported")
    out, off = [], HEADER.size
    for _ in range(count):
        m, off = decode_message(buf, off)
        out.append(m)
    if off != total:
        raise WireError(f"packet has {total - off} bytes after its {count} message(s)")
    return out


def read_exact(sock, n: int) -> bytes:
    """Read exactly ``n`` bytes or raise ``ConnectionError``."""
    chunks, got = [], 0
    while got < n:
        b = sock.recv(min(n - got, 1 << 20))
        if not b:
            raise ConnectionError(f"connection closed after {got} of {n} bytes")
        chunks.append(b)
        got += len(b)
    return b"".join(chunks)


def read_packet(sock) -> bytes:
    """One whole packet's bytes from a socket."""
    head = read_exact(sock, 4)
    (total,) = _I32.unpack(head)
    if not HEADER.size <= total <= MAX_PACKET_BYTES:
        raise WireError(f"packet length {total} is impossible")
    return head + read_exact(sock, total - 4)


def handshake_bytes(name: str, t: float, asynchronous: bool = False) -> bytes:
    """Protocol string plus the ``i`` packet of a client called ``name``."""
    m = MOOSMessage(DATA, STRING, "asynchronous" if asynchronous else "", -1.0, name, t)
    return PROTOCOL_STRING + encode_packet([m])
