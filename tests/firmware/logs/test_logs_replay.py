"""Replay: a lockstep SIL flight's log, fed back to the firmware, gives the same outputs."""

import dataclasses

import pytest

from firmware.bridge.ring import RingReader
from firmware.companion.logger import McapLogger
from firmware.companion.pump import RecordPump
from firmware.logs import replay as replay_mod
from firmware.logs.recover import recover
from firmware.logs.replay import replay

runner = pytest.importorskip("sil.runner")
scenarios = pytest.importorskip("sil.scenarios")


@pytest.fixture(scope="module")
def sil_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("sil")
    fl = runner.Flight(scenarios.get_scenario("hover-recovery"), seed=11)
    lg = McapLogger(d, boot_ns=0, metadata={"airframe": "mcr"})
    pump = RecordPump([RingReader(fl.out_buf)], [lg], None)
    pump.start()
    end = fl.release_ns + 1_500_000_000
    while fl.backend.t_ns < end:
        fl.step()
        if fl.loop.tick_count % 10 == 0:
            pump.pump()
            pump.poll(fl.backend.t_ns)
    pump.pump()
    pump.close()
    assert pump.dropped == 0
    return lg.status.path


def test_replay_is_bit_exact(sil_log):
    r = replay(sil_log)
    assert r.ticks == 1750 and r.commands_replayed >= 3
    assert r.bit_exact, (r.first_mismatch_tick, r.first_mismatch_fields)
    assert r.actuator_mismatch_ticks == 0


def test_replay_detects_a_changed_sample(sil_log, monkeypatch):
    real = replay_mod.read_ticks

    def tampered(path):
        ticks, *rest = real(path)
        k = 1200  # in flight, after release
        imu = ticks[k].imu
        ticks[k].imu = dataclasses.replace(imu, gyro_x_rad_s=imu.gyro_x_rad_s + 1e-9)
        return (ticks, *rest)

    monkeypatch.setattr(replay_mod, "read_ticks", tampered)
    r = replay(sil_log)
    assert not r.bit_exact
    assert r.first_mismatch_tick == 1200 and "rate_x_rad_s" in r.first_mismatch_fields
    assert r.actuator_mismatch_ticks > 0


def test_replay_of_recovered_prefix(sil_log, tmp_path):
    data = open(sil_log, "rb").read()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) * 2 // 3])
    out = tmp_path / "rec.mcap"
    recover(str(cut), str(out))
    r = replay(str(out))
    assert 0 < r.ticks < 1750 and r.bit_exact
