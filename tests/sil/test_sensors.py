"""SIL sensor models: the block draws keep the per-seed sequence of single draws."""

import pytest

from firmware.airframe import load_vehicle
from sil.mcr_dynamics import McrDynamics
from sil.sensors import ImuModel, ImuSpec, NormalStream


@pytest.mark.parametrize("block", [4096, 13])  # 13: take6/take12 cross block boundaries
def test_block_draws_are_the_sequence_of_single_draws(block):
    a, b = NormalStream(5, block), NormalStream(5, block)
    got = []
    for k in range(60):
        got += a.take12() if k % 3 == 0 else (a.take6() if k % 3 == 1 else [a()])
    assert got == [b() for _ in range(len(got))]


def test_imu_sample_is_truth_plus_bias_walk_plus_white_noise_quantised():
    m = McrDynamics(load_vehicle("mcr"))
    m.p, m.q, m.r, m.sf_x, m.sf_y, m.sf_z = 0.1, -0.2, 0.3, 0.5, -0.4, -9.7
    spec = ImuSpec()
    imu = ImuModel(spec, m, 7)
    gb, ab = list(imu.gb), list(imu.ab)
    twin = NormalStream(7 * 7919 + 11)  # the model's stream, drawn by hand
    for t in range(50):
        s = imu.sample(t)
        w = [twin() for _ in range(6)]  # bias random walk first
        gb = [b + imu.gw * x for b, x in zip(gb, w[:3], strict=True)]
        ab = [b + imu.aw * x for b, x in zip(ab, w[3:], strict=True)]
        v = [twin() for _ in range(6)]  # then white noise
        gyro = [tr + b + imu.gn * x for tr, b, x in zip((m.p, m.q, m.r), gb, v[:3], strict=True)]
        acc = [tr + b + imu.an * x
               for tr, b, x in zip((m.sf_x, m.sf_y, m.sf_z), ab, v[3:], strict=True)]
        want = [round(x / spec.gyro_lsb) * spec.gyro_lsb for x in gyro]
        want += [round(x / spec.accel_lsb) * spec.accel_lsb for x in acc]
        assert [s.gyro_x_rad_s, s.gyro_y_rad_s, s.gyro_z_rad_s, s.accel_x_m_s2, s.accel_y_m_s2,
                s.accel_z_m_s2] == want
    assert imu.gb == gb and imu.ab == ab
