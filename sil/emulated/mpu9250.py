"""Register-level MPU-9250 (RM-MPU-9250A-00 rev 1.6) with an AK8963 on its auxiliary bus.

What is emulated, as the register map describes it:

* 128 registers, reset values (all 0 but PWR_MGMT_1 = 0x01, WHO_AM_I = 0x71), H_RESET
  (registers read 0 for the 100 ms start-up after it), burst reads and writes with
  auto-increment, except FIFO_R_W (reg 116), which pops the FIFO on every byte;
* the sample clock: internal 1 kHz (DLPF_CFG 1..6) or 8 kHz, divided by 1 + SMPLRT_DIV;
  each sample updates the data registers, sets INT_STATUS.RAW_DATA_RDY (cleared by reading
  INT_STATUS), pushes the FIFO_EN-selected bytes in register order into the 512-byte FIFO
  (full: the oldest bytes are overwritten and INT_STATUS.FIFO_OFLOW is set), and runs the
  I2C master's SLV0 transaction (read into EXT_SENS_DATA or write I2C_SLV0_DO);
* SLEEP stops the sample clock; USER_CTRL FIFO_RST empties the FIFO;
* SPI: bit 7 of the first byte selects read; writes above 1 MHz and reads of non-sensor
  registers above 1 MHz are counted in ``speed_violations`` (PS 7.5), not silently accepted.

Physical values come from ``source(t_ns) -> ImuSample`` (body FRD, SI) and go to chip axes
through the inverse of the board's :class:`~hal.drivers.mounting.ImuMounting`.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable

from hal.drivers.invensense import ak8963 as ak
from hal.drivers.mounting import ImuMounting, Mounting
from hal.types import ImuSample, MagSample

_SENSOR_REGS = set(range(0x3A, 0x61)) | {0x72, 0x73, 0x74}  # readable at 20 MHz (PS 7.5)
G = 9.80665
RAD_TO_DEG = 180.0 / math.pi


def _i16(v: float) -> int:
    r = int(round(v))
    return 32767 if r > 32767 else (-32768 if r < -32768 else r)


class Ak8963Emulator:
    """AK8963 (datasheet MS1356-E-02 section 8) as a register file on the auxiliary bus."""

    def __init__(
        self,
        clock: Callable[[], int],
        source: Callable[[int], MagSample | None] | None,
        asa: tuple[int, int, int] = (176, 177, 165),
        wia: int = ak.WIA_VALUE,
    ) -> None:
        self.clock = clock
        self.source = source
        self.asa = asa
        self.wia = wia
        self.mount = Mounting()  # MPU chip axes; the MPU emulator sets it to the board's
        self.regs = bytearray(0x13)
        self.next_meas_ns = 0
        self.stuck = False
        self.vanished = False
        self.field_override: tuple[float, float, float] | None = None
        self.has_data = False
        self.reset()

    def reset(self) -> None:
        r = self.regs
        r[:] = bytes(len(r))
        r[ak.WIA] = self.wia
        r[0x01] = 0x9A  # INFO (device information, 8.3.2)

    def _mode(self) -> int:
        return self.regs[ak.CNTL1] & 0x0F

    def advance(self, now: int) -> None:
        mode = self._mode()
        if mode not in (0x02, 0x06):  # continuous 1 (8 Hz) / 2 (100 Hz)
            return
        period = 125_000_000 if mode == 0x02 else 10_000_000
        if self.next_meas_ns == 0:
            self.next_meas_ns = now + period
        while self.next_meas_ns <= now:
            self._measure(self.next_meas_ns)
            self.next_meas_ns += period

    def _measure(self, t: int) -> None:
        r = self.regs
        if self.stuck and self.has_data:
            r[ak.ST1] |= ak.ST1_DRDY  # a "new" sample with identical data
            return
        if self.field_override is not None:
            bx, by, bz = self.field_override
        else:
            s = self.source(t) if self.source is not None else None
            if s is None:
                return
            bx, by, bz = s.x_gauss, s.y_gauss, s.z_gauss
        # body FRD -> MPU chip axes -> AK8963 axes (x_ak = y_mpu, y_ak = x_mpu, z_ak = -z_mpu)
        mx, my, mz = self.mount.invert(bx, by, bz)
        hx, hy, hz = my, mx, -mz
        k = ak.GAUSS_PER_LSB_16BIT
        sixteen = bool(r[ak.CNTL1] & 0x10)
        lsb = k if sixteen else 4 * k
        lim = 32760 if sixteen else 8190
        vals = []
        hofl = False
        for h, a in zip((hx, hy, hz), self.asa, strict=True):
            v = h / ak.asa_factor(a) / lsb
            if abs(h) > ak.RANGE_UT / 100.0:
                hofl = True
            vals.append(max(-lim, min(lim, int(round(v)))))
        if r[ak.ST1] & ak.ST1_DRDY:
            r[ak.ST1] |= 0x02  # DOR: the previous sample was never read
        struct.pack_into("<3h", r, ak.HXL, *vals)
        r[ak.ST2] = (ak.ST2_HOFL if hofl else 0) | (ak.ST2_BITM if sixteen else 0)
        r[ak.ST1] |= ak.ST1_DRDY
        self.has_data = True

    def read(self, reg: int, n: int) -> bytes | None:
        if self.vanished:
            return None
        self.advance(self.clock())
        r = self.regs
        out = bytearray(n)
        for i in range(n):
            a = reg + i
            if ak.ASAX <= a <= ak.ASAX + 2:
                out[i] = self.asa[a - ak.ASAX] if self._mode() == ak.MODE_FUSE_ROM else 0
            elif a < len(r):
                out[i] = r[a]
        if reg <= ak.ST2 < reg + n:  # reading ST2 ends the read: DRDY and DOR clear (6.4.3.2)
            r[ak.ST1] &= ~0x03
        return bytes(out)

    def write(self, reg: int, value: int) -> bool:
        if self.vanished:
            return False
        if reg == ak.CNTL2 and value & 0x01:
            self.reset()
            return True
        if reg == ak.CNTL1:
            self.regs[ak.CNTL1] = value & 0x1F
            self.regs[ak.ST2] = (self.regs[ak.ST2] & ~ak.ST2_BITM) | (value & 0x10)
            self.next_meas_ns = 0
            return True
        return True


class Mpu9250Emulator:
    """The MPU-9250 register file and sample clock; an SPI and I2C target."""

    def __init__(
        self,
        clock: Callable[[], int],
        source: Callable[[int], ImuSample | None],
        mounting: ImuMounting | None = None,
        mag: Ak8963Emulator | None = None,
        who_am_i: int = 0x71,
    ) -> None:
        self.clock = clock
        self.source = source
        self.mounting = mounting or ImuMounting(Mounting(), Mounting())
        self.mag = mag
        if mag is not None:
            mag.mount = self.mounting.gyro
        self.who_am_i = who_am_i
        self.regs = bytearray(128)
        self.fifo = bytearray()
        self.pointer = 0
        self.reset_until_ns = 0
        self.next_sample_ns = 0
        self.speed_violations = 0
        self.samples = 0
        self.stuck = False
        self.accel_override: tuple[float, float, float] | None = None
        self.temperature_c = 30.0
        self._reset_registers()

    # --- reset and time -----------------------------------------------------------------
    def _reset_registers(self) -> None:
        self.regs[:] = bytes(128)
        self.regs[0x6B] = 0x01
        self.regs[0x75] = self.who_am_i
        self.fifo.clear()

    def _period_ns(self) -> int:
        r = self.regs
        dlpf = r[0x1A] & 0x07
        fchoice_b = r[0x1B] & 0x03
        internal = 1000 if (fchoice_b == 0 and 1 <= dlpf <= 6) else 8000
        div = (1 + r[0x19]) if internal == 1000 else 1
        return 1_000_000_000 * div // internal

    def advance(self, now: int) -> None:
        """Run the sample clock up to ``now`` (at most 64 samples are generated per call)."""
        if now < self.reset_until_ns or self.regs[0x6B] & 0x40:
            self.next_sample_ns = 0
            return
        period = self._period_ns()
        if self.next_sample_ns == 0:
            self.next_sample_ns = now + period
            return
        if now - self.next_sample_ns > 64 * period:
            self.next_sample_ns = now - 64 * period
        while self.next_sample_ns <= now:
            self._sample(self.next_sample_ns)
            self.next_sample_ns += period

    def _sample(self, t: int) -> None:
        r = self.regs
        self.samples += 1
        if not self.stuck or self.samples < 2:
            s = self.source(t)
            if s is not None:
                gfs = (r[0x1B] >> 3) & 3
                afs = (r[0x1C] >> 3) & 3
                glsb = (131.0, 65.5, 32.8, 16.4)[gfs] * RAD_TO_DEG  # LSB per rad/s
                alsb = (16384.0, 8192.0, 4096.0, 2048.0)[afs] / G  # LSB per m/s^2
                m = self.mounting
                gx, gy, gz = m.gyro.invert(s.gyro_x_rad_s, s.gyro_y_rad_s, s.gyro_z_rad_s)
                if self.accel_override is not None:
                    ax, ay, az = m.accel.invert(*self.accel_override)
                else:
                    ax, ay, az = m.accel.invert(s.accel_x_m_s2, s.accel_y_m_s2, s.accel_z_m_s2)
                temp = s.temperature_c if math.isfinite(s.temperature_c) else self.temperature_c
                struct.pack_into(
                    ">7h",
                    r,
                    0x3B,
                    _i16(ax * alsb),
                    _i16(ay * alsb),
                    _i16(az * alsb),
                    _i16((temp - 21.0) * 333.87),
                    _i16(gx * glsb),
                    _i16(gy * glsb),
                    _i16(gz * glsb),
                )
        r[0x3A] |= 0x01  # RAW_DATA_RDY_INT
        # I2C master, SLV0 (RM regs 37-39, 99): one transaction per sample
        if r[0x6A] & 0x20 and r[0x27] & 0x80 and self.mag is not None:
            addr = r[0x25] & 0x7F
            length = r[0x27] & 0x0F
            if addr == ak.I2C_ADDR:
                if r[0x25] & 0x80:
                    d = self.mag.read(r[0x26], length)
                    if d is None:
                        r[0x36] |= 0x01  # I2C_SLV0_NACK
                    else:
                        r[0x49 : 0x49 + length] = d
                elif not self.mag.write(r[0x26], r[0x63]):
                    r[0x36] |= 0x01
            else:
                r[0x36] |= 0x01
        # FIFO (RM reg 35, register order)
        en = r[0x23]
        if r[0x6A] & 0x40 and en:
            b = bytearray()
            if en & 0x08:
                b += r[0x3B:0x41]
            if en & 0x80:
                b += r[0x41:0x43]
            if en & 0x40:
                b += r[0x43:0x45]
            if en & 0x20:
                b += r[0x45:0x47]
            if en & 0x10:
                b += r[0x47:0x49]
            if en & 0x01:
                b += r[0x49 : 0x49 + (r[0x27] & 0x0F)]
            fifo = self.fifo
            fifo += b
            if len(fifo) > 512:
                if r[0x1A] & 0x40:  # FIFO_MODE = 1: no more writes when full
                    del fifo[512:]
                else:
                    del fifo[: len(fifo) - 512]
                r[0x3A] |= 0x10  # FIFO_OFLOW_INT

    # --- register access ----------------------------------------------------------------
    def read(self, reg: int, n: int) -> bytes:
        now = self.clock()
        self.advance(now)
        if now < self.reset_until_ns:
            return bytes(n)
        r = self.regs
        out = bytearray(n)
        a = reg
        for i in range(n):
            if a == 0x74:
                fifo = self.fifo
                if fifo:
                    out[i] = fifo[0]
                    del fifo[0]
                else:
                    out[i] = 0xFF  # reading an empty FIFO
                continue
            if a == 0x72:
                out[i] = (len(self.fifo) >> 8) & 0x1F
            elif a == 0x73:
                out[i] = len(self.fifo) & 0xFF
            else:
                out[i] = r[a & 0x7F]
            a += 1
        if reg <= 0x3A < reg + n:
            r[0x3A] &= ~0x11  # reading INT_STATUS clears it (INT_ANYRD_2CLEAR = 0)
        return bytes(out)

    def write(self, reg: int, data: bytes) -> None:
        now = self.clock()
        self.advance(now)
        if now < self.reset_until_ns:
            return
        r = self.regs
        for i, v in enumerate(data):
            a = (reg + i) & 0x7F
            if a == 0x6B and v & 0x80:  # H_RESET
                self._reset_registers()
                self.reset_until_ns = now + 100_000_000
                self.next_sample_ns = 0
                return
            if a == 0x6A:
                if v & 0x04:
                    self.fifo.clear()
                r[a] = v & ~0x07  # reset bits self-clear
                continue
            if a in (0x75, 0x3A, 0x72, 0x73) or 0x3B <= a <= 0x60:
                continue  # read-only
            if a == 0x74:
                continue
            r[a] = v

    # --- bus targets --------------------------------------------------------------------
    def spi_transfer(self, data: bytes, speed_hz: int) -> bytes:
        reg = data[0] & 0x7F
        if data[0] & 0x80:
            if speed_hz > 1_000_000 and reg not in _SENSOR_REGS:
                self.speed_violations += 1
            return b"\x00" + self.read(reg, len(data) - 1)
        if speed_hz > 1_000_000:
            self.speed_violations += 1
        self.write(reg, data[1:])
        return bytes(len(data))

    def i2c_write(self, data: bytes) -> None:
        self.pointer = data[0] & 0x7F
        if len(data) > 1:
            self.write(self.pointer, data[1:])

    def i2c_read(self, n: int) -> bytes:
        return self.read(self.pointer, n)
