"""NXP PCA9685 16-channel, 12-bit PWM expander on I2C (datasheet rev 4, 16 April 2015).

Sections followed: 7.3.1 MODE1 (RESTART, AI auto-increment, SLEEP; "It takes 500 us max.
for the oscillator to be up and running once SLEEP bit has been set to logic 0"), 7.3.2
MODE2 (OUTDRV totem pole), 7.3.3 LED output and PWM control (LEDn_ON/OFF, 12-bit, bit 4 of
the _H registers = full on/off), 7.3.5 PWM frequency PRE_SCALE (``round(osc / (4096 *
rate)) - 1``, 3..255, writable only while SLEEP = 1), 7.6 (internal oscillator 25 MHz).

Channels are written with ON = 0 and OFF = the pulse in counts, all changed channels of one
tick in a single auto-increment write spanning them. The one rate is shared by all 16
channels: a board cannot put 50 Hz servos and 400 Hz ESCs on one chip (the board loader
refuses it).
"""

from __future__ import annotations

from hal.drivers.base import FAIL, BusDriver
from hal.drivers.health import HF
from hal.errors import HalError
from hal.interfaces import Clock

MODE1 = 0x00
MODE2 = 0x01
LED0_ON_L = 0x06
PRE_SCALE = 0xFE
MODE1_RESTART = 0x80
MODE1_AI = 0x20
MODE1_SLEEP = 0x10
MODE1_ALLCALL = 0x01
MODE2_OUTDRV = 0x04
OSC_HZ = 25_000_000.0


def prescale_for(rate_hz: float, osc_hz: float = OSC_HZ) -> int:
    """PRE_SCALE of 7.3.5, ``round(osc / (4096 rate)) - 1``, one step slower when rounding
    would make the frame rate more than 0.5 % faster than asked (333 Hz would become
    339 Hz; a servo rated for 333 Hz gets 321.5 Hz instead)."""
    p = int(round(osc_hz / (4096.0 * rate_hz))) - 1
    if osc_hz / (4096.0 * (p + 1)) > rate_hz * 1.005:
        p += 1
    actual = osc_hz / (4096.0 * (p + 1))
    if not 3 <= p <= 255 or abs(actual - rate_hz) > 0.05 * rate_hz:
        raise HalError(f"PCA9685 rate {rate_hz} Hz gives PRE_SCALE {p}, outside 3..255")
    return p


class Pca9685(BusDriver):
    """One PCA9685. ``set_pulse_us`` stages a channel; ``flush`` writes the staged ones."""

    def __init__(
        self,
        io: object,
        clock: Clock,
        rate_hz: float,
        osc_hz: float = OSC_HZ,
        name: str = "pca9685",
        device_id: int = 0,
    ) -> None:
        super().__init__(name, clock)
        self.io = io  # I2cRegisters: read(reg, n), write(reg, v), write_block(reg, data)
        self.osc_hz = osc_hz
        self.prescale = prescale_for(rate_hz, osc_hz)
        self.rate_hz = osc_hz / (4096.0 * (self.prescale + 1))  # the rate actually produced
        self.counts_per_us = 4096.0 * self.rate_hz * 1e-6
        self.device_id = device_id
        self.off = [0] * 16  # staged OFF counts
        self.written = [-1] * 16  # last written OFF counts
        self.used = 0  # bitmask of channels in use
        self.started = False
        self._block = bytearray(64)

    def _wr(self, reg: int, v: int) -> bool:
        return self._io(self.io.write, reg, v) is not FAIL  # type: ignore[attr-defined]

    def start(self) -> bool:
        """Sleep, set the prescaler, wake with auto-increment (7.3.1, 7.3.5). Non-blocking:
        outputs written in the first 500 us simply start once the oscillator runs."""
        d = self._io(self.io.read, MODE1, 2)  # type: ignore[attr-defined]
        if d is FAIL:
            return False
        pre = self._io(self.io.read, PRE_SCALE, 1)  # type: ignore[attr-defined]
        if pre is FAIL:
            return False
        if not d[0] & MODE1_SLEEP and d[0] & MODE1_AI and pre[0] == self.prescale:
            # already running at our rate (a second process, e.g. outputs-safe): do not
            # sleep the chip, which would drop every output for a moment
            ok = d[1] == MODE2_OUTDRV or self._wr(MODE2, MODE2_OUTDRV)
        else:
            ok = self._start_cold()
        if not ok:
            return False
        return self._verify()

    def _start_cold(self) -> bool:
        return (
            self._wr(MODE1, MODE1_SLEEP | MODE1_AI | MODE1_ALLCALL)
            and self._wr(PRE_SCALE, self.prescale)
            and self._wr(MODE2, MODE2_OUTDRV)
            and self._wr(MODE1, MODE1_AI | MODE1_ALLCALL)
        )

    def _verify(self) -> bool:
        h = self.h
        back = self._io(self.io.read, PRE_SCALE, 1)  # type: ignore[attr-defined]
        if back is FAIL or back[0] != self.prescale:
            h.identity_errors += 1
            h.set(HF.IDENTITY, True)
            h.last_error = "PRE_SCALE did not read back (not a PCA9685?)"
            return False
        h.set(HF.IDENTITY, False)
        h.set(HF.STARTING, False)
        self.started = True
        self.written = [-1] * 16
        return True

    def set_pulse_us(self, channel: int, pulse_us: float) -> None:
        c = int(round(pulse_us * self.counts_per_us))
        self.off[channel] = 0 if c < 0 else (4095 if c > 4095 else c)
        self.used |= 1 << channel

    def flush(self) -> bool:
        """Write every changed channel, one I2C write from the lowest to the highest."""
        if not self.started:
            if self.h.flags & HF.FAILED and not self.recovery_due(self.clock.monotonic_ns()):
                return False
            if not self.start():
                return False
            if self.h.flags & HF.FAILED:
                self.recovered()
        off, written = self.off, self.written
        lo = hi = -1
        for ch in range(16):
            if off[ch] != written[ch] and self.used >> ch & 1:
                if lo < 0:
                    lo = ch
                hi = ch
        if lo < 0:
            return True
        blk = self._block
        n = 0
        for ch in range(lo, hi + 1):
            v = off[ch]
            blk[n] = 0
            blk[n + 1] = 0
            blk[n + 2] = v & 0xFF
            blk[n + 3] = v >> 8
            n += 4
        out = self._io(self._write_block, LED0_ON_L + 4 * lo, n)
        if out is FAIL:
            return False
        for ch in range(lo, hi + 1):
            written[ch] = off[ch]
        return True

    def _write_block(self, reg: int, n: int) -> None:
        self.io.write_block(reg, bytes(self._block[:n]))  # type: ignore[attr-defined]

    def on_failed(self) -> None:
        self.started = False

    def bus_time_s(self, channels: int, clock_hz: int = 400_000) -> float:
        return (9 * (2 + 4 * channels) + 2) / clock_hz
