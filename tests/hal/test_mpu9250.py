"""MPU-9250 + AK8963 driver against the register-level emulator (bus boundary fakes)."""

import errno
import math

import pytest

from hal.drivers.health import HealthFlag
from hal.drivers.invensense.mpu9250 import Mpu9250Config
from hal.interfaces import Imu, Magnetometer
from hal.types import Health
from tests.hal.hal_rig import MpuRig, Truth


def _mean(xs):
    return sum(xs) / len(xs)


def test_start_up_is_non_blocking_and_takes_the_datasheet_waits():
    rig = MpuRig()
    assert isinstance(rig.drv.imu, Imu) and isinstance(rig.drv.mag, Magnetometer)
    imu, _ = rig.tick(60)  # 120 ms: H_RESET wait (100 ms) + 35 ms gyro start-up not over
    assert imu == [] and rig.drv.imu.health() is Health.DEGRADED
    imu, mag = rig.tick(100)
    assert imu and rig.drv.imu.health() is Health.OK
    assert mag and rig.drv.mag.health() is Health.OK
    assert rig.emu.speed_violations == 0  # configuration always at <= 1 MHz


@pytest.mark.parametrize("bus", ["spi", "i2c"])
def test_scaling_and_rotation_round_trip(bus):
    truth = Truth(noise=False, gyro=(0.1, -0.2, 0.3), accel=(0.5, -0.4, -9.7))
    rig = MpuRig(
        rotation=(180.0, 0.0, 90.0),
        bus=bus,
        truth=truth,
        config=Mpu9250Config(spi=bus == "spi", stuck_window_s=10.0),
    )
    _, mag = rig.tick(150)
    imu, _ = rig.tick(50)
    s = imu[-1]
    glsb = math.radians(1.0 / 65.5)  # +-500 dps
    alsb = 9.80665 / 4096.0  # +-8 g
    for got, want in zip((s.gyro_x_rad_s, s.gyro_y_rad_s, s.gyro_z_rad_s), truth.gyro, strict=True):
        assert abs(got - want) <= glsb
    for got, want in zip(
        (s.accel_x_m_s2, s.accel_y_m_s2, s.accel_z_m_s2), truth.accel, strict=True
    ):
        assert abs(got - want) <= alsb
    assert abs(s.temperature_c - truth.temperature_c) < 0.01
    m = mag[-1]
    for got, want in zip((m.x_gauss, m.y_gauss, m.z_gauss), truth.field, strict=True):
        assert abs(got - want) <= 0.0015 * 1.5  # one 16-bit LSB after ASA


def test_rotation_is_applied_once_and_a_wrong_mounting_shows():
    """Emulator mounted per board, driver told 'no rotation': the level vehicle's -g appears
    on +z (chip Z up), which is exactly what a wrong board file would give."""
    from hal.drivers.mounting import ImuMounting, Mounting

    rig = MpuRig(rotation=(180.0, 0.0, 0.0), truth=Truth(accel=(0.0, 0.0, -9.80665)))
    rig.drv.mounting = ImuMounting(Mounting(), Mounting())
    rig.boot()
    imu, _ = rig.tick(10)
    assert imu[-1].accel_z_m_s2 > 9.0


def test_fifo_frames_are_averaged_and_timestamped_at_their_mean():
    rig = MpuRig()
    rig.boot()
    rig.tick(5)
    t_read = rig.clock.t + 2_000_000
    imu, _ = rig.tick(1)
    # 2 frames at 1 kHz in a 2 ms tick: mean age 1 ms
    assert imu[-1].timestamp_ns == t_read - 1_000_000
    imu, _ = rig.tick(1, dt_s=0.004)  # 4 frames
    assert imu[-1].timestamp_ns == rig.clock.t - 2_000_000
    stamps = [s.timestamp_ns for s in rig.tick(20)[0]]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))


def test_poll_mode_reads_data_ready():
    rig = MpuRig(config=Mpu9250Config(mode="poll"))
    rig.boot()
    imu, _ = rig.tick(20)
    assert len(imu) == 20
    assert abs(_mean([s.accel_z_m_s2 for s in imu]) - (-9.7)) < 0.02


def test_eio_burst_is_retried_within_budget():
    rig = MpuRig()
    rig.boot()
    rig.faults.fail_next(2, errno.EIO)
    imu, _ = rig.tick(1)
    assert len(imu) == 1  # two failures, third attempt succeeded
    h = rig.drv.h
    assert h.bus_errors == 2 and h.retries == 2 and h.failures == 0
    assert rig.drv.imu.health() is Health.DEGRADED  # errors seen recently
    imu, _ = rig.tick(20)  # 32 clean operations clear it
    assert imu and rig.drv.imu.health() is Health.OK


