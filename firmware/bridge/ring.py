"""Single-producer / single-consumer ring of fixed-size record slots, never blocking the writer.

The buffer may be a ``bytearray`` (lockstep SIL, tests) or an ``mmap`` of shared memory (RT
process <-> companion). Layout (little-endian, every counter a 4-byte aligned word so that
a store is one instruction on ARMv7 too):

* header, 64 bytes: ``magic`` u32, ``capacity`` u32, ``slot_size`` u32, ``write_count`` u32
  (records ever written, wrapping; only the writer stores it);
* ``capacity`` slots of ``slot_size`` bytes: ``seq`` u32, then the record.

Per-slot sequence lock: the writer of record ``n`` stores ``seq = 2n+1`` (odd: being written),
the payload, then ``seq = 2n+2``. A reader copies the payload between two reads of ``seq`` and
keeps it only if both equal ``2n+2`` for the ``n`` it wanted, so it never returns a torn
record. When the reader falls a whole lap behind, the oldest records are overwritten: the
reader skips to the oldest still present and counts the skipped ones in ``dropped``.
"""

from __future__ import annotations

import struct

from firmware.bridge.records import RECORD_SIZE

_MAGIC = 0x4D435252  # "MCRR"
_HDR = struct.Struct("<IIII")
_U32 = struct.Struct("<I")
_pack_u32 = _U32.pack_into
HEADER_SIZE = 64
MASK = 0xFFFFFFFF


def _no_fence() -> None:
    pass


fence = _no_fence
"""Memory barrier between a slot's sequence word and its payload. A no-op on x86 (TSO) and on
uniprocessors; :func:`firmware.bridge.shm.install_fences` replaces it on SMP ARM, where stores
and loads to shared memory may otherwise become visible out of program order."""


def ring_bytes(capacity: int, slot_size: int = RECORD_SIZE + 8) -> int:
    """Buffer size needed for a ring of ``capacity`` slots."""
    return HEADER_SIZE + capacity * slot_size


class RingWriter:
    """The producing side. ``write`` never blocks and never fails for a full ring."""

    __slots__ = ("_buf", "_cap", "_slot", "_n")

    def __init__(self, buf: bytearray | memoryview, capacity: int,
                 slot_size: int = RECORD_SIZE + 8) -> None:
        if len(buf) < ring_bytes(capacity, slot_size):
            raise ValueError("ring buffer too small")
        self._buf = memoryview(buf)
        self._cap = capacity
        self._slot = slot_size
        self._n = 0
        _HDR.pack_into(self._buf, 0, _MAGIC, capacity, slot_size, 0)

    @classmethod
    def resume(cls, buf: bytearray | memoryview) -> RingWriter:
        """A writer continuing an initialised ring at its stored ``write_count`` (a restarted
        producer process); the header is not rewritten, so a reader never sees the count
        jump back."""
        view = memoryview(buf)
        magic, cap, slot, count = _HDR.unpack_from(view, 0)
        if magic != _MAGIC:
            raise ValueError("not an MCR ring (bad magic)")
        self = cls.__new__(cls)
        self._buf = view
        self._cap = cap
        self._slot = slot
        self._n = count
        return self

    def slot_view(self) -> tuple[memoryview, int]:
        """Begin record ``n``: marks its slot as being written; returns (buffer, payload offset)."""
        off = HEADER_SIZE + (self._n % self._cap) * self._slot
        _U32.pack_into(self._buf, off, (2 * self._n + 1) & MASK)
        fence()  # odd seq visible before any payload byte
        return self._buf, off + 4

    def commit(self) -> None:
        """Publish the record begun with :meth:`slot_view`."""
        off = HEADER_SIZE + (self._n % self._cap) * self._slot
        fence()  # payload visible before the even seq
        _U32.pack_into(self._buf, off, (2 * self._n + 2) & MASK)
        self._n += 1
        fence()  # even seq visible before the count that announces it
        _U32.pack_into(self._buf, 12, self._n & MASK)

    def write(self, packer: struct.Struct, *values: object) -> None:
        """Pack ``values`` with ``packer`` into the next slot and publish it."""
        n = self._n
        buf = self._buf
        off = HEADER_SIZE + (n % self._cap) * self._slot
        _pack_u32(buf, off, (2 * n + 1) & MASK)
        packer.pack_into(buf, off + 4, *values)
        _pack_u32(buf, off, (2 * n + 2) & MASK)
        n += 1
        self._n = n
        _pack_u32(buf, 12, n & MASK)

    @property
    def written(self) -> int:
        return self._n


class RingReader:
    """The consuming side. ``read_into`` copies the next complete record or returns False."""

    __slots__ = ("_buf", "_cap", "_slot", "_n", "dropped", "torn")

    def __init__(self, buf: bytearray | memoryview) -> None:
        self._buf = memoryview(buf)
        magic, cap, slot, _ = _HDR.unpack_from(self._buf, 0)
        if magic != _MAGIC:
            raise ValueError("not an MCR ring (bad magic)")
        self._cap = cap
        self._slot = slot
        self._n = 0
        self.dropped = 0  # records overwritten before they were read
        self.torn = 0  # reads that raced a writer and were retried

    def start_at_oldest(self) -> None:
        """Begin with the oldest record still in the ring, without counting the ones the
        writer overwrote before this reader existed as dropped (a companion attaching late)."""
        w = _U32.unpack_from(self._buf, 12)[0]
        self._n = (w - min(w, self._cap)) & MASK

    def pending(self) -> int:
        w = _U32.unpack_from(self._buf, 12)[0]
        return (w - self._n) & MASK

    def read(self) -> bytes | None:
        """The next record's payload (slot_size - 4 bytes), or None if there is none yet."""
        while True:
            w = _U32.unpack_from(self._buf, 12)[0]
            behind = (w - self._n) & MASK
            if behind == 0:
                return None
            fence()  # count read before the slot it announces
            if behind > self._cap:
                skip = behind - self._cap
                self.dropped += skip
                self._n = (self._n + skip) & MASK
            off = HEADER_SIZE + (self._n % self._cap) * self._slot
            want = (2 * self._n + 2) & MASK
            s1 = _U32.unpack_from(self._buf, off)[0]
            if s1 == want:
                fence()  # seq read before the payload
                data = bytes(self._buf[off + 4: off + self._slot])
                fence()  # payload read before the second seq read
                s2 = _U32.unpack_from(self._buf, off)[0]
                if s2 == want:
                    self._n = (self._n + 1) & MASK
                    return data
            if s1 == ((2 * self._n + 1) & MASK) and s1 != want:
                return None  # record n is being written right now
            # a newer lap overwrote (or is overwriting) record n: it is lost
            self.torn += s1 == want
            self.dropped += 1
            self._n = (self._n + 1) & MASK
