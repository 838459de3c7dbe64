"""Second-order sliding-mode position control, aerial-grasping-quadrotors.md §5.2.

Frames: NED. The paper's eq. 1 ``m xi'' = -T R e_z + m g e_z + ...`` is already z-down with
the thrust along ``-z`` of the body, so eq. 23 ``u = T R e_z`` is the thrust vector in NED
pointing *down the body z axis*; hovering level needs ``u = (0, 0, m g)``, ``u_3 > 0`` (the
paper's well-posedness remark under eq. 42 holds as it stands). As written::

    xi_e  = xi - xi_d
    S     = xi_e' + alpha xi_e                  eq. 30 (alpha_bar; rho(t) before t_b, §5.3)
    S_d   = S(t0) exp(-k (t - t0))              eq. 31
    S_q   = S - S_d                             eq. 29
    sigma' = sgn(S_q)                           eq. 28
    S_r   = S_q + gamma sigma                   eq. 32 (= xi' - xi_r', xi_r' of eq. 27)
    u     = K_d S_r                             eq. 36
    T_d = |u|,  R_d e_z = u / T_d
    theta_d = atan(u1 / u3),  phi_d = -asin(u2 / T_d),  psi_d = 0          eqs. 38-39
    (a heading set point psi_d != 0 applies them to u expressed in the heading frame)
    w_d from eqs. 40-42 with  u' = K_d gamma sgn(S_q)                       (text after eq. 42)

Departures, each a parameter or an input and each off in the paper's reading:

* ``hover_n``: the integrator ``sigma_3`` starts at ``sigma0_3 + hover_n / (K_d3 gamma_3)``
  so that the vehicle does not first fall while sigma winds up from Table 3's ``s(t0)``
  (the paper's vehicles start in the air with no ground; a flight stack preloads the hover
  thrust as PX4's MPC_THR_HOVER does). ``hover_n = 0`` is the paper's start.
* ``force_ff``: the grasp coordinator's stiffness force ``tau_o`` (§6.2, eq. 49: the total
  law is ``tau = tau_q + tau_o``), the force (NED, N) the vehicle should exert *on itself*
  in addition to the SOSM, entering as ``u <- u - force_ff``.
* ``tilt_max``: the horizontal part of ``u`` is limited to ``u_3 tan(tilt_max)`` (a safety
  limit of every flight stack; the paper has none). ``u_3`` is kept >= ``u3_min``.
* ``boundary``: ``sgn(S_q)`` -> ``sat(S_q / boundary)`` (boundary layer); 0 is the paper.
* ``ff_mass_kg``: with a mass > 0 the reference acceleration and jerk (``acc_d``, ``jerk_d``,
  NED) are fed forward, ``u <- u - m a_d`` and ``u' <- u' - m j_d`` (the inverse of eq. 24 on
  the reference, as PX4 feeds acceleration forward). 0 is the paper's model-free law.
* ``udot_mode``: the paper's ``u' = K_d gamma sgn(S_q)`` is the derivative of u *in ideal
  sliding*; in a sampled loop sgn(S_q) stays at +-1 for many periods and eqs. 40-42 then ask a
  desired rate of +-K_d gamma / u_3 (about 1 rad/s with Table 3's gains) that the desired
  attitude q_d does not follow. Mode 0 is the paper's; mode 1 replaces sgn(S_q) by its
  equivalent value (Utkin's equivalent control: sgn low-pass filtered with ``udot_tau_s``);
  mode 2 sets w_d = 0.
"""

from __future__ import annotations

import math

from firmware.control.sosm_attitude import switch
from firmware.control.tbg import TimeBaseGenerator
from hal.frames import quat_from_euler

UDOT_PAPER = 0  # u' = K_d gamma sgn(S_q), as printed
UDOT_EQUIVALENT = 1  # sgn(S_q) replaced by its equivalent (low-pass) value
UDOT_NONE = 2  # no feed-forward rate: w_d = 0


