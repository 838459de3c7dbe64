"""Scenario hover-recovery (mcr-coaxial-helicopter.md sec. 4): pass criteria, determinism."""

import hashlib

import pytest

from sil.runner import Flight, run_scenario
from sil.scenarios import get_scenario


@pytest.fixture(scope="module")
def flight_summary():
    return run_scenario("hover-recovery", 10.0, seed=0)[0]


def test_passes_criteria(flight_summary):
    s = flight_summary
    assert s["passed"]
    for ax in ("roll", "pitch", "yaw"):
        assert s["settle_time_s"][ax] <= 5.0
        assert s["final_abs_deg"][ax] < 1.0
    assert s["max_abs_deg"]["roll"] == pytest.approx(10.1, abs=1e-3)  # starts at the paper's IC
    assert s["max_abs_deg"]["yaw"] == pytest.approx(17.2, abs=1e-3)
    assert s["altitude_error_m"] < 0.1


def test_summary_keys(flight_summary):
    for key in ("scenario", "passed", "duration_s", "seed", "settle_time_s", "final_abs_deg",
                "max_abs_deg", "altitude_error_m", "real_time_factor"):
        assert key in flight_summary


def _fingerprint(seed, seconds=2.0):
    f = Flight(get_scenario("hover-recovery"), seed=seed)
    h = hashlib.sha256()
    f.run(seconds)
    m = f.backend.model
    h.update(repr((m.pn, m.pe, m.pd, m.qw, m.qx, m.qy, m.qz, m.p, m.q, m.r)).encode())
    h.update(bytes(f.out_buf))  # every record the loop wrote (sensors, telemetry, outputs)
    return h.hexdigest()


def test_deterministic_same_seed():
    assert _fingerprint(3) == _fingerprint(3)


def test_different_seed_differs():
    assert _fingerprint(3) != _fingerprint(4)


def test_same_seed_same_summary():
    a = run_scenario("hover-recovery", 6.0, seed=1)[0]
    b = run_scenario("hover-recovery", 6.0, seed=1)[0]
    a.pop("real_time_factor")
    b.pop("real_time_factor")
    assert a == b


def test_failing_flight_is_reported_failed():
    """A detuned controller (yaw loop almost off) must fail the criteria, not pass them."""
    from firmware.param_defs import default_table

    p = default_table()
    p.set("BS_KPSI1", 0.01)
    p.set("BS_KPSI2", 0.01)
    s = run_scenario("hover-recovery", 8.0, params=p)[0]
    assert not s["passed"]
    assert s["settle_time_s"]["yaw"] > 5.0
