"""DroneCAN ESC driver: serialisation and transfer layer against the spec, on the virtual bus."""

import can
import pytest

from hal.drivers.dronecan_esc import (
    RAW_COMMAND_DTID,
    RAW_COMMAND_SIGNATURE,
    STATUS_SIGNATURE,
    DroneCanEscChannel,
    DroneCanEscs,
    Reassembler,
    crc16_ccitt,
    decode_raw_command,
    decode_status,
    encode_raw_command,
    encode_status,
    frames,
    message_can_id,
    signature_crc,
)
from hal.interfaces import EscOutputs
from hal.types import Health
from sil.emulated.dronecan_esc import EmulatedCanEsc
from tests.hal.hal_rig import Clock


def test_crc_vectors():
    assert crc16_ccitt(b"123456789") == 0x29B1  # CRC-16-CCITT-FALSE check value
    # transfer-CRC seeds of the two data types (published in DroneCAN implementations'
    # signature tables: RawCommand 0xE4B8, Status 0x1591)
    assert signature_crc(RAW_COMMAND_SIGNATURE) == 0xE4B8
    assert signature_crc(STATUS_SIGNATURE) == 0x1591


def test_can_id_layout():
    # priority 24, data type 1034, node 1 = 0x18040A01 (an ESC's Status id on the wire)
    assert message_can_id(24, 1034, 1) == 0x18040A01
    assert message_can_id(8, RAW_COMMAND_DTID, 10) == (8 << 24) | (1030 << 8) | 10


def test_raw_command_bit_layout_by_hand():
    # int14 = 8191 (0x1FFF): LE bytes FF 1F; the partial byte keeps its 6 low bits, so the
    # wire bits are 11111111 011111, then 100 = 0x064: 01100100 000000 -> packed MSB-first
    p = encode_raw_command([8191, 100])
    bits = "11111111" + "011111" + "01100100" + "000000"
    assert p == int(bits + "0000", 2).to_bytes(4, "big")
    assert decode_raw_command(p) == [8191, 100]
    assert decode_raw_command(encode_raw_command([-8192, -1, 0])) == [-8192, -1, 0]


def test_status_layout_110_bits():
    p = encode_status(7, 12.0, 3.5, 310.0, -1200, 42, 3)
    assert len(p) == 14  # ceil(110 / 8)
    e, v, c, t, rpm, pwr, idx = decode_status(p)
    assert (e, v, c, t, rpm, pwr, idx) == (7, 12.0, 3.5, 310.0, -1200, 42, 3)
    # esc_index is the last 5 bits, at bit offset 105
    assert (int.from_bytes(p, "big") >> (112 - 110)) & 0x1F == 3


def test_multi_frame_tail_bytes_toggle_and_crc():
    payload = encode_status(1, 11.1, 2.0, 300.0, 5000, 10, 0)
    fs = frames(payload, STATUS_SIGNATURE, 5)
    assert len(fs) == 3 and [len(f) for f in fs] == [8, 8, 3]
    tails = [f[-1] for f in fs]
    assert tails[0] == 0x80 | 5  # start, toggle 0
    assert tails[1] == 0x20 | 5  # toggle 1
    assert tails[2] == 0x40 | 5  # end, toggle 0
    crc = fs[0][0] | (fs[0][1] << 8)
    assert crc == crc16_ccitt(payload, signature_crc(STATUS_SIGNATURE))
    r = Reassembler(STATUS_SIGNATURE)
    assert [r.push(f) for f in fs] == [None, None, payload]
    # a lost middle frame (toggle error) and a corrupt CRC are both refused
    assert r.push(fs[0]) is None and r.push(fs[2]) is False
    bad = bytearray(fs[1])
    bad[0] ^= 1
    assert [r.push(fs[0]), r.push(bytes(bad)), r.push(fs[2])] == [None, None, False]


def test_single_frame_has_no_crc():
    fs = frames(encode_raw_command([1, 2]), RAW_COMMAND_SIGNATURE, 31)
    assert len(fs) == 1 and fs[0][-1] == 0xC0 | 31 and len(fs[0]) == 5


@pytest.fixture
def buses():
    ch = "mcr-test-dronecan"
    fc = can.Bus(interface="virtual", channel=ch)
    esc_bus = can.Bus(interface="virtual", channel=ch)
    yield fc, esc_bus
    fc.shutdown()
    esc_bus.shutdown()


def test_virtual_bus_command_and_status(buses):
    fc_bus, esc_bus = buses
    clk = Clock()
    escs = DroneCanEscs(
        fc_bus,
        clk,
        [DroneCanEscChannel("upper", 0, 0, 20), DroneCanEscChannel("lower", 1, 1, 21)],
        node_id=10,
    )
    assert isinstance(escs, EscOutputs)
    upper, lower = EmulatedCanEsc(esc_bus, 20, 0), EmulatedCanEsc(esc_bus, 21, 1)
    escs.write([0.5, 1.0], True)
    upper.poll()  # both ESC emulators share one bus object: the first drains it
    assert upper.commands[-1] == [4096, 8191]
    escs.write([0.5, 1.0], False)
    upper.poll()
    assert upper.commands[-1] == [0, 0]
    upper.send_status(rpm=6000, voltage=11.5, current=4.0, temperature_k=320.0, error_count=2)
    lower.send_status(rpm=6100)
    clk.advance_s(0.01)
    escs.poll()
    st = {s.index: s for s in escs.status()}
    assert st[0].rpm == 6000 and st[0].voltage_v == 11.5 and st[0].error_count == 2
    assert st[0].temperature_c == pytest.approx(46.85, abs=0.1)
    assert st[1].rpm == 6100
    assert escs.health() is Health.OK
    # tid advances mod 32 for each RawCommand
    assert escs.tid == 2


def test_status_from_the_wrong_node_or_bad_crc_is_ignored_and_silence_is_stale(buses):
    fc_bus, esc_bus = buses
    clk = Clock()
    escs = DroneCanEscs(
        fc_bus, clk, [DroneCanEscChannel("upper", 0, 0, 20)], node_id=10, status_timeout_s=0.5
    )
    EmulatedCanEsc(esc_bus, 33, 0).send_status(rpm=1)  # impostor node
    EmulatedCanEsc(esc_bus, 20, 0).send_status(rpm=2, corrupt_crc=True)
    escs.poll()
    assert escs.status() == () and escs.transfer_errors == 1
    clk.advance_s(1.0)
    escs.poll()
    assert escs.health() is Health.DEGRADED  # no telemetry for 1 s


def test_send_failure_counted_not_raised():
    class Broken:
        def send(self, msg, timeout=None):
            raise can.CanOperationError("ENOBUFS")

        def recv(self, timeout=None):
            return None

        def shutdown(self):
            pass

    escs = DroneCanEscs(Broken(), Clock(), [DroneCanEscChannel("m", 0, 0)])
    for _ in range(60):
        escs.write([0.3], True)
    assert escs.h.bus_errors == 60 and escs.health() is Health.FAILED
