"""The record pump: RT out-ring(s) -> decoded records -> every companion service.

One code path for both ways the companion runs: the companion process calls
:meth:`Pump.poll` from its main loop (rings in shared
memory), and lockstep SIL calls the same two methods inline every N loop ticks (rings over
``bytearray``). Services send commands back through :class:`RingCommandSink`.

A service that raises is reported once on stderr and dropped from the list (one bad
consumer must not take the link or the logger down with it); the error count stays in
:attr:`Pump.service_errors`.
"""

from __future__ import annotations

import struct
import sys
from collections.abc import Sequence

from firmware.bridge.records import SPECS, Kind
from firmware.bridge.ring import RingReader, RingWriter
from firmware.companion.service import Service
from firmware.errors import McrError

_KIND = struct.Struct("<H")
_DECODERS: dict[int, tuple[Kind, struct.Struct]] = {
    int(k): (k, spec.struct) for k, spec in SPECS.items()
}


class RingCommandSink:
    """:class:`firmware.companion.service.CommandSink` over the in-ring of the RT loop."""

    __slots__ = ("_writer", "_seq", "sent")

    def __init__(self, writer: RingWriter) -> None:
        self._writer = writer
        self._seq = 0
        self.sent = 0

    def send(self, kind: Kind, timestamp_ns: int, *values: object) -> None:
        if kind not in (Kind.COMMAND, Kind.PARAM_SET):
            raise McrError(f"companion may send COMMAND or PARAM_SET records, not {kind.name}")
        self._writer.write(SPECS[kind].struct, int(kind), self._seq, timestamp_ns, *values)
        self._seq = (self._seq + 1) & 0xFFFF
        self.sent += 1


class Pump:
    """Decode every record the loop wrote and hand it to each service.

    ``Pump(reader_or_readers, services, commands)``: ``commands`` is the in-ring's
    :class:`RingWriter` (wrapped in a :class:`RingCommandSink`) or a sink. :meth:`poll`
    drains the rings and then polls the services - what lockstep SIL calls every N ticks and
    the companion process every iteration. Services are started on the first poll unless
    :meth:`start` was called.
    """

    def __init__(self, readers: RingReader | Sequence[RingReader], services: Sequence[Service],
                 commands: RingWriter | RingCommandSink | None) -> None:
        self.readers = [readers] if isinstance(readers, RingReader) else list(readers)
        self.services: list[Service] = list(services)
        if isinstance(commands, RingWriter):
            commands = RingCommandSink(commands)
        self.commands = commands
        self.records = 0
        self.rejected = 0  # slots whose kind is unknown (torn header, version skew)
        self.service_errors = 0
        self._started = False
        self._dead: list[Service] = []

    def start(self) -> None:
        for s in list(self.services):
            self._call(s, "start", self.commands)
        self._started = True

    def pump(self, max_records: int = 100_000) -> int:
        """Drain the rings (at most ``max_records``); returns how many records were handed on."""
        n = 0
        for reader in self.readers:
            while n < max_records:
                data = reader.read()
                if data is None:
                    break
                kind_id = _KIND.unpack_from(data, 0)[0]
                dec = _DECODERS.get(kind_id)
                if dec is None:
                    self.rejected += 1
                    continue
                kind, st = dec
                fields = st.unpack_from(data, 0)
                values = fields[3:]
                ts = fields[2]
                for s in self.services:
                    try:
                        s.on_record(kind, ts, values)
                    except Exception as exc:  # noqa: BLE001 - isolate services, see module doc
                        self._failed(s, "on_record", exc)
                if self._dead:
                    self._prune()
                n += 1
        self.records += n
        return n

    def poll(self, now_ns: int) -> int:
        """Drain the rings, then give every service its periodic turn; records handed on."""
        if not self._started:
            self.start()
        n = self.pump()
        self.poll_services(now_ns)
        return n

    def poll_services(self, now_ns: int) -> None:
        for s in list(self.services):
            self._call(s, "poll", now_ns)

    def close(self) -> None:
        for s in list(self.services):
            self._call(s, "close")
        self.services.clear()

    @property
    def dropped(self) -> int:
        """Records the rings overwrote before they were read (companion too slow)."""
        return sum(r.dropped for r in self.readers)

    def _call(self, s: Service, method: str, *args: object) -> None:
        try:
            getattr(s, method)(*args)
        except Exception as exc:  # noqa: BLE001 - isolate services
            self._failed(s, method, exc)

    def _failed(self, s: Service, method: str, exc: Exception) -> None:
        self.service_errors += 1
        if s not in self._dead:
            self._dead.append(s)
            name = getattr(s, "name", type(s).__name__)
            print(f"mcr companion: service {name} failed in {method}: {exc!r}; dropped",
                  file=sys.stderr)
        if method != "on_record":
            self._prune()

    def _prune(self) -> None:
        for s in self._dead:
            if s in self.services:
                self.services.remove(s)
        self._dead.clear()


RecordPump = Pump
