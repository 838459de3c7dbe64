"""Register-level MS5611-01BA03: PROM with CRC-4, RESET, D1/D2 conversions, ADC read.

Behaviour from the datasheet's "Commands" section: a conversion takes its OSR's time (the
emulator uses the typical figure, 0.91 of the maximum the driver waits for); an ADC read
before it is done, a second ADC read, or any command during a conversion gives 0; RESET
reloads the PROM (reads within 2.8 ms return 0). Raw D1/D2 are found from the source's
pressure and temperature by inverting the datasheet's own compensation (monotonic in D1
and D2), so what the driver computes back is the source's value to the last count.
"""

from __future__ import annotations

from collections.abc import Callable

from hal.drivers.meas.ms5611 import CONVERSION_NS, RESET_NS, compensate, crc4
from hal.types import BaroSample

# The datasheet's worked example (p. 7): C1..C6, giving 20.07 deg C and 1000.09 mbar for
# D1 = 9085466, D2 = 8569150.
EXAMPLE_PROM = (0x0000, 40127, 36924, 23317, 23282, 33464, 28312, 0x0000)


def prom_with_crc(words: tuple[int, ...]) -> tuple[int, ...]:
    w = list(words)
    w[7] = (w[7] & 0xFFF0) | crc4(w)
    return tuple(w)


def _search(fn: Callable[[int], int], target: int) -> int:
    """Smallest 24-bit x with fn(x) >= target (fn non-decreasing)."""
    lo, hi = 0, (1 << 24) - 1
    while lo < hi:
        mid = (lo + hi) >> 1
        if fn(mid) < target:
            lo = mid + 1
        else:
            hi = mid
    return lo


class Ms5611Emulator:
    """An I2C and SPI target answering the MS5611's commands."""

    def __init__(
        self,
        clock: Callable[[], int],
        source: Callable[[int], BaroSample | None],
        prom: tuple[int, ...] | None = None,
    ) -> None:
        self.clock = clock
        self.source = source
        self.prom = list(prom_with_crc(EXAMPLE_PROM) if prom is None else prom)
        self.reset_until_ns = 0
        self.conv_kind = ""  # "D1", "D2" or ""
        self.conv_done_ns = 0
        self.conv_osr = 4096
        self.result = 0
        self.reply = b""
        self.stuck = False
        self.conversions = 0
        self._last_pt: tuple[float, float] = (101325.0, 25.0)

    def _raw(self, kind: str) -> int:
        s = self.source(self.clock())
        if s is not None and not self.stuck:
            self._last_pt = (s.pressure_pa, s.temperature_c)
        p_pa, t_c = self._last_pt
        c = tuple(self.prom)
        t_target = int(round(t_c * 100.0))
        d2 = _search(lambda x: compensate(c, 8_000_000, x)[1], t_target)
        if kind == "D2":
            return d2
        p_target = int(round(p_pa))
        return _search(lambda x: compensate(c, x, d2)[0], p_target)

    def _command(self, cmd: int) -> None:
        now = self.clock()
        self.reply = b""
        if cmd == 0x1E:
            self.reset_until_ns = now + RESET_NS
            self.conv_kind = ""
            self.result = 0
            return
        if now < self.reset_until_ns:
            return
        if self.conv_kind and now < self.conv_done_ns:
            self.conv_kind = ""  # interrupted: the pending result is lost
            self.result = 0
        if cmd & 0xF0 in (0x40, 0x50) and (cmd & 0x0F) in (0, 2, 4, 6, 8):
            osr = 256 << ((cmd & 0x0F) >> 1)
            self.conv_osr = osr
            self.conv_kind = "D1" if cmd & 0xF0 == 0x40 else "D2"
            self.conv_done_ns = now + CONVERSION_NS[osr] * 91 // 100
            self.conversions += 1
            return
        if cmd == 0x00:
            if self.conv_kind and now >= self.conv_done_ns:
                self.result = self._raw(self.conv_kind)
            else:
                self.result = 0
            self.conv_kind = ""
            r = self.result
            self.reply = bytes(((r >> 16) & 0xFF, (r >> 8) & 0xFF, r & 0xFF))
            self.result = 0  # a repeated ADC read gives 0
            return
        if cmd & 0xF0 == 0xA0 and not cmd & 1:
            w = self.prom[(cmd >> 1) & 7]
            self.reply = bytes(((w >> 8) & 0xFF, w & 0xFF))

    def i2c_write(self, data: bytes) -> None:
        self._command(data[0])

    def i2c_read(self, n: int) -> bytes:
        out = self.reply[:n].ljust(n, b"\x00")
        self.reply = b""
        return out

    def spi_transfer(self, data: bytes, speed_hz: int) -> bytes:
        self._command(data[0])
        n = len(data) - 1
        return b"\x00" + self.i2c_read(n) if n else b"\x00"
