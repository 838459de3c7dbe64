import math
import random

from estimators.horizontal import HorizontalKf

STEP = 10_000_000  # 100 Hz filter cycle, ns


def _accel(t: float) -> float:
    return 2.0 * math.cos(1.5 * t)  # m/s^2, truth p = (2 / 2.25) (1 - cos 1.5 t)


def _pos(t: float) -> float:
    return (2.0 / 2.25) * (1.0 - math.cos(1.5 * t))


def test_delayed_update_equals_update_at_validity_time():
    """Linear system, no update in between: fusing a fix D late through the state buffer gives
    the same present state and covariance as fusing it on time and predicting on."""
    on_time, late = HorizontalKf(), HorizontalKf()
    for f in (on_time, late):
        f.fuse_position(0, 0.0, 0.0, 0.01)  # align
    t = 0
    fix_at = 20
    delay = 7
    for k in range(1, 40):
        t = k * STEP
        a = 0.3 * math.sin(0.1 * k)
        for f in (on_time, late):
            f.predict(a, -a, 0.01)
            f.record(t, 0.0, 0.0)
        if k == fix_at:
            on_time.fuse_position(t, 0.05, -0.02, 0.01)
        if k == fix_at + delay:
            late.fuse_position(fix_at * STEP, 0.05, -0.02, 0.01)
    for name in ("pn", "vn", "pe", "ve", "p00", "p01", "p11"):
        assert abs(getattr(on_time, name) - getattr(late, name)) < 1e-12, name


def _track(latency_steps: int, compensate: bool) -> float:
    rng = random.Random(4)
    f = HorizontalKf(acc_noise=0.5)
    pending = []
    errs = []
    for k in range(0, 1500):
        t_ns = k * STEP
        t = k * 0.01
        f.predict(_accel(t - 0.005) + rng.gauss(0.0, 0.05), 0.0, 0.01)
        f.record(t_ns, 0.0, 0.0)
        pending.append((t_ns, _pos(t) + rng.gauss(0.0, 0.003)))
        if len(pending) > latency_steps:
            t_valid, z = pending.pop(0)
            # without compensation the fix is taken as valid when it arrives
            f.fuse_position(t_valid if compensate else t_ns, z, 0.0, 0.003)
        if k > 300:
            errs.append(f.pn - _pos(t))
    return math.sqrt(sum(e * e for e in errs) / len(errs))


def test_latency_compensation_removes_the_lag_error():
    """100 ms fix latency on a 1.5 rad/s, 2 m/s^2 oscillation: taking the fix as current lags
    by ~v * 0.1 s; the buffered update does not."""
    naive = _track(10, compensate=False)
    comp = _track(10, compensate=True)
    no_latency = _track(0, compensate=True)
    assert naive > 0.05
    assert comp < 0.1 * naive
    # what remains is the dead-reckoning over the 100 ms since the fix's time of validity
    assert comp < 5.0 * no_latency


def test_outlier_fix_rejected_and_too_old_fix_counted():
    f = HorizontalKf(max_delay_s=0.2)
    f.fuse_position(0, 0.0, 0.0, 0.01)
    for k in range(1, 30):
        f.predict(0.0, 0.0, 0.01)
        f.record(k * STEP, 0.0, 0.0)
        f.fuse_position(k * STEP, 0.0, 0.0, 0.01)
    assert f.fuse_position(29 * STEP + 1, 5.0, 0.0, 0.01) > 1.0
    assert f.rejected == 1
    assert abs(f.pn) < 1e-3
    assert f.fuse_position(29 * STEP - 300_000_000, 0.0, 0.0, 0.01) == math.inf
    assert f.too_old == 1
    # older than a fix already fused: out of order, not fused
    assert f.fuse_position(28 * STEP, 0.0, 0.0, 0.01) == math.inf
    assert f.too_old == 2


def test_several_fixes_between_two_buffer_entries_stay_consistent():
    """Fixes at 100 Hz on a 31 Hz filter cycle (several per buffer interval): the covariance
    must stay positive and the fixes keep being accepted (no double counting)."""
    rng = random.Random(6)
    f = HorizontalKf(acc_noise=0.5)
    f.fuse_position(0, 0.0, 0.0, 0.003)
    cyc = 32_000_000
    t_fix = cyc  # the alignment cleared the history before the first entry
    for k in range(1, 400):
        now = k * cyc
        f.predict(rng.gauss(0.0, 0.1), 0.0, 0.032)
        f.record(now, 0.0, 0.0)
        while t_fix + 10_000_000 <= now - 10_000_000:
            t_fix += 10_000_000
            r = f.fuse_position(t_fix, rng.gauss(0.0, 0.003), 0.0, 0.003)
            assert r <= 1.0
            assert f.p00 > 0.0 and f.p11 > 0.0 and f.p01 * f.p01 < f.p00 * f.p11
    assert f.rejected == 0
    assert abs(f.pn) < 0.01
