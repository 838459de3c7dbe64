"""Frame and quaternion conventions of the whole stack, written down once.

Frames
------
* Inertial frame: **NED** (x north, y east, z down), metres. MAVLink's LOCAL_NED.
* Body frame: **FRD** (x forward, y right, z down), the MAVLink/PX4 body frame.
* Gravity is ``+G`` along inertial z (down).

Quaternions
-----------
* Hamilton product, **scalar first** ``(w, x, y, z)`` as in MAVLink and ``ahrs``.
* ``q`` rotates body vectors into the inertial frame: ``v_ned = q * v_frd * conj(q)``.
* Euler angles are ZYX (yaw, pitch, roll) of that rotation, used for reporting and for the
  papers' controllers only; the models and estimators carry quaternions.

The papers
----------
* ``mcr-coaxial-helicopter.md`` §2.2 uses an inertial frame with z **up** and a body frame with
  z_B along the thrust (up): x forward, y left, z up (FLU). The mapping to this stack is the
  rotation by pi about x, ``D = diag(1, -1, -1)``, applied to both frames:
  ``x_p = x``, ``y_p = -y``, ``z_p = -z``; body rates ``p_p = p``, ``q_p = -q``, ``r_p = -r``;
  ZYX Euler angles ``phi_p = phi``, ``theta_p = -theta``, ``psi_p = -psi`` (because
  ``D Rz(a) D = Rz(-a)``, ``D Ry(a) D = Ry(-a)``, ``D Rx(a) D = Rx(a)``); torques
  ``tau_phi = tau_x``, ``tau_theta = -tau_y``, ``tau_psi = -tau_z``; thrust ``T_c`` along
  ``+z_B`` (FLU) is along ``-z`` (FRD). :func:`ned_to_mcr_paper` and
  :func:`mcr_paper_torque_to_frd` implement it.
* ``aerial-grasping-quadrotors.md`` §4 eq. 1 ``m xi'' = -T R e_z + m g e_z`` already has z down
  and thrust along ``-e_z`` of the body: it is NED/FRD as it stands.
"""

from __future__ import annotations

import math

G = 9.80665
"""Standard gravity, m/s^2."""


def quat_mul(
    aw: float, ax: float, ay: float, az: float, bw: float, bx: float, by: float, bz: float
) -> tuple[float, float, float, float]:
    """Hamilton product a*b of two scalar-first quaternions."""
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_normalize(w: float, x: float, y: float, z: float) -> tuple[float, float, float, float]:
    """Unit quaternion in the same direction, with non-negative scalar part."""
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if n == 0.0:
        return (1.0, 0.0, 0.0, 0.0)
    if w < 0.0:
        n = -n
    return (w / n, x / n, y / n, z / n)


def quat_rotate(
    w: float, x: float, y: float, z: float, vx: float, vy: float, vz: float
) -> tuple[float, float, float]:
    """Rotate the body vector v into the inertial frame: q v q*."""
    # t = 2 (q_vec x v); v' = v + w t + q_vec x t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def quat_rotate_inverse(
    w: float, x: float, y: float, z: float, vx: float, vy: float, vz: float
) -> tuple[float, float, float]:
    """Rotate the inertial vector v into the body frame: q* v q."""
    return quat_rotate(w, -x, -y, -z, vx, vy, vz)


def euler_from_quat(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """ZYX Euler angles (roll, pitch, yaw) in rad of a body->NED quaternion."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
    pitch = math.asin(s)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Body->NED quaternion of ZYX Euler angles (roll, pitch, yaw) in rad."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def euler_rates(
    roll: float, pitch: float, p: float, q: float, r: float
) -> tuple[float, float, float]:
    """ZYX Euler angle rates (roll, pitch, yaw) in rad/s from body rates p, q, r (rad/s).

    Any right-handed frame pair: the same formula holds in FRD/NED and in the MCR paper's
    FLU/z-up frames. Singular at pitch = +-90 deg (clamped away from it).
    """
    cr, sr = math.cos(roll), math.sin(roll)
    cp = math.cos(pitch)
    if abs(cp) < 1e-6:
        cp = 1e-6 if cp >= 0.0 else -1e-6
    tp = math.sin(pitch) / cp
    return (
        p + (q * sr + r * cr) * tp,
        q * cr - r * sr,
        (q * sr + r * cr) / cp,
    )


def wrap_pi(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
