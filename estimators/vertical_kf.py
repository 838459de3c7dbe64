"""Vertical Kalman filter: altitude and vertical speed from barometer + accelerometer.

State (NED, down positive): ``x = [d, v, ba, bb]``

* ``d`` down position (m) of the vehicle relative to the NED origin,
* ``v`` down velocity (m/s),
* ``ba`` bias of the NED-down kinematic acceleration computed from the accelerometer
  (m/s^2; mostly the body-z accelerometer bias near level),
* ``bb`` bias of the barometric altitude (m): reference-pressure error, weather drift and the
  slowly varying part of the prop-wash pressure disturbance. Observable only when a position
  fix with a down component is fused (PX4 EKF2 estimates its baro bias against GPS height the
  same way); without one it stays at its prior.

Process (constant acceleration over a cycle of T s; white acceleration noise ``sa``, bias walks
``sab``, ``sbb``; Bar-Shalom, *Estimation with Applications to Tracking and Navigation*,
sec. 6.2.2, the "continuous white noise acceleration" Q)::

    d' = d + v T + (a - ba) T^2 / 2,   v' = v + (a - ba) T,   ba' = ba,   bb' = bb

Measurements: baro altitude ``h = -d + bb`` (ISA, h = (1 - (p/p0)^(1/5.25588)) / 2.25577e-5
m, the inverse of the ICAO standard atmosphere's troposphere law), position-fix down ``d``.

Robustness to baro noise and prop-wash: each innovation beyond BARO_GATE SD is not rejected
outright but fused with its noise inflated until it sits on the gate (Huber-type weighting,
Huber, *Robust Statistics*, 1981, ch. 7): spikes move the estimate by at most one gate, a
persistent disturbance is followed slowly instead of making the filter diverge or freeze.
Every such clipped sample is counted and reported to health.
"""

from __future__ import annotations

import math

_ISA_EXP = 1.0 / 5.25588
_ISA_K = 1.0 / 2.25577e-5


def baro_altitude(pressure_pa: float, p0_pa: float) -> float:
    """ISA altitude (m, up) of a static pressure relative to the reference pressure p0."""
    return (1.0 - (pressure_pa / p0_pa) ** _ISA_EXP) * _ISA_K


