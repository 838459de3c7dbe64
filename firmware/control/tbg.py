"""Time-base generator (aerial-grasping-quadrotors.md §5.3, eqs. 43-45).

``chi(t)`` must be C2, go from 0 at ``t0`` to 1 at ``t_b`` and have a bell-shaped derivative
vanishing at both ends. The paper leaves the choice to the user; we take the quintic
smoothstep in ``s = (t - t0) / (t_b - t0)``::

    chi = 10 s^3 - 15 s^4 + 6 s^5,  chi' = 30 s^2 (1 - s)^2 / (t_b - t0),
    chi'' = 60 s (1 - s)(1 - 2 s) / (t_b - t0)^2

(chi, chi', chi'' are continuous and chi'(t0) = chi'(t_b) = chi''(t0) = chi''(t_b) = 0).
The time-varying gain of eq. 44 is ``rho(t) = rho0 chi' / ((1 - chi) + delta)``; it solves
``z' = -rho z`` with ``z(t) = z(t0) [((1 - chi) + delta) / (1 + delta)]^rho0`` (eq. 45; the
paper drops the constant ``(1 + delta)^-rho0``, which is 1 to first order in delta), so at
``t_b`` every initial error is reduced by the same factor ``(delta / (1 + delta))^rho0``
whatever its size: the convergence time does not depend on the initial condition.

For ``t >= t_b`` the gain is reset to the constant design gain ``alpha`` (end of §5.3).
The attitude loop replaces ``alpha`` by ``2 rho`` with ``rho0 = (1 + eps) / q0e``; the position
loop replaces ``alpha_bar`` by ``rho`` with ``rho0 = 1 + eps`` (see sosm_attitude/sosm_position).
"""

from __future__ import annotations


def chi(s: float) -> float:
    """Quintic TBG on normalised time ``s`` in [0, 1] (clamped outside)."""
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def chi_dot(s: float, span_s: float) -> float:
    """d chi / dt (1/s) on normalised time ``s``; ``span_s = t_b - t0``."""
    if s <= 0.0 or s >= 1.0:
        return 0.0
    u = s * (1.0 - s)
    return 30.0 * u * u / span_s


def chi_ddot(s: float, span_s: float) -> float:
    """d^2 chi / dt^2 (1/s^2)."""
    if s <= 0.0 or s >= 1.0:
        return 0.0
    return 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (span_s * span_s)


class TimeBaseGenerator:
    """``rho(t)`` of eq. 44 until ``t_b``, then the constant gain.

    ``t_b`` is measured from ``t0`` (the instant the controller is started, :meth:`start`),
    as the paper's Table 3 ``t_b`` are measured from the simulation start.
    """

    __slots__ = ("t_b", "eps", "delta", "alpha", "t0", "enabled")

    def __init__(self, t_b: float, eps: float, delta: float, alpha: float) -> None:
        if not t_b >= 0.0:
            raise ValueError(f"TBG: t_b must be >= 0, got {t_b}")
        if not (0.0 <= eps < 1.0 and 0.0 < delta < 1.0):
            raise ValueError(f"TBG: need 0 <= eps < 1 and 0 < delta < 1 (eps={eps}, delta={delta})")
        self.t_b = t_b
        self.eps = eps
        self.delta = delta
        self.alpha = alpha
        self.t0 = 0.0
        self.enabled = t_b > 0.0

    def start(self, t0: float) -> None:
        self.t0 = t0

    def active(self, t: float) -> bool:
        """True while the time-varying gain is in force (``t0 <= t < t0 + t_b``)."""
        return self.enabled and t - self.t0 < self.t_b

    def rho(self, t: float, rho0_scale: float = 1.0) -> float:
        """Gain at time ``t``: ``rho0 chi'/((1 - chi) + delta)`` with ``rho0 = (1+eps) rho0_scale``
        before ``t_b``, ``alpha`` after."""
        if not self.active(t):
            return self.alpha
        s = (t - self.t0) / self.t_b
        return (1.0 + self.eps) * rho0_scale * chi_dot(s, self.t_b) / (1.0 - chi(s) + self.delta)

    def residual(self) -> float:
        """Fraction of an initial error left at ``t_b`` under ``z' = -rho z`` (eq. 45)."""
        return (self.delta / (1.0 + self.delta)) ** (1.0 + self.eps)
