"""Time-base generator, aerial-grasping-quadrotors.md §5.3 eqs. 43-45."""

import math

import pytest

from firmware.control.tbg import TimeBaseGenerator, chi, chi_ddot, chi_dot


def test_chi_goes_from_0_to_1_with_a_bell_shaped_derivative():
    assert chi(0.0) == 0.0 and chi(1.0) == 1.0
    assert chi(-1.0) == 0.0 and chi(2.0) == 1.0
    assert chi_dot(0.0, 1.0) == 0.0 and chi_dot(1.0, 1.0) == 0.0
    ds = [chi_dot(k / 100, 1.0) for k in range(1, 100)]
    assert all(d > 0.0 for d in ds)
    peak = max(range(len(ds)), key=ds.__getitem__)
    assert abs((peak + 1) / 100 - 0.5) < 0.02  # bell centred at half of t_b


def test_chi_is_c2_and_its_derivatives_match_finite_differences():
    h = 1e-6
    for s in (0.1, 0.3, 0.5, 0.8, 0.95):
        assert chi_dot(s, 2.0) == pytest.approx((chi(s + h) - chi(s - h)) / (2 * h) / 2.0, rel=1e-5)
        num = (chi_dot(s + h, 2.0) - chi_dot(s - h, 2.0)) / (2 * h) / 2.0
        assert chi_ddot(s, 2.0) == pytest.approx(num, rel=1e-4, abs=1e-8)
    # second derivative vanishes at both ends: continuous with the constant parts
    assert abs(chi_ddot(1e-9, 1.0)) < 1e-6 and abs(chi_ddot(1 - 1e-9, 1.0)) < 1e-6


@pytest.mark.parametrize("t_b", [0.5, 1.88, 3.0])
@pytest.mark.parametrize("z0", [1e-3, 0.2, 5.0, -2.0])
def test_z_reaches_the_same_fraction_at_t_b_whatever_the_start(t_b, z0):
    """eq. 45: z(t_b) = z(t0) (delta/(1+delta))^(1+eps), t_b independent of z(t0)."""
    tbg = TimeBaseGenerator(t_b=t_b, eps=0.05, delta=0.05, alpha=2.0)
    tbg.start(0.0)
    z, t, dt = z0, 0.0, 1e-5
    while t < t_b - 1e-12:
        # RK2 of z' = -rho z
        k1 = -tbg.rho(t) * z
        k2 = -tbg.rho(t + dt) * (z + dt * k1)
        z += 0.5 * dt * (k1 + k2)
        t += dt
    assert z / z0 == pytest.approx(tbg.residual(), rel=2e-3)
    assert tbg.residual() < 0.05


def test_gain_is_reset_to_alpha_after_t_b():
    tbg = TimeBaseGenerator(t_b=1.0, eps=0.05, delta=0.05, alpha=7.0)
    tbg.start(2.0)
    assert tbg.active(2.5) and not tbg.active(3.0)
    assert tbg.rho(3.0) == 7.0 and tbg.rho(10.0) == 7.0
    assert tbg.rho(2.0) == 0.0  # chi' = 0 at t0
    assert tbg.rho(2.5, 2.0) == pytest.approx(2.0 * tbg.rho(2.5))
    assert math.isfinite(max(tbg.rho(2.0 + k / 1000) for k in range(1000)))


def test_tbg_off_and_bad_arguments():
    assert not TimeBaseGenerator(0.0, 0.05, 0.05, 3.0).active(0.1)
    with pytest.raises(ValueError):
        TimeBaseGenerator(-1.0, 0.05, 0.05, 1.0)
    with pytest.raises(ValueError):
        TimeBaseGenerator(1.0, 0.05, 0.0, 1.0)