class VerticalKf:
    """4-state vertical filter; see the module docstring. Units m, m/s, m/s^2."""

    def __init__(
        self,
        acc_noise: float = 0.3,
        acc_bias_walk: float = 2.0e-3,
        baro_bias_walk: float = 0.02,
        baro_noise: float = 0.4,
        baro_gate_sd: float = 5.0,
        pos_gate_sd: float = 5.0,
    ) -> None:
        self.sa2 = acc_noise * acc_noise
        self.sab2 = acc_bias_walk * acc_bias_walk
        self.sbb2 = baro_bias_walk * baro_bias_walk
        self.baro_r = baro_noise * baro_noise
        self.baro_gate2 = baro_gate_sd * baro_gate_sd
        self.pos_gate2 = pos_gate_sd * pos_gate_sd
        self.x = [0.0, 0.0, 0.0, 0.0]
        self.P = [0.0] * 16
        self.reset(0.0, 1.0)
        self.baro_ratio = 0.0
        self.pos_ratio = 0.0
        self.baro_clipped = 0
        self.pos_rejected = 0

    def reset(self, d: float, d_std: float, bb: float = 0.0, bb_std: float = 0.5) -> None:
        """Restart at down position d (m) with zero speed and acceleration bias."""
        self.x[0], self.x[1], self.x[2], self.x[3] = d, 0.0, 0.0, bb
        P = self.P
        for i in range(16):
            P[i] = 0.0
        P[0] = d_std * d_std
        P[5] = 0.5 * 0.5
        P[10] = 0.2 * 0.2
        P[15] = bb_std * bb_std

    def predict(self, a_down: float, T: float) -> None:
        """Propagate over T s with the mean NED-down kinematic acceleration a_down (m/s^2)."""
        if T <= 0.0:
            return
        x = self.x
        a = a_down - x[2]
        x[0] += x[1] * T + 0.5 * a * T * T
        x[1] += a * T
        # P <- Phi P Phi^T + Q, Phi = [[1, T, -h, 0], [0, 1, -T, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
        # (h = T^2/2), unrolled on the upper triangle.
        P = self.P
        h = 0.5 * T * T
        p00, p01, p02, p03 = P[0], P[1], P[2], P[3]
        p11, p12, p13 = P[5], P[6], P[7]
        p22, p23 = P[10], P[11]
        # rows: r0 = p0 + T p1 - h p2, r1 = p1 - T p2
        r00 = p00 + T * p01 - h * p02
        r01 = p01 + T * p11 - h * p12
        r02 = p02 + T * p12 - h * p22
        r03 = p03 + T * p13 - h * p23
        r11 = p11 - T * p12
        r12 = p12 - T * p22
        r13 = p13 - T * p23
        r10 = p01 - T * p02
        # columns with the same operation
        q = self.sa2
        n00 = r00 + T * r01 - h * r02 + q * T * T * T / 3.0
        n01 = r10 + T * r11 - h * r12 + q * h
        n02 = r02
        n11 = r11 - T * r12 + q * T
        n12 = r12
        n03, n13 = r03, r13
        P[0], P[1], P[2], P[3] = n00, n01, n02, n03
        P[4], P[5], P[6], P[7] = n01, n11, n12, n13
        P[8], P[9], P[10], P[11] = n02, n12, p22 + self.sab2 * T, p23
        P[12], P[13], P[14], P[15] = n03, n13, p23, P[15] + self.sbb2 * T

    def _update(self, h0: float, h3: float, innov: float, r: float, gate2: float) -> float:
        """Scalar update with H = [h0, 0, 0, h3]; Huber-clipped at the gate. Returns ratio."""
        P = self.P
        u0 = P[0] * h0 + P[3] * h3
        u1 = P[4] * h0 + P[7] * h3
        u2 = P[8] * h0 + P[11] * h3
        u3 = P[12] * h0 + P[15] * h3
        S = h0 * u0 + h3 * u3 + r
        ratio = innov * innov / (gate2 * S)
        if ratio > 1.0:
            S = innov * innov / gate2  # noise inflated so that the sample sits on the gate
        s = 1.0 / S
        a0, a1, a2, a3 = u0 * s, u1 * s, u2 * s, u3 * s
        n00 = P[0] - a0 * u0
        n01 = P[1] - a0 * u1
        n02 = P[2] - a0 * u2
        n03 = P[3] - a0 * u3
        n11 = P[5] - a1 * u1
        n12 = P[6] - a1 * u2
        n13 = P[7] - a1 * u3
        n22 = P[10] - a2 * u2
        n23 = P[11] - a2 * u3
        n33 = P[15] - a3 * u3
        P[0], P[1], P[2], P[3] = n00, n01, n02, n03
        P[4], P[5], P[6], P[7] = n01, n11, n12, n13
        P[8], P[9], P[10], P[11] = n02, n12, n22, n23
        P[12], P[13], P[14], P[15] = n03, n13, n23, n33
        x = self.x
        x[0] += a0 * innov
        x[1] += a1 * innov
        x[2] += a2 * innov
        x[3] += a3 * innov
        return ratio

    def fuse_baro(self, altitude_m: float) -> float:
        """Fuse a baro altitude (m, up, relative to the reference). Returns the test ratio."""
        x = self.x
        innov = altitude_m - (-x[0] + x[3])
        ratio = self._update(-1.0, 1.0, innov, self.baro_r, self.baro_gate2)
        if ratio > 1.0:
            self.baro_clipped += 1
        self.baro_ratio = ratio
        return ratio

    def fuse_down(self, down_m: float, std_m: float, d_at_fix: float) -> float:
        """Fuse a fix's down coordinate (m) valid when the filter's d was ``d_at_fix``.

        Latency: the innovation is taken against the state at the fix's time of validity
        (from the horizontal filter's state buffer), and the correction applied to the
        current state (exact for the position/velocity/bias structure up to the change of
        P over the delay, which is small at the 10-100 ms latencies of the sources).
        Outliers beyond POS_GATE are rejected (returns the ratio, > 1).
        """
        innov = down_m - d_at_fix
        r = std_m * std_m
        S = self.P[0] + r
        ratio = innov * innov / (self.pos_gate2 * S)
        self.pos_ratio = ratio
        if ratio > 1.0:
            self.pos_rejected += 1
            return ratio
        self._update(1.0, 0.0, innov, r, self.pos_gate2)
        return ratio

    @property
    def down_m(self) -> float:
        return self.x[0]

    @property
    def vel_down_m_s(self) -> float:
        return self.x[1]

    def down_std(self) -> float:
        return math.sqrt(max(self.P[0], 0.0))
