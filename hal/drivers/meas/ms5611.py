"""MEAS (TE) MS5611-01BA03 barometer over I2C or SPI, conversions spread over loop ticks.

Documents (cited by these names):

* DS: MS5611-01BA03 datasheet (DA5611-01BA03_011 / 2017): "Commands" (p. 9-10), "Pressure
  and temperature calculation" (p. 7, first order), "Second order temperature compensation"
  (p. 8), "Operating range" / "Performance specifications" (p. 2), "Memory (PROM)" (p. 11).
* AN520: "C-code example for MS56xx, MS57xx (except analog sensor), and MS58xx series
  pressure sensors", CRC-4 of the 128-bit PROM.

The device has no identity register: the PROM's CRC-4 is its identity check (a wrong part
or a broken PROM fails it and is refused at start-up). No call ever sleeps: RESET (2.8 ms
PROM reload, DS p. 10), and each D1/D2 conversion (DS "ADC" conversion times, max 0.60 /
1.17 / 2.28 / 4.54 / 9.04 ms for OSR 256..4096) are awaited by comparing timestamps on later
calls. An ADC read that returns 0 means the conversion was not finished or was interrupted
(DS "ADC read": "If the conversion is not executed before the ADC read command, or the ADC
read command is repeated, it will give 0 as the output result") and is counted as an error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from hal.drivers.base import FAIL, BusDriver
from hal.drivers.health import HF
from hal.errors import BusError, HalError
from hal.interfaces import Clock
from hal.types import BaroSample, Health

CMD_RESET = 0x1E
CMD_CONVERT_D1 = 0x40  # + OSR code
CMD_CONVERT_D2 = 0x50
CMD_ADC_READ = 0x00
CMD_PROM_READ = 0xA0  # + 2 * address (0..7)
OSR_CODE = {256: 0x00, 512: 0x02, 1024: 0x04, 2048: 0x06, 4096: 0x08}
CONVERSION_NS = {256: 600_000, 512: 1_170_000, 1024: 2_280_000, 2048: 4_540_000, 4096: 9_040_000}
RESET_NS = 2_800_000

P_MIN_PA, P_MAX_PA = 1000.0, 120000.0  # DS operating range 10..1200 mbar
T_MIN_C, T_MAX_C = -40.0, 85.0


class CommandIo(Protocol):
    label: str

    def command(self, cmd: int) -> None: ...
    def command_read(self, cmd: int, n: int) -> bytes: ...


def crc4(prom: list[int] | tuple[int, ...]) -> int:
    """CRC-4 of the eight 16-bit PROM words (AN520): the CRC nibble itself counts as zero."""
    n_rem = 0
    words = list(prom)
    words[7] &= 0xFF00
    for cnt in range(16):
        w = words[cnt >> 1]
        n_rem ^= (w & 0x00FF) if cnt & 1 else (w >> 8)
        for _ in range(8):
            n_rem = ((n_rem << 1) ^ 0x3000) if n_rem & 0x8000 else (n_rem << 1)
            n_rem &= 0xFFFF
    return (n_rem >> 12) & 0xF


def compensate(c: tuple[int, ...], d1: int, d2: int) -> tuple[int, int]:
    """Pressure (Pa, = 0.01 mbar) and temperature (0.01 deg C) from raw D1, D2 (DS p. 7-8).

    ``c`` is the PROM words, C1..C6 at indices 1..6. Integer arithmetic as the datasheet
    gives it, with its powers of two as shifts; second-order terms below 20 deg C.
    """
    c1, c2, c3, c4, c5, c6 = c[1], c[2], c[3], c[4], c[5], c[6]
    dt = d2 - (c5 << 8)
    temp = 2000 + ((dt * c6) >> 23)
    off = (c2 << 16) + ((c4 * dt) >> 7)
    sens = (c1 << 15) + ((c3 * dt) >> 8)
    if temp < 2000:  # DS p. 8, "low temperature"
        t2 = (dt * dt) >> 31
        k = temp - 2000
        off2 = (5 * k * k) >> 1
        sens2 = (5 * k * k) >> 2
        if temp < -1500:  # "very low temperature"
            k = temp + 1500
            off2 += 7 * k * k
            sens2 += (11 * k * k) >> 1
        temp -= t2
        off -= off2
        sens -= sens2
    p = (((d1 * sens) >> 21) - off) >> 15
    return p, temp


@dataclass(frozen=True, slots=True)
class Ms5611Config:
    osr: int = 4096  # 0.012 mbar RMS at 4096 (DS "Performance specifications")
    temperature_every: int = 1  # one D2 per this many D1 (temperature moves slowly)
    stuck_window_s: float = 0.5  # identical D1 for this long = STUCK
    stale_fail_s: float = 0.5  # no sample for this long while answering = FAILED

    def __post_init__(self) -> None:
        if self.osr not in OSR_CODE:
            raise HalError(f"osr {self.osr} not one of {sorted(OSR_CODE)}")
        if self.temperature_every < 1:
            raise HalError("temperature_every must be >= 1")


_RESET, _RESET_WAIT, _PROM, _START_D2, _WAIT_D2, _START_D1, _WAIT_D1, _FAILED = range(8)


class Ms5611(BusDriver):
    """:class:`hal.interfaces.Barometer` for one MS5611; ``read()`` does at most two small
    transactions (ADC read + next conversion command) and only when a conversion is due."""

    def __init__(
        self,
        io: CommandIo,
        clock: Clock,
        config: Ms5611Config | None = None,
        device_id: int = 0,
        name: str = "ms5611",
    ) -> None:
        super().__init__(name, clock)
        self.io = io
        self.cfg = cfg = config or Ms5611Config()
        self.device_id = device_id
        self.conv_ns = CONVERSION_NS[cfg.osr]
        self.cmd_d1 = CMD_CONVERT_D1 | OSR_CODE[cfg.osr]
        self.cmd_d2 = CMD_CONVERT_D2 | OSR_CODE[cfg.osr]
        self.state = _RESET
        self.deadline_ns = 0
        self.conv_start_ns = 0
        self.prom: tuple[int, ...] = ()
        self.d2 = 0
        self.d1_count = 0
        self.last_d1 = -1
        self.same_since_ns = 0
        self.last_sample_ns = 0
        self.prom_attempts = 0
        self._prom_words: list[int] = []
        self.out_of_range = False

    def _cmd(self, cmd: int) -> bool:
        return self._io(self._command, cmd, 0) is not FAIL

    def _command(self, cmd: int, _unused: int) -> None:
        self.io.command(cmd)

    def _cread(self, cmd: int, n: int) -> bytes | None:
        out = self._io(self.io.command_read, cmd, n)
        return None if out is FAIL else out

    def on_failed(self) -> None:
        self.state = _FAILED
        self._prom_words.clear()

    def _adc(self) -> int | None:
        d = self._cread(CMD_ADC_READ, 3)
        if d is None:
            return None
        return (d[0] << 16) | (d[1] << 8) | d[2]

    def step(self) -> None:
        """Start-up (reset, PROM) and recovery; ``read()`` calls it while not running."""
        now = self.clock.monotonic_ns()
        h = self.h
        st = self.state
        if st == _FAILED:
            if h.flags & HF.IDENTITY:
                return  # refused at start-up (bad PROM): not a device to fly with
            if self.recovery_due(now):
                try:
                    self.io.command(CMD_RESET)
                except BusError as exc:
                    h.count_error(exc)
                    return
                self.recovered()
                self.state = _RESET_WAIT
                self.deadline_ns = now + RESET_NS
                h.set(HF.STARTING, True)
            return
        if st == _RESET:
            if self._cmd(CMD_RESET):
                self.state = _RESET_WAIT
                self.deadline_ns = now + RESET_NS
            return
        if st == _RESET_WAIT and now >= self.deadline_ns:
            self.state = _PROM
            st = _PROM
        if st == _PROM:
            # two PROM words per call: a recovery in flight stays a few transfers a tick
            words = self._prom_words
            for _ in range(2):
                i = len(words)
                d = self._cread(CMD_PROM_READ + 2 * i, 2)
                if d is None:
                    words.clear()
                    return
                words.append((d[0] << 8) | d[1])
            if len(words) < 8:
                return
            words = list(words)
            self._prom_words.clear()
            if crc4(words) != words[7] & 0xF or all(w == words[0] for w in words):
                h.crc_errors += 1
                self.prom_attempts += 1
                h.last_error = (
                    f"PROM CRC-4 mismatch (read 0x{words[7] & 0xF:x}, computed 0x{crc4(words):x})"
                )
                if self.prom_attempts >= 3:
                    h.identity_errors += 1
                    h.set(HF.IDENTITY, True)
                    self.state = _FAILED
                    self.failed_at_ns = now or 1
                return
            h.set(HF.IDENTITY, False)
            self.prom_attempts = 0
            self.prom = tuple(words)
            self.state = _START_D2
            self.last_sample_ns = now
            self.same_since_ns = now

    def read(self) -> BaroSample | None:
        st = self.state
        if st < _START_D2 or st == _FAILED:
            self.step()
            if self.state < _START_D2 or self.state == _FAILED:
                return None
            st = self.state
        now = self.clock.monotonic_ns()
        h = self.h
        if now - self.last_sample_ns > self.cfg.stale_fail_s * 1e9:
            # answering the bus but producing nothing (ADC reads of 0): treat as failed
            h.set(HF.STALE, True)
            if not h.flags & HF.FAILED:
                h.set(HF.FAILED, True)
                self.failed_at_ns = now or 1
                self.state = _FAILED
            return None
        if st == _START_D2:
            if self._cmd(self.cmd_d2):
                self.conv_start_ns = now
                self.state = _WAIT_D2
            return None
        if st == _START_D1:
            if self._cmd(self.cmd_d1):
                self.conv_start_ns = now
                self.state = _WAIT_D1
            return None
        if now - self.conv_start_ns < self.conv_ns:
            return None
        raw = self._adc()
        if raw is None:
            self.state = _START_D2 if st == _WAIT_D2 else _START_D1
            return None
        if raw == 0:
            h.bus_errors += 1
            h.last_error = "ADC read 0 (conversion not finished or interrupted)"
            self.state = _START_D2 if st == _WAIT_D2 else _START_D1
            return None
        if st == _WAIT_D2:
            self.d2 = raw
            self.d1_count = 0
            if self._cmd(self.cmd_d1):
                self.conv_start_ns = now
                self.state = _WAIT_D1
            else:
                self.state = _START_D1
            return None
        # D1 done: compute, then start the next conversion right away
        t_mid = self.conv_start_ns + self.conv_ns // 2
        self.d1_count += 1
        nxt = self.cmd_d2 if self.d1_count >= self.cfg.temperature_every else self.cmd_d1
        if self._cmd(nxt):
            self.conv_start_ns = now
            self.state = _WAIT_D2 if nxt == self.cmd_d2 else _WAIT_D1
        else:
            self.state = _START_D2 if nxt == self.cmd_d2 else _START_D1
        p, t = compensate(self.prom, raw, self.d2)
        pressure = float(p)
        temp_c = t * 0.01
        if raw == self.last_d1:
            if now - self.same_since_ns > self.cfg.stuck_window_s * 1e9:
                if not h.flags & HF.STUCK:
                    h.stuck_events += 1
                h.set(HF.STUCK, True)
        else:
            self.same_since_ns = now
            h.set(HF.STUCK, False)
        self.last_d1 = raw
        oor = not (P_MIN_PA <= pressure <= P_MAX_PA and T_MIN_C <= temp_c <= T_MAX_C)
        if oor and not self.out_of_range:
            h.range_events += 1
        self.out_of_range = oor
        h.set(HF.OUT_OF_RANGE, oor)
        h.set(HF.STALE, False)
        h.set(HF.STARTING, False)
        h.samples += 1
        self.last_sample_ns = now
        return BaroSample(t_mid, self.device_id, pressure, temp_c)

    def health(self) -> Health:
        return self.h.state()

    def close(self) -> None:
        close = getattr(self.io, "close", None)
        if close is not None:
            close()
