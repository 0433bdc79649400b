"""What is left of a torn .rrd: its complete messages, as a file Rerun reads (``exort replay FILE.rrd``).

An .rrd (Rerun 0.2x-0.4x) is a 12-byte file header (``RRF2``, version, options), then messages of a
16-byte header (kind, payload length: little-endian uint64) and a payload, then an end message and a
footer (ending in ``RRF2FOOT`` and its version). Rerun refuses a file cut inside a message (a writer
killed mid-write, a full disk): it reads nothing of it. ``salvage_rrd`` copies the header and every
complete message before the cut; such a file has no footer, which Rerun reads by scanning it whole.
The byte counts are in ``Salvage``.

Nothing here runs in the control loop's process: ``exort replay`` calls it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

from hal.errors import ConfigError

MAGIC = b"RRF2"
FILE_HEADER = 12  # bytes: magic, version, options
MESSAGE_HEADER = struct.Struct("<QQ")  # kind, payload length [bytes]
END = 0  # the kind of the end-of-stream message
FOOTER_END = b"RRF2FOOT"  # the footer's magic, followed by its version (4 bytes) at the end of the file


@dataclass(frozen=True)
class Salvage:
    """What ``salvage_rrd`` kept.

    Attributes:
        kept: bytes copied (the file header and the complete messages).
        size: bytes of the torn file.
        messages: complete messages kept.
        whole: the file had its end message (nothing was cut).
    """

    kept: int
    size: int
    messages: int
    whole: bool


def complete_prefix(data: bytes, source: str) -> Salvage:
    """The length of the header and the complete messages at the start of ``data`` (an .rrd's bytes).

    Raises:
        ConfigError: ``data`` does not start with an .rrd file header (``source`` names the file).
    """
    if len(data) < FILE_HEADER or data[:4] != MAGIC:
        raise ConfigError("not an .rrd file (no RRF2 header)", file=source)
    end, messages = FILE_HEADER, 0
    while end + MESSAGE_HEADER.size <= len(data):
        kind, length = MESSAGE_HEADER.unpack_from(data, end)
        if end + MESSAGE_HEADER.size + length > len(data):
            break
        end += MESSAGE_HEADER.size + length
        if kind == END:  # the footer follows: all of it is kept when it is there, whole
            whole = data[-len(FOOTER_END) - 4 : -4] == FOOTER_END
            return Salvage(len(data) if whole else end, len(data), messages, whole=whole)
        messages += 1
    return Salvage(end, len(data), messages, whole=False)


def salvage_rrd(source: Path, out: Path) -> Salvage:
    """Write to ``out`` what Rerun can read of ``source``: all of it when whole, else its complete messages.

    Raises:
        ConfigError: ``source`` cannot be read, is not an .rrd file, or has no complete message.
    """
    try:
        data = source.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read: {exc.strerror}", file=str(source)) from None
    kept = complete_prefix(data, str(source))
    if kept.messages == 0:
        raise ConfigError("cut before its first message ended: nothing to read", file=str(source))
    out.write_bytes(data[: kept.kept])
    return kept
