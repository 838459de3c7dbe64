"""Tests against real chips: opt-in, each through an environment variable naming the device
(python-can's ``TEST_SOCKETCAN`` habit). Skipped otherwise, and reported as skipped.

    MCR_TEST_MPU9250_SPI=/dev/spidev1.0      MCR_TEST_MPU9250_I2C=/dev/i2c-1:0x68
    MCR_TEST_MS5611_I2C=/dev/i2c-3:0x77      MCR_TEST_PCA9685_I2C=/dev/i2c-3:0x40
    MCR_TEST_SYSFS_PWM=0:0  (pwmchip:channel; drives a 1500 us pulse: no ESC on it!)
    MCR_TEST_SOCKETCAN=can0 (sends zero RawCommands only)
    MCR_TEST_BOARD=/etc/mcr/board.toml (the whole linux backend; outputs stay safe)
"""

import math
import os
import time

import pytest

from hal.types import Health


def _env(name):
    v = os.environ.get(name)
    if not v:
        pytest.skip(f"{name} not set (real-device test)")
    return v


def _dev_addr(v, default):
    path, _, addr = v.partition(":")
    return path, int(addr, 0) if addr else default


class _Mono:
    monotonic_ns = staticmethod(time.monotonic_ns)


def _run(read, seconds):
    out = []
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        s = read()
        if s is not None:
            out.append(s)
        time.sleep(0.002)
    return out


@pytest.mark.parametrize("bus", ["spi", "i2c"])
def test_mpu9250_real(bus):
    from hal.drivers.invensense.mpu9250 import Mpu9250, Mpu9250Config
    from hal.drivers.mounting import ImuMounting, Mounting

    if bus == "spi":
        from hal.linux.spi import SpiBus, SpiRegisters

        path = _env("MCR_TEST_MPU9250_SPI")
        io = SpiRegisters(SpiBus.open(path, 1_000_000, 3), 10_000_000, 1_000_000)
    else:
        from hal.linux.i2c import I2cBus, I2cRegisters

        path, addr = _dev_addr(_env("MCR_TEST_MPU9250_I2C"), 0x68)
        io = I2cRegisters(I2cBus.open(path), addr)
    drv = Mpu9250(
        io,
        _Mono(),
        ImuMounting(Mounting(), Mounting()),
        Mounting(),
        Mpu9250Config(spi=bus == "spi"),
    )
    _run(drv.imu.read, 0.5)
    samples = _run(drv.imu.read, 1.0)
    mags = _run(drv.mag.read, 0.5)
    assert drv.who_am_i == 0x71 and drv.imu.health() is Health.OK
    assert len(samples) > 300
    g = [math.sqrt(s.accel_x_m_s2**2 + s.accel_y_m_s2**2 + s.accel_z_m_s2**2) for s in samples]
    assert abs(sum(g) / len(g) - 9.81) < 0.6  # at rest on the bench
    assert (
        mags
        and 0.2
        < math.sqrt(mags[-1].x_gauss ** 2 + mags[-1].y_gauss ** 2 + mags[-1].z_gauss ** 2)
        < 0.7
    )


def test_ms5611_real():
    from hal.drivers.meas.ms5611 import Ms5611
    from hal.linux.i2c import I2cBus, I2cCommands

    path, addr = _dev_addr(_env("MCR_TEST_MS5611_I2C"), 0x77)
    drv = Ms5611(I2cCommands(I2cBus.open(path), addr), _Mono())
    out = _run(drv.read, 1.0)
    assert drv.health() is Health.OK and len(out) > 30
    assert 80000 < out[-1].pressure_pa < 108000 and -10 < out[-1].temperature_c < 50


def test_pca9685_real():
    from hal.drivers.nxp.pca9685 import Pca9685
    from hal.linux.i2c import I2cBus, I2cRegisters

    path, addr = _dev_addr(_env("MCR_TEST_PCA9685_I2C"), 0x40)
    chip = Pca9685(I2cRegisters(I2cBus.open(path), addr), _Mono(), 50.0)
    assert chip.start()
    chip.set_pulse_us(0, 1500.0)
    assert chip.flush() and chip.health() is Health.OK


def test_sysfs_pwm_real():
    from hal.linux.pwm import SysfsPwm

    chip, _, ch = _env("MCR_TEST_SYSFS_PWM").partition(":")
    pwm = SysfsPwm(int(chip), int(ch or 0))
    pwm.open(20_000_000, 1_500_000)
    pwm.set_duty_ns(1_500_000)
    pwm.close()


def test_socketcan_real():
    import can

    from hal.drivers.dronecan_esc import DroneCanEscChannel, DroneCanEscs

    bus = can.Bus(interface="socketcan", channel=_env("MCR_TEST_SOCKETCAN"))
    escs = DroneCanEscs(bus, _Mono(), [DroneCanEscChannel("m", 0, 0)])
    escs.safe()
    escs.poll()
    assert escs.h.bus_errors == 0
    bus.shutdown()


def test_board_real():
    from hal.linux.board import create_backend

    hal = create_backend(_env("MCR_TEST_BOARD"))
    try:
        out = _run(hal.imu.read, 0.5)
        assert out and hal.imu.health() is Health.OK
    finally:
        hal.safe_outputs()
        hal.extra["board"].close()
