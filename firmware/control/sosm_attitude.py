"""Second-order sliding-mode attitude control, aerial-grasping-quadrotors.md §5.1.

As written in the paper (frames: body FRD rates, Hamilton scalar-first quaternions body -> NED;
eq. 11 of the paper is exactly the kinematics of such a quaternion with body rates, so the
paper's quaternion is ours and no sign changes are needed)::

    q_e   = q (x) q_d^*                                 eq. 17, vector part eq. 18:
    q_e   = -q0 q_d + q0d q - q x q_d
    w_e   = w - w_d                                     eq. 12
    S     = w_e + alpha q_e                             eq. 15
    S_d   = S(t0) exp(-k (t - t0))                      eq. 16
    S_q   = S - S_d                                     eq. 14   (so S_q(t0) = 0)
    sigma' = sgn(S_q)                                   (below eq. 13)
    w_r   = w_d - alpha q_e + S_d - gamma sigma         eq. 13
    S_r   = w - w_r = S_q + gamma sigma                 eq. 19
    tau   = -K_d S_r                                    eq. 22

With the time-base generator (§5.3) ``alpha`` is replaced by ``2 rho(t)`` with
``rho0 = (1 + eps) / q0e`` until ``t_b`` and reset to ``alpha`` after (firmware/control/tbg.py).

Two remarks on "as written":

* eq. 17 with our quaternion expresses ``q_e`` in NED while ``w_e`` is in body axes; the two
  agree to first order in the tilt and exactly for the yaw-free, small-tilt flights of §7.
  ``body_error=True`` uses ``q_d^* (x) q`` (body-frame error) instead; the default is the paper.
* the quaternion double cover: ``q_e`` is taken with ``q0e >= 0`` (the paper's
  ``q0e(t0) > 0`` condition below eq. 70), i.e. the shorter of the two rotations.

``sigma`` is integrated with forward Euler at the loop rate: ``sigma_{n+1} = sigma_n + dt sgn``.
``boundary > 0`` replaces ``sgn(S_q)`` by ``sat(S_q / boundary)`` (the classical boundary layer
against chattering when actuator lag and sampling are present; 0 is the paper's relay).
"""

from __future__ import annotations

import math

from firmware.control.tbg import TimeBaseGenerator


def sgn(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def switch(x: float, width: float) -> float:
    """``sgn(x)`` for ``width = 0`` (the paper); ``sat(x / width)`` inside a boundary layer."""
    if width <= 0.0:
        return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
    y = x / width
    return 1.0 if y > 1.0 else (-1.0 if y < -1.0 else y)


def quat_error(
    qw: float, qx: float, qy: float, qz: float, dw: float, dx: float, dy: float, dz: float
) -> tuple[float, float, float, float]:
    """``q (x) q_d^*`` (eq. 17): scalar ``q0 q0d + q . q_d``, vector eq. 18."""
    e0 = qw * dw + qx * dx + qy * dy + qz * dz
    # -q0 q_d + q0d q - q x q_d
    ex = -qw * dx + dw * qx - (qy * dz - qz * dy)
    ey = -qw * dy + dw * qy - (qz * dx - qx * dz)
    ez = -qw * dz + dw * qz - (qx * dy - qy * dx)
    return e0, ex, ey, ez


class SosmAttitude:
    """Attitude SOSM of §5.1 with the TBG of §5.3. Torques in N m, body FRD."""

    def __init__(
        self,
        k_d: tuple[float, float, float],
        gamma: tuple[float, float, float],
        alpha: tuple[float, float, float],
        k: float,
        sigma0: tuple[float, float, float] = (0.0, 0.0, 0.0),
        t_b: float = 0.0,
        tbg_eps: float = 0.05,
        tbg_delta: float = 0.01,
        body_error: bool = False,
        boundary: float = 0.0,
    ) -> None:
        self.k_d = tuple(float(v) for v in k_d)
        self.gamma = tuple(float(v) for v in gamma)
        self.alpha = tuple(float(v) for v in alpha)
        self.k = float(k)
        self.sigma0 = tuple(float(v) for v in sigma0)
        self.tbg = [TimeBaseGenerator(t_b, tbg_eps, tbg_delta, a) for a in self.alpha]
        self.body_error = body_error
        self.boundary = float(boundary)
        self.started = False
        self.t0 = 0.0
        self.s0 = [0.0, 0.0, 0.0]
        self.sigma = list(self.sigma0)
        # last values, for telemetry and tests
        self.q_e = [1.0, 0.0, 0.0, 0.0]
        self.S = [0.0, 0.0, 0.0]
        self.S_q = [0.0, 0.0, 0.0]
        self.S_r = [0.0, 0.0, 0.0]
        self.gain = [0.0, 0.0, 0.0]
        self.tau = [0.0, 0.0, 0.0]

    def reset(self) -> None:
        """Forget t0: the next update is a new start (S_q(t0) = 0, sigma = sigma0)."""
        self.started = False
        self.sigma[:] = self.sigma0

    def update(
        self,
        q: tuple[float, float, float, float],
        w: tuple[float, float, float],
        q_d: tuple[float, float, float, float],
        w_d: tuple[float, float, float],
        t: float,
        dt: float,
    ) -> list[float]:
        """Torque (N m, FRD) for attitude ``q``, body rate ``w`` (rad/s) and the desired pair."""
        if self.body_error:
            # a (x) b^* with a = q_d^*, b = q^*  is  q_d^* (x) q
            e = quat_error(q_d[0], -q_d[1], -q_d[2], -q_d[3], q[0], -q[1], -q[2], -q[3])
        else:
            e = quat_error(q[0], q[1], q[2], q[3], q_d[0], q_d[1], q_d[2], q_d[3])
        if e[0] < 0.0:
            e = (-e[0], -e[1], -e[2], -e[3])
        qe = self.q_e
        qe[0], qe[1], qe[2], qe[3] = e
        if not self.started:
            self.t0 = t
            for tb in self.tbg:
                tb.start(t)
        q0e = e[0] if e[0] > 1e-3 else 1e-3
        decay = math.exp(-self.k * (t - self.t0))
        S, S_q, S_r, gain, tau, sigma = self.S, self.S_q, self.S_r, self.gain, self.tau, self.sigma
        k_d, gamma, s0, width, started = self.k_d, self.gamma, self.s0, self.boundary, self.started
        tb0 = self.tbg[0]
        # the three axes share t_b: one TBG evaluation per update (alpha -> 2 rho, §5.3)
        rho2 = 2.0 * tb0.rho(t, 1.0 / q0e) if tb0.active(t) else -1.0
        for i in range(3):
            a = rho2 if rho2 >= 0.0 else self.alpha[i]
            gain[i] = a
            s = (w[i] - w_d[i]) + a * e[i + 1]
            S[i] = s
            if not started:
                s0[i] = s
            sq = s - s0[i] * decay
            S_q[i] = sq
            sr = sq + gamma[i] * sigma[i]
            S_r[i] = sr
            tau[i] = -k_d[i] * sr
            sigma[i] += dt * switch(sq, width)
        self.started = True
        return tau
