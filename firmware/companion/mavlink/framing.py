"""MAVLink 1/2 frame extraction with CRC check, before any decoding or signature check.

Frames are cut out of a byte stream (serial) or a datagram (UDP) here, so that every kind of
damage is counted by kind and dropped without touching pymavlink's parser state:
truncated frames, bad CRCs, unknown message ids (no CRC_EXTRA known: cannot be checked, so
never trusted), unknown incompatibility flags (the guide: a frame with a flag the receiver
does not understand must be dropped) and stray bytes between frames.

Layout (MAVLink 2): ``FD len incompat compat seq sysid compid msgid[3] payload crc[2]
[link_id ts[6] sig[6]]``; MAVLink 1: ``FE len seq sysid compid msgid payload crc[2]``.
The CRC is X.25 over everything after the start byte plus the message's CRC_EXTRA.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink
from pymavlink.generator.mavcrc import x25crc

STX_V1 = 0xFE
STX_V2 = 0xFD
IFLAG_SIGNED = 0x01
SIGNATURE_LEN = 13
MAX_BUFFER = 4096
"""Bytes kept of an incomplete serial stream; beyond this the oldest are discarded."""

_CRC_EXTRA: dict[int, int] = {mid: cls.crc_extra for mid, cls in mavlink.mavlink_map.items()}


@dataclass(slots=True)
class FrameStats:
    """Counters of what the framer saw (all monotonic)."""

    frames: int = 0
    bad_crc: int = 0
    truncated: int = 0
    unknown_id: int = 0
    bad_flags: int = 0
    garbage_bytes: int = 0

    @property
    def dropped(self) -> int:
        return self.bad_crc + self.truncated + self.unknown_id + self.bad_flags


@dataclass(frozen=True, slots=True)
class Frame:
    """One complete frame whose CRC checked out (the signature, if any, is not checked yet)."""

    raw: bytes
    version: int  # 1 or 2
    msgid: int
    sysid: int
    compid: int
    signed: bool


@dataclass(slots=True)
class FrameParser:
    """Cuts frames out of bytes; ``stream=True`` keeps a partial frame for the next call."""

    stream: bool = True
    stats: FrameStats = field(default_factory=FrameStats)
    _buf: bytearray = field(default_factory=bytearray)

    def feed(self, data: bytes) -> list[Frame]:
        """All complete, CRC-valid frames in ``data`` (plus what was pending)."""
        buf = self._buf
        buf += data
        out: list[Frame] = []
        i = 0
        n = len(buf)
        st = self.stats
        while i < n:
            b = buf[i]
            if b != STX_V2 and b != STX_V1:
                st.garbage_bytes += 1
                i += 1
                continue
            if b == STX_V2:
                hlen = 10
                if n - i < 3:
                    if self.stream:
                        break
                    st.truncated += 1
                    i += 1
                    continue
                plen = buf[i + 1]
                incompat = buf[i + 2]
                signed = bool(incompat & IFLAG_SIGNED)
                total = hlen + plen + 2 + (SIGNATURE_LEN if signed else 0)
            else:
                hlen = 6
                if n - i < 2:
                    if self.stream:
                        break
                    st.truncated += 1
                    i += 1
                    continue
                plen = buf[i + 1]
                incompat = 0
                signed = False
                total = hlen + plen + 2
            if n - i < total:
                if self.stream:
                    break
                # A datagram holds whole frames: this one is cut (or a false start byte).
                st.truncated += 1
                i += 1
                continue
            frame = bytes(buf[i : i + total])
            if b == STX_V2:
                msgid = frame[7] | (frame[8] << 8) | (frame[9] << 16)
                sysid, compid = frame[5], frame[6]
            else:
                msgid = frame[5]
                sysid, compid = frame[3], frame[4]
            extra = _CRC_EXTRA.get(msgid)
            if extra is None:
                # Cannot be CRC-checked: it may be a real unknown message or garbage that
                # happens to start with STX. Skip only the start byte and resynchronise.
                st.unknown_id += 1
                i += 1
                continue
            crc_end = hlen + plen
            crc = x25crc(frame[1:crc_end])
            crc.accumulate(bytes((extra,)))
            if crc.crc != (frame[crc_end] | (frame[crc_end + 1] << 8)):
                st.bad_crc += 1
                i += 1
                continue
            if incompat & ~IFLAG_SIGNED:
                st.bad_flags += 1
                i += total
                continue
            st.frames += 1
            out.append(Frame(frame, 2 if b == STX_V2 else 1, msgid, sysid, compid, signed))
            i += total
        del buf[:i]
        if len(buf) > MAX_BUFFER:
            st.truncated += 1
            buf.clear()
        return out
