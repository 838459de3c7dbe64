"""Register-level PCA9685 (datasheet rev 4): MODE1/MODE2, LEDn, ALL_LED, PRE_SCALE.

Auto-increment (MODE1.AI) over the LED registers, PRE_SCALE writes ignored unless SLEEP
(7.3.5), full-on/full-off bits (7.3.3). :meth:`pulse_us` decodes what a channel outputs,
so a SIL actuator model can be driven from the chip's registers.
"""

from __future__ import annotations

OSC_HZ = 25_000_000.0


class Pca9685Emulator:
    def __init__(self, osc_hz: float = OSC_HZ) -> None:
        self.osc_hz = osc_hz
        self.regs = bytearray(256)
        self.regs[0x00] = 0x11  # MODE1 reset value: SLEEP | ALLCALL
        self.regs[0x01] = 0x04  # MODE2 reset value: OUTDRV
        self.regs[0xFE] = 0x1E  # PRE_SCALE reset value (200 Hz)
        for ch in range(16):
            self.regs[0x06 + 4 * ch + 3] = 0x10  # LEDn_OFF_H full off
        self.pointer = 0
        self.prescale_ignored = 0

    def _write(self, reg: int, v: int) -> None:
        if reg == 0xFE and not self.regs[0x00] & 0x10:
            self.prescale_ignored += 1  # 7.3.5: only while SLEEP = 1
            return
        if reg == 0x00:
            v &= 0x7F  # writing RESTART = 1 restarts the PWM; the bit then reads 0 (7.3.1.1)
        self.regs[reg] = v

    def i2c_write(self, data: bytes) -> None:
        reg = data[0]
        ai = bool(self.regs[0x00] & 0x20)
        self.pointer = reg
        for v in data[1:]:
            self._write(reg, v)
            if ai:
                reg = (reg + 1) & 0xFF

    def i2c_read(self, n: int) -> bytes:
        r = self.pointer
        ai = bool(self.regs[0x00] & 0x20)
        out = bytearray(n)
        for i in range(n):
            out[i] = self.regs[r]
            if ai:
                r = (r + 1) & 0xFF
        return bytes(out)

    def rate_hz(self) -> float:
        return self.osc_hz / (4096.0 * (self.regs[0xFE] + 1))

    def pulse_us(self, ch: int) -> float:
        """High time of channel ``ch`` in us (0 when asleep or full off)."""
        r = self.regs
        if r[0x00] & 0x10:
            return 0.0
        b = 0x06 + 4 * ch
        on = r[b] | ((r[b + 1] & 0x0F) << 8)
        off = r[b + 2] | ((r[b + 3] & 0x0F) << 8)
        period_us = 1e6 / self.rate_hz()
        if r[b + 3] & 0x10:
            return 0.0
        if r[b + 1] & 0x10:
            return period_us
        return ((off - on) % 4096) / 4096.0 * period_us
