"""Bus layer: errno -> typed BusError, periphery-shaped objects at the boundary."""

import errno

import pytest
from periphery import I2CError

from hal.errors import BusError
from hal.linux.bus import BusFault, BusNak, BusTimeout, BusTransferError, bus_error
from hal.linux.i2c import I2cBus, I2cCommands, I2cRegisters
from hal.linux.spi import SpiBus, SpiRegisters
from sil.emulated.bus import FakeI2c, FakeSpi


@pytest.mark.parametrize(
    ("err", "cls", "fault"),
    [
        (errno.EIO, BusTransferError, BusFault.IO),
        (errno.ETIMEDOUT, BusTimeout, BusFault.TIMEOUT),
        (errno.EREMOTEIO, BusNak, BusFault.NAK),
        (errno.ENXIO, BusNak, BusFault.NAK),
        (errno.ENODEV, BusTransferError, BusFault.GONE),
    ],
)
def test_errno_translation(err, cls, fault):
    e = bus_error(I2CError(err, "x"), "where")
    assert isinstance(e, cls) and isinstance(e, BusError)
    assert e.fault is fault and e.errno == err
    assert "where" in str(e) and "\n" not in str(e)


class _Regs:
    def __init__(self):
        self.mem = bytearray(range(256))
        self.ptr = 0

    def i2c_write(self, data):
        self.ptr = data[0]
        for i, v in enumerate(data[1:]):
            self.mem[(self.ptr + i) & 0xFF] = v

    def i2c_read(self, n):
        return bytes(self.mem[self.ptr : self.ptr + n])


def test_i2c_register_read_write_and_nak():
    fake = FakeI2c("/dev/i2c-9")
    faults = fake.attach(0x50, _Regs())
    regs = I2cRegisters(I2cBus(fake, "/dev/i2c-9"), 0x50)
    assert regs.read(0x10, 3) == bytes((0x10, 0x11, 0x12))
    regs.write(0x10, 0xAB)
    assert regs.read(0x10, 1) == b"\xab"
    with pytest.raises(BusNak):
        I2cRegisters(I2cBus(fake, "/dev/i2c-9"), 0x51).read(0, 1)  # nobody at 0x51
    faults.fail_next(2, errno.ETIMEDOUT)
    with pytest.raises(BusTimeout):
        regs.read(0, 1)
    with pytest.raises(BusTimeout):
        regs.read(0, 1)
    assert regs.read(0x20, 1) == b"\x20"  # the burst is over
    faults.vanish()
    with pytest.raises(BusNak):
        I2cCommands(I2cBus(fake, "/dev/i2c-9"), 0x50).command(0x1E)


class _Echo:
    def spi_transfer(self, data, speed_hz):
        self.speed = speed_hz
        return bytes(b ^ 0xFF for b in data)


def test_spi_registers_read_flag_and_speeds():
    t = _Echo()
    fake = FakeSpi(t)
    regs = SpiRegisters(SpiBus(fake, "/dev/spidev0.0", 1_000_000), 8_000_000, 1_000_000)
    out = regs.read(0x3B, 2)
    assert out == b"\xff\xff" and t.speed == 8_000_000  # sensor read at the fast clock
    regs.read_slow(0x75, 1)
    assert t.speed == 1_000_000
    regs.write(0x6B, 0x80)
    assert t.speed == 1_000_000
    fake.faults.fail_next(1, errno.EIO)
    with pytest.raises(BusTransferError) as ei:
        regs.read(0x3B, 2)
    assert ei.value.fault is BusFault.IO


def test_plain_i2c_dev_path_for_single_message_transfers(monkeypatch):
    """With a real i2c-dev fd, single writes/reads are ioctl(I2C_SLAVE) + write(2)/read(2)."""
    import os

    import hal.linux.i2c as mod

    calls = []
    monkeypatch.setattr(mod.fcntl, "ioctl", lambda fd, req, arg: calls.append((req, arg)))
    r, w = os.pipe()

    class _Dev:  # what periphery.I2C exposes: transfer() and fd
        fd = w

        def transfer(self, addr, msgs):
            raise AssertionError("single-message transfers must not go through I2C_RDWR")

    bus = I2cBus(_Dev(), "/dev/i2c-3")
    cmds = I2cCommands(bus, 0x77)
    cmds.command(0x48)
    cmds.command(0x58)
    I2cRegisters(bus, 0x40).write_block(0x06, b"\x00\x00\x10\x01")
    assert os.read(r, 64) == b"\x48\x58\x06\x00\x00\x10\x01"
    assert calls == [(mod.I2C_SLAVE, 0x77), (mod.I2C_SLAVE, 0x40)]  # only on address change
    os.close(r)
    os.close(w)
    with pytest.raises(BusError):
        cmds.command(0x00)  # the fd is gone: EBADF is a BusError, not an OSError
