"""Test rigs: a settable clock and one emulated chip behind its real driver."""

from __future__ import annotations

import dataclasses
import random
from dataclasses import dataclass

from hal.drivers.invensense.mpu9250 import Mpu9250, Mpu9250Config
from hal.drivers.meas.ms5611 import Ms5611, Ms5611Config
from hal.drivers.mounting import ImuMounting, Mounting
from hal.linux.i2c import I2cBus, I2cCommands, I2cRegisters
from hal.linux.spi import SpiBus, SpiRegisters
from hal.types import BaroSample, ImuSample, MagSample
from sil.emulated.bus import FakeI2c, FakeSpi
from sil.emulated.mpu9250 import Ak8963Emulator, Mpu9250Emulator
from sil.emulated.ms5611 import Ms5611Emulator


class Clock:
    def __init__(self, t: int = 1_000_000_000) -> None:
        self.t = t

    def monotonic_ns(self) -> int:
        return self.t

    def __call__(self) -> int:
        return self.t

    def advance_s(self, s: float) -> None:
        self.t += int(round(s * 1e9))


@dataclass
class Truth:
    """Body-FRD truth with a little deterministic noise (so data is never stuck)."""

    gyro: tuple[float, float, float] = (0.1, -0.2, 0.3)
    accel: tuple[float, float, float] = (0.5, -0.4, -9.7)
    field: tuple[float, float, float] = (0.21, 0.01, 0.41)  # noqa: F811
    pressure_pa: float = 95000.0
    temperature_c: float = 30.0
    noise: bool = True
    rng: random.Random = dataclasses.field(default_factory=lambda: random.Random(7))

    def _n(self, s: float) -> float:
        return self.rng.gauss(0.0, s) if self.noise else 0.0

    def imu(self, t: int) -> ImuSample:
        g, a = self.gyro, self.accel
        return ImuSample(
            t,
            0,
            g[0] + self._n(1e-3),
            g[1] + self._n(1e-3),
            g[2] + self._n(1e-3),
            a[0] + self._n(5e-3),
            a[1] + self._n(5e-3),
            a[2] + self._n(5e-3),
            self.temperature_c,
        )

    def mag(self, t: int) -> MagSample:
        f = self.field
        return MagSample(t, 0, f[0] + self._n(2e-3), f[1] + self._n(2e-3), f[2] + self._n(2e-3))

    def baro(self, t: int) -> BaroSample:
        return BaroSample(t, 0, self.pressure_pa + self._n(2.0), self.temperature_c)


class MpuRig:
    def __init__(
        self,
        rotation=(180.0, 0.0, 0.0),
        config: Mpu9250Config | None = None,
        who_am_i: int = 0x71,
        wia: int = 0x48,
        bus: str = "spi",
        truth: Truth | None = None,
    ) -> None:
        self.clock = Clock()
        self.truth = truth or Truth()
        mount = ImuMounting(Mounting(rotation), Mounting(rotation))
        self.mag_emu = Ak8963Emulator(self.clock, self.truth.mag, wia=wia)
        self.emu = Mpu9250Emulator(self.clock, self.truth.imu, mount, self.mag_emu, who_am_i)
        self.mag_emu.mount = Mounting(rotation)
        cfg = config or Mpu9250Config(spi=bus == "spi")
        if bus == "spi":
            self.fake = FakeSpi(self.emu)
            self.faults = self.fake.faults
            io = SpiRegisters(SpiBus(self.fake, "/dev/spidev1.0", 1_000_000), 10_000_000, 1_000_000)
        else:
            self.fake = FakeI2c("/dev/i2c-1")
            self.faults = self.fake.attach(0x68, self.emu)
            io = I2cRegisters(I2cBus(self.fake, "/dev/i2c-1"), 0x68)
        self.drv = Mpu9250(io, self.clock, mount, Mounting(rotation), cfg)
        # retries are bounded by attempts here; the wall-clock budget is tested on its own
        # (test_retry_budget) so a loaded test machine cannot change a result
        self.drv.h.budget_ns = 10**12

    def tick(self, n: int = 1, dt_s: float = 0.002) -> tuple[list, list]:
        imu, mag = [], []
        for _ in range(n):
            self.clock.advance_s(dt_s)
            s = self.drv.imu.read()
            if s is not None:
                imu.append(s)
            m = self.drv.mag.read()
            if m is not None:
                mag.append(m)
        return imu, mag

    def boot(self) -> None:
        self.tick(150)


class BaroRig:
    def __init__(self, prom=None, truth: Truth | None = None, config: Ms5611Config | None = None):
        self.clock = Clock()
        self.truth = truth or Truth()
        self.emu = Ms5611Emulator(self.clock, self.truth.baro, prom)
        self.bus = FakeI2c("/dev/i2c-3")
        self.faults = self.bus.attach(0x77, self.emu)
        self.drv = Ms5611(I2cCommands(I2cBus(self.bus, "/dev/i2c-3"), 0x77), self.clock, config)
        self.drv.h.budget_ns = 10**12

    def tick(self, n: int = 1, dt_s: float = 0.002) -> list[BaroSample]:
        out = []
        for _ in range(n):
            self.clock.advance_s(dt_s)
            s = self.drv.read()
            if s is not None:
                out.append(s)
        return out
