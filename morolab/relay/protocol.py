"""The relay's host protocol (see ``arduino/PROTOCOL.md``): ASCII frames ``<body>*<crc>\\n``
with a CRC-8/SMBUS of the body.

>>> encode("HELLO")
b'HELLO*35\\n'
>>> decode(b"OK READ 53 19 -34*34\\n")
Reply(kind='OK', words=('READ', '53', '19', '-34'))
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import MorolabError

__all__ = ["VERSION", "FIRMWARE", "MAX_BODY", "crc8", "encode", "decode", "Reply", "FrameError", "LineReader"]

VERSION = 1
FIRMWARE = "morolab-relay"
MAX_BODY = 48


class FrameError(MorolabError):
    """A frame from the relay that does not check out (CRC, length, characters)."""


def crc8(data: bytes) -> int:
    """CRC-8/SMBUS: polynomial 0x07, initial 0, no reflection, no final XOR.

    >>> hex(crc8(b"123456789"))
    '0xf4'
    """
    c = 0
    for byte in data:
        c ^= byte
        for _ in range(8):
            c = ((c << 1) ^ 0x07) & 0xFF if c & 0x80 else (c << 1) & 0xFF
    return c


def encode(body: str) -> bytes:
    """One frame for ``body`` (printable ASCII, at most 48 bytes)."""
    raw = body.encode("ascii")
    if len(raw) > MAX_BODY or any(not 0x20 <= b <= 0x7E for b in raw):
        raise FrameError(f"a relay frame body is at most {MAX_BODY} printable ASCII bytes, got {body!r}.")
    return raw + b"*" + f"{crc8(raw):02x}".encode() + b"\n"


@dataclass(frozen=True)
class Reply:
    """A decoded frame: ``kind`` is its first word (``OK``, ``ERR``, ``T``, ``DONE``, ``S``,
    ``STOPPED``), ``words`` the rest."""

    kind: str
    words: tuple[str, ...]

    @property
    def ints(self) -> list[int]:
        return [int(w) for w in self.words if w.lstrip("-").isdigit()]


def decode(line: bytes) -> Reply:
    """A Reply from one line (with or without its newline); FrameError if it does not check."""
    text = line.rstrip(b"\r\n")
    star = text.rfind(b"*")
    if star < 0 or len(text) - star != 3:
        raise FrameError(f"no CRC in {line!r}")
    body, crc = text[:star], text[star + 1 :]
    try:
        expected = int(crc, 16)
    except ValueError:
        raise FrameError(f"bad CRC digits in {line!r}") from None
    if crc8(body) != expected:
        raise FrameError(f"CRC mismatch in {line!r}: computed {crc8(body):02x}")
    try:
        words = body.decode("ascii").split(" ")
    except UnicodeDecodeError:
        raise FrameError(f"non-ASCII frame {line!r}") from None
    if not words or not words[0]:
        raise FrameError(f"empty frame {line!r}")
    return Reply(words[0], tuple(words[1:]))


class LineReader:
    """Splits the relay's byte stream into lines."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[bytes]:
        self._buf.extend(data)
        lines = []
        while True:
            i = self._buf.find(b"\n")
            if i < 0:
                break
            lines.append(bytes(self._buf[: i + 1]))
            del self._buf[: i + 1]
        if len(self._buf) > 256:  # noise without newlines: drop it
            self._buf.clear()
        return lines