def test_timeouts_counted_and_no_exception_escapes():
    rig = MpuRig()
    rig.boot()
    rig.faults.fail_next(6, errno.ETIMEDOUT)
    imu, _ = rig.tick(2)
    h = rig.drv.h
    assert h.timeouts == 6 and h.failures == 2
    assert rig.drv.imu.health() is not Health.FAILED  # 2 < fail_after
    imu, _ = rig.tick(5)
    assert imu


def test_wrong_who_am_i_refused():
    rig = MpuRig(who_am_i=0x70)  # an MPU-6500: no magnetometer inside
    rig.tick(300)
    assert rig.drv.h.flags & HealthFlag.IDENTITY
    assert rig.drv.imu.health() is Health.FAILED
    assert "0x70" in rig.drv.h.last_error
    assert rig.drv.imu.read() is None


def test_wrong_ak8963_identity_fails_only_the_magnetometer():
    rig = MpuRig(wia=0x00)
    rig.tick(300)
    assert rig.drv.mag.health() is Health.FAILED
    assert rig.drv.imu.health() is Health.OK


def test_stuck_data_flagged_then_cleared():
    rig = MpuRig()
    rig.boot()
    rig.tick(10)
    rig.emu.stuck = True
    rig.tick(20)  # 40 ms of identical frames > 20 ms window
    assert rig.drv.h.flags & HealthFlag.STUCK
    assert rig.drv.imu.health() is Health.DEGRADED and rig.drv.h.stuck_events == 1
    rig.emu.stuck = False
    rig.tick(3)
    assert not rig.drv.h.flags & HealthFlag.STUCK


def test_saturation_flagged_out_of_range():
    rig = MpuRig(truth=Truth(accel=(0.0, 0.0, -100.0)))  # > 8 g
    rig.boot()
    imu, _ = rig.tick(5)
    assert rig.drv.h.flags & HealthFlag.OUT_OF_RANGE
    assert imu[-1].accel_z_m_s2 == pytest.approx(-8 * 9.80665, rel=1e-3)


def test_config_drift_is_re_applied():
    rig = MpuRig()
    rig.boot()
    rig.emu.regs[0x1B] = 0x18  # someone set +-2000 dps
    rig.tick(200)
    assert rig.drv.h.config_fixes >= 1
    assert rig.emu.regs[0x1B] == 0x08
    imu, _ = rig.tick(5)
    assert abs(imu[-1].gyro_z_rad_s - 0.3) < 0.01  # the +-500 dps scale holds again


def test_fifo_overflow_resets_and_recovers():
    rig = MpuRig()
    rig.boot()
    rig.clock.advance_s(0.6)  # the loop stalled: FIFO full, frames wrapped
    assert rig.drv.imu.read() is None
    assert rig.drv.h.fifo_overflows == 1
    imu, _ = rig.tick(3)
    assert imu and not rig.drv.h.flags & HealthFlag.FIFO_OVERFLOW


def test_device_vanishing_mid_flight_and_coming_back():
    rig = MpuRig(bus="i2c", config=Mpu9250Config(spi=False))
    rig.boot()
    rig.tick(5)
    rig.faults.vanish()  # NAK on every transfer
    imu, _ = rig.tick(10)
    assert not imu
    assert rig.drv.imu.health() is Health.FAILED
    assert rig.drv.mag.health() is Health.FAILED
    rig.faults.restore()
    rig.tick(400)  # re-probe every 0.5 s, then the full start-up again
    assert rig.drv.h.recoveries == 1
    assert rig.drv.imu.health() is Health.OK
    imu, _ = rig.tick(5)
    assert imu


def test_spi_device_vanishing_reads_ones_and_fails():
    rig = MpuRig()
    rig.boot()
    rig.faults.vanish()  # SPI: MISO floats high, no errno at all
    rig.tick(200)
    assert rig.drv.imu.health() is Health.FAILED


def test_magnetometer_overflow_flagged():
    rig = MpuRig(truth=Truth(field=(60.0, 0.0, 0.0)))  # 6000 uT > 4912 uT range
    rig.boot()
    _, mag = rig.tick(50)
    assert not mag
    assert rig.drv.mag_h.flags & HealthFlag.OUT_OF_RANGE
