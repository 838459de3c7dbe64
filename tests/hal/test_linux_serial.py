"""Serial ports through periphery on a pseudo-terminal: non-blocking reads, typed errors."""

import os

import pytest

from hal.linux.bus import BusTransferError
from hal.linux.serial import SerialPort


def test_pty_round_trip_and_non_blocking_read():
    master, slave = os.openpty()
    try:
        port = SerialPort.open(os.ttyname(slave), 115200)
        assert port.read_available() == b""  # nothing there: returns at once
        os.write(master, b"$GPGGA")
        assert port.read_available() == b"$GPGGA"
        port.write(b"ok\n")
        assert os.read(master, 16).startswith(b"ok")
        port.close()
    finally:
        os.close(master)
        os.close(slave)


def test_missing_tty_is_a_bus_error():
    with pytest.raises(BusTransferError, match="/dev/ttyNOPE"):
        SerialPort.open("/dev/ttyNOPE", 9600)