class SosmPosition:
    """Position SOSM of §5.2 with the TBG of §5.3; outputs thrust, q_d and w_d."""

    def __init__(
        self,
        k_d: tuple[float, float, float],
        gamma: tuple[float, float, float],
        alpha: tuple[float, float, float],
        k: float,
        sigma0: tuple[float, float, float] = (-0.0089, -0.0089, -0.0089),
        t_b: float = 0.0,
        tbg_eps: float = 0.05,
        tbg_delta: float = 0.01,
        hover_n: float = 0.0,
        tilt_max_rad: float = 0.7,
        u3_min_n: float = 0.1,
        udot_mode: int = 0,
        udot_tau_s: float = 0.05,
        boundary: float = 0.0,
        ff_mass_kg: float = 0.0,
    ) -> None:
        self.k_d = tuple(float(v) for v in k_d)
        self.gamma = tuple(float(v) for v in gamma)
        self.alpha = tuple(float(v) for v in alpha)
        self.k = float(k)
        self.sigma0 = tuple(float(v) for v in sigma0)
        self.hover_n = float(hover_n)
        self.tbg = [TimeBaseGenerator(t_b, tbg_eps, tbg_delta, a) for a in self.alpha]
        self.tan_tilt = math.tan(tilt_max_rad)
        self.u3_min = u3_min_n
        self.force_ff = [0.0, 0.0, 0.0]
        if udot_mode not in (UDOT_PAPER, UDOT_EQUIVALENT, UDOT_NONE):
            raise ValueError(f"u' mode {udot_mode} unknown (0 paper, 1 equivalent, 2 none)")
        if not udot_tau_s > 0.0:
            raise ValueError(f"u' filter time constant must be > 0, got {udot_tau_s}")
        self.udot_mode = udot_mode
        self.boundary = float(boundary)
        self.ff_mass = float(ff_mass_kg)
        self.acc_d = [0.0, 0.0, 0.0]
        self.jerk_d = [0.0, 0.0, 0.0]
        self.udot_tau = udot_tau_s
        self.sgn_eq = [0.0, 0.0, 0.0]
        self.started = False
        self.t0 = 0.0
        self.s0 = [0.0, 0.0, 0.0]
        self.sigma = [0.0, 0.0, 0.0]
        self._init_sigma()
        self.xi_e = [0.0, 0.0, 0.0]
        self.S_q = [0.0, 0.0, 0.0]
        self.S_r = [0.0, 0.0, 0.0]
        self.gain = [0.0, 0.0, 0.0]
        self.u = [0.0, 0.0, 0.0]
        self.u_dot = [0.0, 0.0, 0.0]
        self.thrust = 0.0
        self.roll_d = self.pitch_d = 0.0
        self.q_d = (1.0, 0.0, 0.0, 0.0)
        self.w_d = [0.0, 0.0, 0.0]
        self.tilt_limited = False
        self.yaw_d = 0.0  # the paper's psi_d = 0; a flight stack's heading set point, rad

    def _init_sigma(self) -> None:
        self.sigma[:] = self.sigma0
        self.sigma[2] += self.hover_n / (self.k_d[2] * self.gamma[2])

    def reset(self) -> None:
        self.started = False
        self._init_sigma()

    def update(
        self,
        xi: tuple[float, float, float],
        v: tuple[float, float, float],
        xi_d: tuple[float, float, float],
        v_d: tuple[float, float, float],
        t: float,
        dt: float,
    ) -> None:
        """Position ``xi`` and velocity ``v`` (NED, m, m/s) against the reference."""
        if not self.started:
            self.t0 = t
            for tb in self.tbg:
                tb.start(t)
        decay = math.exp(-self.k * (t - self.t0))
        u, ud, sigma = self.u, self.u_dot, self.sigma
        k_d, gamma, ff, s0 = self.k_d, self.gamma, self.force_ff, self.s0
        acc, jerk, m_ff = self.acc_d, self.jerk_d, self.ff_mass
        mode, width, started = self.udot_mode, self.boundary, self.started
        tb0 = self.tbg[0]
        # the three axes share t_b: one TBG evaluation per update
        rho = tb0.rho(t) if tb0.active(t) else -1.0
        for i in range(3):
            a = rho if rho >= 0.0 else self.alpha[i]
            self.gain[i] = a
            e = xi[i] - xi_d[i]
            self.xi_e[i] = e
            sv = (v[i] - v_d[i]) + a * e
            if not started:
                s0[i] = sv
            sq = sv - s0[i] * decay
            self.S_q[i] = sq
            sr = sq + gamma[i] * sigma[i]
            self.S_r[i] = sr
            sg = switch(sq, width)
            kd = k_d[i]
            u[i] = kd * sr - ff[i] - m_ff * acc[i]
            if mode == UDOT_PAPER:
                udi = kd * gamma[i] * sg
            elif mode == UDOT_EQUIVALENT:
                eq = self.sgn_eq
                eq[i] += (sg - eq[i]) * (dt / (self.udot_tau + dt))
                udi = kd * gamma[i] * eq[i]
            else:
                udi = 0.0
            ud[i] = udi - m_ff * jerk[i]
            sigma[i] += dt * sg
        self.started = True
        self._attitude_from_u()

    def _attitude_from_u(self) -> None:
        u1, u2, u3 = self.u
        ud1, ud2, ud3 = self.u_dot
        psi = self.yaw_d
        if psi != 0.0:
            # eqs. 38-42 hold for psi_d = 0: apply them to u in the heading frame Rz(psi_d)^T
            c, s = math.cos(psi), math.sin(psi)
            u1, u2 = c * u1 + s * u2, -s * u1 + c * u2
            ud1, ud2 = c * ud1 + s * ud2, -s * ud1 + c * ud2
        if u3 < self.u3_min:
            u3 = self.u3_min
        h = math.sqrt(u1 * u1 + u2 * u2)
        hmax = u3 * self.tan_tilt
        self.tilt_limited = h > hmax
        if self.tilt_limited:
            k = hmax / h
            u1 *= k
            u2 *= k
        T = math.sqrt(u1 * u1 + u2 * u2 + u3 * u3)
        self.thrust = T
        pitch = math.atan2(u1, u3)  # eq. 38
        roll = -math.asin(max(-1.0, min(1.0, u2 / T)))  # eq. 39
        self.roll_d, self.pitch_d = roll, pitch
        self.q_d = quat_from_euler(roll, pitch, psi)
        # eqs. 40-42
        T_dot = (u1 * ud1 + u2 * ud2 + u3 * ud3) / T
        r13 = u1 * u1 + u3 * u3
        sq13 = math.sqrt(r13)
        th_dot = (u3 * ud1 - ud3 * u1) / r13
        w = self.w_d
        w[0] = -(ud2 * T - T_dot * u2) / (T * sq13)
        w[1] = math.sqrt(max(0.0, 1.0 - u2 * u2 / (T * T))) * th_dot
        w[2] = u2 * th_dot / T
