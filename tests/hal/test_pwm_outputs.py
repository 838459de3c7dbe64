"""Servo/ESC outputs, the PCA9685 driver and sysfs PWM against the fake kernel tree."""

import errno
import math
import os

import pytest

from hal.drivers.nxp.pca9685 import Pca9685, prescale_for
from hal.drivers.pwm_outputs import (
    EscBank,
    EscChannel,
    PcaPulse,
    ServoBank,
    ServoChannel,
    SysfsPulse,
    deflection_of_pulse,
)
from hal.errors import HalError
from hal.interfaces import EscOutputs, ServoOutputs
from hal.linux.i2c import I2cBus, I2cRegisters
from hal.linux.pwm import SysfsPwm
from hal.types import Health
from sil.emulated.bus import FakeI2c
from sil.emulated.pca9685 import Pca9685Emulator
from sil.emulated.sysfs_pwm import FakeSysfsPwm
from tests.hal.hal_rig import Clock


class _Rec:
    label = "rec"

    def __init__(self):
        self.pulses = []

    def set_pulse_us(self, p):
        self.pulses.append(p)


def test_servo_mapping_trim_reversal_limits():
    c = ServoChannel("roll", 0, 50.0, 1500.0, 1100.0, 1900.0, 636.6, 20.0, False, 0.349)
    assert c.pulse_us(0.0) == 1520.0
    assert c.pulse_us(0.1) == pytest.approx(1520.0 + 63.66)
    assert c.pulse_us(1.0) == pytest.approx(1520.0 + 0.349 * 636.6)  # throw limit
    assert c.pulse_us(float("nan")) == 1520.0
    r = ServoChannel("roll", 0, 50.0, 1500.0, 1100.0, 1900.0, 636.6, 0.0, True, 0.349)
    assert r.pulse_us(0.1) == pytest.approx(1500.0 - 63.66)
    assert deflection_of_pulse(r, r.pulse_us(0.2)) == pytest.approx(0.2)
    narrow = ServoChannel("p", 1, 333.0, 1500.0, 1400.0, 1600.0, 636.6)
    assert narrow.pulse_us(0.3) == 1600.0  # pulse limit wins
    with pytest.raises(HalError, match="rate_hz"):
        ServoChannel("bad", 0, 400.0)
    with pytest.raises(HalError, match="period"):
        ServoChannel("bad", 0, 333.0, 1500.0, 1000.0, 3100.0)


def test_servo_bank_uses_the_allocation_index():
    a, b = _Rec(), _Rec()
    bank = ServoBank([(ServoChannel("pitch", 1), a), (ServoChannel("roll", 0), b)])
    assert isinstance(bank, ServoOutputs)
    bank.write([0.1, -0.1])
    assert a.pulses[-1] == pytest.approx(1500.0 - 63.66)
    assert b.pulses[-1] == pytest.approx(1500.0 + 63.66)
    bank.safe()
    assert a.pulses[-1] == b.pulses[-1] == 1500.0


def test_esc_pwm_oneshot_arming_and_stop():
    clk = Clock()
    pwm, one = _Rec(), _Rec()
    bank = EscBank(
        [
            (EscChannel("upper", 0), pwm),
            (EscChannel("lower", 1, "oneshot125", 1000.0, 125.0, 125.0, 250.0), one),
        ],
        clk,
        arm_time_s=2.0,
    )
    assert isinstance(bank, EscOutputs)
    bank.write([0.5, 0.5], True)
    assert pwm.pulses[-1] == 1000.0 and one.pulses[-1] == 125.0  # arming window
    assert bank.health() is Health.DEGRADED
    clk.advance_s(2.1)
    bank.write([0.5, 0.5], True)
    assert pwm.pulses[-1] == 1500.0 and one.pulses[-1] == 187.5
    assert bank.health() is Health.OK
    bank.write([1.7, float("nan")], True)
    assert pwm.pulses[-1] == 2000.0 and one.pulses[-1] == 125.0
    bank.write([0.5, 0.5], False)
    assert pwm.pulses[-1] == 1000.0 and one.pulses[-1] == 125.0
    with pytest.raises(HalError, match="rate_hz"):
        EscChannel("x", 0, "pwm", 1000.0)  # 1000 Hz is too fast for 2 ms pulses


