"""MS5611 driver: datasheet compensation, PROM CRC-4, the conversion state machine, faults."""

import errno

import pytest

from hal.drivers.health import HealthFlag
from hal.drivers.meas.ms5611 import CONVERSION_NS, Ms5611Config, compensate, crc4
from hal.interfaces import Barometer
from hal.types import Health
from sil.emulated.ms5611 import EXAMPLE_PROM, Ms5611Emulator, prom_with_crc
from tests.hal.hal_rig import BaroRig, Truth


def test_datasheet_worked_example():
    # MS5611-01BA03 datasheet p. 7: D1 = 9085466, D2 = 8569150 -> 2007 (20.07 C), 100009 Pa
    assert compensate(EXAMPLE_PROM, 9085466, 8569150) == (100009, 2007)


def test_second_order_compensation_below_20c():
    c = EXAMPLE_PROM
    d2 = 8569150 - 600_000  # well below 20 C
    dt = d2 - (c[5] << 8)
    temp1 = 2000 + ((dt * c[6]) >> 23)
    assert temp1 < 2000
    p, t = compensate(c, 9085466, d2)
    assert t == temp1 - ((dt * dt) >> 31)  # T2 = dT^2 / 2^31
    # very low temperature branch (< -15 C) is continuous with the low one at -15 C
    lo = [compensate(c, 9085466, x)[1] for x in range(6_000_000, 8_600_000, 50_000)]
    assert lo == sorted(lo)  # monotonic in D2 across both branches


def test_crc4_against_an520_and_bit_flips():
    prom = prom_with_crc(EXAMPLE_PROM)
    assert crc4(prom) == prom[7] & 0xF
    for word in range(7):
        for bit in (0, 7, 15):
            bad = list(prom)
            bad[word] ^= 1 << bit
            assert crc4(bad) != prom[7] & 0xF or word == 7


def test_reads_pressure_and_temperature_through_conversions():
    rig = BaroRig(truth=Truth(pressure_pa=95000.0, temperature_c=12.5))  # 2 Pa noise
    assert isinstance(rig.drv, Barometer)
    out = rig.tick(500)  # 1 s
    assert 45 <= len(out) <= 55  # D2 + D1 at OSR 4096, 10 ms each at a 2 ms tick
    s = out[-1]
    assert sum(x.pressure_pa for x in out) / len(out) == pytest.approx(95000.0, abs=1.5)
    assert s.temperature_c == pytest.approx(12.5, abs=0.01)
    assert rig.drv.health() is Health.OK
    # the driver never read the ADC before a conversion was done (no zero reads)
    assert rig.drv.h.bus_errors == 0 and "ADC read 0" not in rig.drv.h.last_error


def test_conversion_wait_uses_the_osr_time():
    rig = BaroRig(config=Ms5611Config(osr=1024))
    out = rig.tick(1000, dt_s=0.001)
    # 2.28 ms conversions polled at 1 ms: 3 ms each, D1+D2 = 6 ms -> ~166 Hz
    assert 150 <= len(out) <= 170
    assert CONVERSION_NS[1024] == 2_280_000


def test_timestamp_is_mid_conversion():
    rig = BaroRig()
    rig.tick(100)
    t_before = rig.clock.t
    out = []
    while not out:
        out = rig.tick(1)
    assert t_before - 20_000_000 < out[0].timestamp_ns < rig.clock.t


def test_bad_prom_refused_at_start_up():
    prom = list(prom_with_crc(EXAMPLE_PROM))
    prom[3] ^= 0x0100
    rig = BaroRig(prom=tuple(prom))
    rig.tick(50)
    assert rig.drv.h.flags & HealthFlag.IDENTITY
    assert rig.drv.health() is Health.FAILED and rig.drv.h.crc_errors == 3
    assert rig.drv.read() is None


def test_eio_burst_and_vanishing_device():
    rig = BaroRig()
    rig.tick(100)
    rig.faults.fail_next(2, errno.EIO)
    rig.tick(20)
    assert rig.drv.h.bus_errors == 2 and rig.drv.health() is not Health.FAILED
    rig.faults.vanish()
    rig.tick(50)
    assert rig.drv.health() is Health.FAILED
    rig.faults.restore()
    out = rig.tick(400)
    assert rig.drv.h.recoveries >= 1 and out and rig.drv.health() is Health.OK


def test_stuck_and_out_of_range():
    rig = BaroRig(truth=Truth(pressure_pa=101325.0))
    rig.tick(50)
    rig.emu.stuck = True
    rig.tick(400)
    assert rig.drv.h.flags & HealthFlag.STUCK and rig.drv.health() is Health.DEGRADED
    rig2 = BaroRig(truth=Truth(pressure_pa=500.0, noise=False))  # below 10 mbar
    rig2.tick(100)
    assert rig2.drv.h.flags & HealthFlag.OUT_OF_RANGE


def test_emulator_gives_zero_for_early_or_repeated_adc_read():
    from tests.hal.hal_rig import Clock

    clk = Clock()
    emu = Ms5611Emulator(clk, Truth().baro)
    emu.i2c_write(b"\x48")  # D1, OSR 4096
    emu.i2c_write(b"\x00")
    assert emu.i2c_read(3) == b"\x00\x00\x00"  # too early
    emu.i2c_write(b"\x48")
    clk.advance_s(0.01)
    emu.i2c_write(b"\x00")
    assert emu.i2c_read(3) != b"\x00\x00\x00"
    emu.i2c_write(b"\x00")
    assert emu.i2c_read(3) == b"\x00\x00\x00"  # repeated


def test_spi_variant():
    from hal.drivers.meas.ms5611 import Ms5611
    from hal.linux.spi import SpiBus, SpiCommands
    from sil.emulated.bus import FakeSpi
    from tests.hal.hal_rig import Clock

    clk = Clock()
    truth = Truth(pressure_pa=100500.0, temperature_c=-20.0)  # second-order branch too
    emu = Ms5611Emulator(clk, truth.baro)
    drv = Ms5611(SpiCommands(SpiBus(FakeSpi(emu), "/dev/spidev1.1", 10_000_000, 0)), clk)
    drv.h.budget_ns = 10**12
    out = []
    for _ in range(500):
        clk.advance_s(0.002)
        s = drv.read()
        if s is not None:
            out.append(s)
    assert len(out) > 40 and drv.health() is Health.OK
    assert sum(x.pressure_pa for x in out) / len(out) == pytest.approx(100500.0, abs=1.5)
    assert out[-1].temperature_c == pytest.approx(-20.0, abs=0.02)