def test_pca9685_prescale_pulses_and_one_block_write():
    assert prescale_for(50.0) == 121  # round(25e6 / (4096 * 50)) - 1, datasheet 7.3.5
    assert prescale_for(200.0) == 30  # 0x1E, the reset value (200 Hz)
    assert prescale_for(333.0) == 18  # 321.5 Hz: never faster than the servo's rating
    with pytest.raises(HalError):
        prescale_for(2000.0)
    fake = FakeI2c("/dev/i2c-3")
    emu = Pca9685Emulator()
    fake.attach(0x40, emu)
    clk = Clock()
    chip = Pca9685(I2cRegisters(I2cBus(fake, "/dev/i2c-3"), 0x40), clk, 50.0)
    assert chip.start()
    assert emu.regs[0xFE] == 121 and emu.prescale_ignored == 0
    assert not emu.regs[0x00] & 0x10  # awake
    bank = ServoBank(
        [
            (ServoChannel("roll", 0), PcaPulse(chip, 0)),
            (ServoChannel("pitch", 1), PcaPulse(chip, 1)),
        ],
        [chip],
    )
    before = fake.bytes_moved
    bank.write([0.1, -0.2])
    assert fake.bytes_moved - before == 1 + 1 + 8  # one write: address, register, 2 x 4
    lsb = 1e6 / emu.rate_hz() / 4096
    assert emu.pulse_us(0) == pytest.approx(1563.66, abs=lsb)
    assert emu.pulse_us(1) == pytest.approx(1500 - 127.32, abs=lsb)
    before = fake.bytes_moved
    bank.write([0.1, -0.2])
    assert fake.bytes_moved == before  # unchanged: nothing written


def test_pca9685_missing_chip_fails_health_without_raising():
    fake = FakeI2c("/dev/i2c-3")
    chip = Pca9685(I2cRegisters(I2cBus(fake, "/dev/i2c-3"), 0x40), Clock(), 50.0)
    assert not chip.start()
    bank = ServoBank([(ServoChannel("roll", 0), PcaPulse(chip, 0))], [chip])
    for _ in range(10):
        bank.write([0.0])
    assert chip.health() is Health.FAILED and bank.health() is Health.FAILED


def test_sysfs_pwm_kernel_write_order(tmp_path):
    root = str(tmp_path)
    with FakeSysfsPwm(root, {0: 2}) as fake:
        pwm = SysfsPwm(0, 1, root=root, syscalls=fake)
        pwm.open(2_500_000, 1_000_000)
        ch = SysfsPulse(pwm)
        for p in (1500.0, 1500.0, 1600.0):
            ch.set_pulse_us(p)
        assert fake.violations == []
        assert fake.log == [
            ("pwmchip0/export", "1"),
            ("pwmchip0/pwm1/period", "2500000"),
            ("pwmchip0/pwm1/duty_cycle", "1000000"),
            ("pwmchip0/pwm1/enable", "1"),
            ("pwmchip0/pwm1/duty_cycle", "1500000"),  # repeated 1500 not written again
            ("pwmchip0/pwm1/duty_cycle", "1600000"),
        ]
        pwm.close()
        # re-open an already exported channel (another process): no second export
        pwm2 = SysfsPwm(0, 1, root=root, syscalls=fake)
        pwm2.open(2_500_000, 1_000_000)
        assert [e for e in fake.log if e[0].endswith("export")] == [("pwmchip0/export", "1")]
        assert fake.violations == []
        pwm2.close()


def test_fake_tree_catches_a_wrong_order(tmp_path):
    """The checker is not a rubber stamp: duty before period is reported."""
    root = str(tmp_path)
    with FakeSysfsPwm(root, {0: 1}) as fake:
        fd = fake.open(os.path.join(root, "pwmchip0", "export"), os.O_WRONLY)
        fake.write(fd, b"0\n")
        fake.close(fd)
        fd = fake.open(os.path.join(root, "pwmchip0", "pwm0", "duty_cycle"), os.O_WRONLY)
        with pytest.raises(OSError) as ei:
            fake.write(fd, b"1000000\n")
        fake.close(fd)
        assert ei.value.errno == errno.EINVAL
        assert any("before period" in v for v in fake.violations)


def test_reopen_with_a_shorter_period_lowers_duty_first(tmp_path):
    root = str(tmp_path)
    with FakeSysfsPwm(root, {0: 1}) as fake:
        a = SysfsPwm(0, 0, root=root, syscalls=fake)
        a.open(20_000_000, 1_500_000)  # a 50 Hz servo left behind
        a.close()
        b = SysfsPwm(0, 0, root=root, syscalls=fake)
        b.open(1_000_000, 125_000)  # now a 1 kHz OneShot125 ESC: period < old duty
        assert fake.state[(0, 0)]["period"] == 1_000_000
        assert fake.duty_ns(0, 0) == 125_000 and fake.enabled(0, 0)
        b.close()


def test_missing_pwm_chip_is_one_line_error(tmp_path):
    from hal.errors import BusError

    with pytest.raises(BusError) as ei:
        SysfsPwm(3, 0, root=str(tmp_path)).open(2_500_000, 1_000_000)
    assert "pwmchip3" in str(ei.value) and "\n" not in str(ei.value)
    assert math.isfinite(1.0)
