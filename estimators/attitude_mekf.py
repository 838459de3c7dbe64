"""Multiplicative extended Kalman filter for attitude and gyro bias (pure float, no numpy).

State
-----
* Nominal: quaternion ``q`` (scalar first, body FRD -> NED, hal/frames.py) and gyro bias
  ``b`` (rad/s, body FRD).
* Error state (6): rotation error ``dth`` expressed in **NED** (``q_true = dq(dth) * q``,
  the "global" or left error of Markley & Crassidis, *Fundamentals of Spacecraft Attitude
  Determination and Control*, sec. 6.2.4 eq. 6.60 with the error on the left), and bias error
  ``db`` (body). With the error in NED the gravity and heading measurements have constant
  unit-vector Jacobians, so each scalar update costs a few dozen flops.

Dynamics (continuous, Markley & Crassidis eq. 6.61 rewritten for the left error)::

    dth' = -R db - R n_g          n_g ~ gyro white noise  (EKF_GYR_NOISE^2, rad^2/s)
    db'  = n_b                    n_b ~ bias random walk  (EKF_GYR_BWALK^2, rad^2/s^3)

over one filter cycle of T seconds (``Phi = [[I, -R T], [0, I]]``)::

    A' = A - T (B R^T + R B^T) + T^2 R C R^T + sg^2 T I      (A = cov dth, 3x3)
    B' = B - T R C                                          (B = cov(dth, db))
    C' = C + sb^2 T I                                       (C = cov db)

(the gyro noise term is isotropic, so ``R sg^2 I R^T = sg^2 I``).

Measurements (each a scalar sequential update, unit-vector H)
---------------------------------------------------------------
* Gravity: the mean specific force of the cycle, rotated into NED per sample, normalised:
  ``z_n = -e3 + dth x e3 = (-e3) + (dth_y, -dth_x, 0)``, so ``z_n.x`` measures ``dth_y`` and
  ``-z_n.y`` measures ``dth_x``. Fused only when ``||f| - g| < EKF_ACC_GATE`` (the vehicle is
  not accelerating hard), with the noise inflated by ``(|f| - g)^2`` (EKF_ACC_ADAPT) in
  between. The heading is left untouched by gravity.
* Heading: the calibrated field rotated into NED with the current attitude (tilt
  compensation), innovation ``decl - atan2(m_e, m_n)``. Its exact Jacobian is not ``e3``: with
  ``m_est = (I - [dth]x) m`` the computed heading changes by
  ``-dth_z + m_d (m_n dth_x + m_e dth_y) / h^2`` (h the horizontal field), so
  ``H = [-m_d m_n / h^2, -m_d m_e / h^2, 1]``. A tilt error therefore shows in the heading
  innovation (by tan(inclination) ~ 2 at 63 deg) and the filter apportions it with the
  covariance instead of turning it into a heading error. Only the one scalar (no vector
  field fusion), gated, so a disturbed magnetometer moves the tilt only as far as its
  heading-plane component is consistent with the covariance.
* Inclination (EKF_MAG_INCL = 1): the field's dip angle against the one learned at alignment
  (no world magnetic model needed). With the heading it amounts to fusing the field direction
  (PX4 EKF2 and ArduPilot EKF3 fuse the 3-axis field in flight too); it constrains the tilt
  about the horizontal axis across the field, which gravity alone gets wrong by the
  accelerometer bias (5 mg = 0.3 deg). Disturbed fields are gated on both scalars.

The gyro is integrated every IMU sample (first-order quaternion step with renormalisation,
exact to second order in the angle); the covariance prediction and the fusions run once per
filter cycle (every EKF_DIV IMU samples, i.e. 100 Hz at 500 Hz, as PX4 EKF2 down-samples its
IMU), and the facade spreads them over different IMU ticks to bound the per-tick cost.
"""

from __future__ import annotations

import math

from hal.frames import G

_TWO_PI = 2.0 * math.pi


def _wrap(a: float) -> float:
    return (a + math.pi) % _TWO_PI - math.pi


class AttitudeMekf:
    """Quaternion + gyro-bias MEKF. Angles rad, rates rad/s, specific force m/s^2, field gauss.

    Use: :meth:`initialise` once (accelerometer and, if present, magnetometer), then
    :meth:`propagate` every IMU sample, :meth:`predict_covariance` + :meth:`fuse_gravity` once
    per filter cycle and :meth:`fuse_heading` for magnetometer samples.
    """

    def __init__(
        self,
        gyro_noise: float = 5.0e-3,
        gyro_bias_walk: float = 1.0e-4,
        acc_noise: float = 0.35,
        acc_adapt: float = 4.0,
        acc_gate_g: float = 0.15,
        mag_noise: float = 0.01,
        mag_gate_sd: float = 4.0,
        declination_rad: float = 0.0,
        fuse_inclination: bool = True,
    ) -> None:
        self.sg2 = gyro_noise * gyro_noise
        self.sb2 = gyro_bias_walk * gyro_bias_walk
        self.acc_noise = acc_noise
        self.acc_adapt = acc_adapt
        self.acc_gate = acc_gate_g * G
        self.mag_noise = mag_noise
        self.mag_gate2 = mag_gate_sd * mag_gate_sd
        self.decl = declination_rad
        self.qw, self.qx, self.qy, self.qz = 1.0, 0.0, 0.0, 0.0
        self.bx = self.by = self.bz = 0.0
        # Covariance blocks, row-major 3x3 lists: A = cov(dth), B = cov(dth, db), C = cov(db).
        self.A = [0.0] * 9
        self.B = [0.0] * 9
        self.C = [0.0] * 9
        # Bias-corrected body rates of the last sample, rad/s.
        self.wx = self.wy = self.wz = 0.0
        # Cumulative integrals since start (the consumers difference them per cycle):
        # NED kinematic acceleration R f + g e3 (m/s), time (s), body rate (rad).
        self.cum_vn = self.cum_ve = self.cum_vd = 0.0
        self.cum_t = 0.0
        self.cum_gx = self.cum_gy = self.cum_gz = 0.0
        self.track_gyro = True
        # NED kinematic acceleration of the last sample, m/s^2.
        self.an = self.ae = self.ad = 0.0
        self._last_vn = self._last_ve = self._last_vd = 0.0
        self._last_t = 0.0
        self._cov_t = 0.0
        self._dx = self._dy = self._dz = 0.0  # last applied correction, rad (NED)
        self.initialised = False
        self.heading_aligned = False
        self.fuse_inclination = fuse_inclination
        self.heading_coupling = 1.0
        self.incl_ref = 0.0  # field inclination (rad, down positive), learned at alignment
        self.inclination_ratio = 0.0
        # Last innovations and their test ratios (innovation^2 / (gate^2 S)), for health.
        self.gravity_ratio = 0.0
        self.heading_ratio = 0.0
        self.gravity_fused = 0
        self.gravity_skipped = 0
        self.heading_fused = 0
        self.heading_rejected = 0

    # ----------------------------------------------------------------- start-up
    def initialise(
        self,
        ax: float,
        ay: float,
        az: float,
        mag: tuple[float, float, float] | None,
        bias: tuple[float, float, float] = (0.0, 0.0, 0.0),
        bias_std: float = 0.02,
        tilt_std: float = 0.05,
    ) -> None:
        """Attitude from a (mean) specific force and a calibrated field, FRD; not from zero.

        Roll and pitch from gravity (``f = -g R^T e3``): ``roll = atan2(-f_y, -f_z)``,
        ``pitch = atan2(f_x, sqrt(f_y^2 + f_z^2))``. Yaw from the field levelled by that roll
        and pitch, ``yaw = decl - atan2(m_ly, m_lx)``; without a field yaw = 0 with a large
        variance, aligned by the first heading fusion.
        """
        roll = math.atan2(-ay, -az)
        pitch = math.atan2(ax, math.sqrt(ay * ay + az * az))
        yaw = 0.0
        if mag is not None:
            heading, self.incl_ref = self._level_field(roll, pitch, mag)
            yaw = self.decl - heading
        cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
        cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
        cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
        self.qw = cr * cp * cy + sr * sp * sy
        self.qx = sr * cp * cy - cr * sp * sy
        self.qy = cr * sp * cy + sr * cp * sy
        self.qz = cr * cp * sy - sr * sp * cy
        self.bx, self.by, self.bz = bias
        t2 = tilt_std * tilt_std
        y2 = 0.2 * 0.2 if mag is not None else math.pi * math.pi
        self.A = [t2, 0.0, 0.0, 0.0, t2, 0.0, 0.0, 0.0, y2]
        self.B = [0.0] * 9
        b2 = bias_std * bias_std
        self.C = [b2, 0.0, 0.0, 0.0, b2, 0.0, 0.0, 0.0, b2]
        self.heading_aligned = mag is not None
        self.initialised = True

    @staticmethod
    def _level_field(
        roll: float, pitch: float, mag: tuple[float, float, float]
    ) -> tuple[float, float]:
        """Heading and inclination (rad) of the field in the level frame R_y(pitch) R_x(roll) m.
        """
        mx, my, mz = mag
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp = math.cos(pitch), math.sin(pitch)
        # R_x(roll) m
        y1 = cr * my - sr * mz
        z1 = sr * my + cr * mz
        # R_y(pitch) (.)
        x2 = cp * mx + sp * z1
        z2 = -sp * mx + cp * z1
        return math.atan2(y1, x2), math.atan2(z2, math.sqrt(x2 * x2 + y1 * y1))

    # ----------------------------------------------------------------- per IMU sample
    def propagate(
        self, gx: float, gy: float, gz: float, fx: float, fy: float, fz: float, dt: float
    ) -> None:
        """Integrate one IMU sample (rad/s, m/s^2, body FRD) over dt seconds.

        The rotation over the interval uses the mean of this and the previous rate sample
        (trapezoidal rule): a sampled rate integrated with the newest sample alone lags the
        attitude by dt/2 times the rate (0.09 deg at 1.5 rad/s, 500 Hz), an error that
        correlates with the manoeuvre and leaks into the bias estimate.
        """
        wx = gx - self.bx
        wy = gy - self.by
        wz = gz - self.bz
        h = 0.25 * dt
        hx, hy, hz = (wx + self.wx) * h, (wy + self.wy) * h, (wz + self.wz) * h
        self.wx, self.wy, self.wz = wx, wy, wz
        w, x, y, z = self.qw, self.qx, self.qy, self.qz
        nw = w - x * hx - y * hy - z * hz
        nx = x + w * hx + y * hz - z * hy
        ny = y - x * hz + w * hy + z * hx
        nz = z + x * hy - y * hx + w * hz
        n = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        w, x, y, z = nw * n, nx * n, ny * n, nz * n
        self.qw, self.qx, self.qy, self.qz = w, x, y, z
        # f in NED: v + w t + q_vec x t, t = 2 q_vec x f (hal.frames.quat_rotate, inlined)
        tx = 2.0 * (y * fz - z * fy)
        ty = 2.0 * (z * fx - x * fz)
        tz = 2.0 * (x * fy - y * fx)
        an = fx + w * tx + (y * tz - z * ty)
        ae = fy + w * ty + (z * tx - x * tz)
        ad = fz + w * tz + (x * ty - y * tx) + G
        self.an, self.ae, self.ad = an, ae, ad
        self.cum_vn += an * dt
        self.cum_ve += ae * dt
        self.cum_vd += ad * dt
        self.cum_t += dt
        if self.track_gyro:  # raw-gyro integral for the stillness detector (disarmed only)
            self.cum_gx += gx * dt
            self.cum_gy += gy * dt
            self.cum_gz += gz * dt

    # ----------------------------------------------------------------- per filter cycle
    def rotation(self) -> tuple[float, ...]:
        """Body->NED rotation matrix of the current quaternion, row-major 9-tuple."""
        w, x, y, z = self.qw, self.qx, self.qy, self.qz
        xx, yy, zz = x * x, y * y, z * z
        xy, xz, yz = x * y, x * z, y * z
        wx, wy, wz = w * x, w * y, w * z
        return (
            1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy),
            2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx),
            2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy),
        )

    def predict_covariance(self) -> None:
        """Covariance prediction over the time integrated since the last call."""
        T = self.cum_t - self._cov_t
        if T <= 0.0:
            return
        self._cov_t = self.cum_t
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = self.rotation()
        a0, a1, a2, a3, a4, a5, a6, a7, a8 = self.A
        b0, b1, b2, b3, b4, b5, b6, b7, b8 = self.B
        c0, c1, c2, c3, c4, c5, c6, c7, c8 = self.C
        # D = R C
        d0 = r0 * c0 + r1 * c3 + r2 * c6
        d1 = r0 * c1 + r1 * c4 + r2 * c7
        d2 = r0 * c2 + r1 * c5 + r2 * c8
        d3 = r3 * c0 + r4 * c3 + r5 * c6
        d4 = r3 * c1 + r4 * c4 + r5 * c7
        d5 = r3 * c2 + r4 * c5 + r5 * c8
        d6 = r6 * c0 + r7 * c3 + r8 * c6
        d7 = r6 * c1 + r7 * c4 + r8 * c7
        d8 = r6 * c2 + r7 * c5 + r8 * c8
        # X = B R^T
        x0 = b0 * r0 + b1 * r1 + b2 * r2
        x1 = b0 * r3 + b1 * r4 + b2 * r5
        x2 = b0 * r6 + b1 * r7 + b2 * r8
        x3 = b3 * r0 + b4 * r1 + b5 * r2
        x4 = b3 * r3 + b4 * r4 + b5 * r5
        x5 = b3 * r6 + b4 * r7 + b5 * r8
        x6 = b6 * r0 + b7 * r1 + b8 * r2
        x7 = b6 * r3 + b7 * r4 + b8 * r5
        x8 = b6 * r6 + b7 * r7 + b8 * r8
        # E = D R^T = R C R^T (symmetric: upper triangle)
        e0 = d0 * r0 + d1 * r1 + d2 * r2
        e1 = d0 * r3 + d1 * r4 + d2 * r5
        e2 = d0 * r6 + d1 * r7 + d2 * r8
        e4 = d3 * r3 + d4 * r4 + d5 * r5
        e5 = d3 * r6 + d4 * r7 + d5 * r8
        e8 = d6 * r6 + d7 * r7 + d8 * r8
        T2 = T * T
        q = self.sg2 * T
        n01 = a1 - T * (x1 + x3) + T2 * e1
        n02 = a2 - T * (x2 + x6) + T2 * e2
        n12 = a5 - T * (x5 + x7) + T2 * e5
        self.A = [
            a0 - 2.0 * T * x0 + T2 * e0 + q, n01, n02,
            n01, a4 - 2.0 * T * x4 + T2 * e4 + q, n12,
            n02, n12, a8 - 2.0 * T * x8 + T2 * e8 + q,
        ]
        self.B = [
            b0 - T * d0, b1 - T * d1, b2 - T * d2,
            b3 - T * d3, b4 - T * d4, b5 - T * d5,
            b6 - T * d6, b7 - T * d7, b8 - T * d8,
        ]
        qb = self.sb2 * T
        self.C[0] = c0 + qb
        self.C[4] = c4 + qb
        self.C[8] = c8 + qb

    def _scalar_update(self, k: int, innov: float, r: float, gate2: float) -> float:
        """Fuse a measurement of error component ``dth_k`` (k in 0..2): H = unit vector, so
        ``P H^T`` is a column of P (no products)."""
        A, B = self.A, self.B
        S = A[4 * k] + r
        ratio = innov * innov / (gate2 * S)
        if ratio > 1.0:
            self._dx = self._dy = self._dz = 0.0
            return ratio
        j = 3 * k
        self._apply(A[k], A[3 + k], A[6 + k], B[j], B[j + 1], B[j + 2], S, innov)
        return ratio

    def _update(
        self, h0: float, h1: float, h2: float, innov: float, r: float, gate2: float
    ) -> float:
        """Fuse a scalar measurement with H = [h0, h1, h2, 0, 0, 0] (NED rotation error).

        Returns the test ratio innov^2 / (gate2 S); nothing changes when it exceeds 1.
        """
        A, B = self.A, self.B
        # u = A h (attitude part of P H^T), v = B^T h (bias part)
        u0 = A[0] * h0 + A[1] * h1 + A[2] * h2
        u1 = A[3] * h0 + A[4] * h1 + A[5] * h2
        u2 = A[6] * h0 + A[7] * h1 + A[8] * h2
        v0 = B[0] * h0 + B[3] * h1 + B[6] * h2
        v1 = B[1] * h0 + B[4] * h1 + B[7] * h2
        v2 = B[2] * h0 + B[5] * h1 + B[8] * h2
        S = h0 * u0 + h1 * u1 + h2 * u2 + r
        ratio = innov * innov / (gate2 * S)
        if ratio > 1.0:
            self._dx = self._dy = self._dz = 0.0
            return ratio
        self._apply(u0, u1, u2, v0, v1, v2, S, innov)
        return ratio

    def _apply(
        self, u0: float, u1: float, u2: float, v0: float, v1: float, v2: float, S: float,
        innov: float,
    ) -> None:
        """Kalman update with ``P H^T = [u; v]`` and innovation variance S, then the reset.

        The error is applied to q and b at once, so a following update starts from a zero
        error state as the sequential form requires.
        """
        A, B, C = self.A, self.B, self.C
        s = 1.0 / S
        # Covariance: P -= (P H^T)(P H^T)^T / S (symmetric rank-1 downdate)
        su0, su1, su2 = u0 * s, u1 * s, u2 * s
        A[0] -= su0 * u0
        A[1] -= su0 * u1
        A[2] -= su0 * u2
        A[4] -= su1 * u1
        A[5] -= su1 * u2
        A[8] -= su2 * u2
        A[3], A[6], A[7] = A[1], A[2], A[5]
        B[0] -= su0 * v0
        B[1] -= su0 * v1
        B[2] -= su0 * v2
        B[3] -= su1 * v0
        B[4] -= su1 * v1
        B[5] -= su1 * v2
        B[6] -= su2 * v0
        B[7] -= su2 * v1
        B[8] -= su2 * v2
        sv0, sv1, sv2 = v0 * s, v1 * s, v2 * s
        C[0] -= sv0 * v0
        C[1] -= sv0 * v1
        C[2] -= sv0 * v2
        C[4] -= sv1 * v1
        C[5] -= sv1 * v2
        C[8] -= sv2 * v2
        C[3], C[6], C[7] = C[1], C[2], C[5]
        # State correction dx = P H^T innov / S, applied: q <- dq(dth) q, b <- b + db
        g = innov * s
        self._dx, self._dy, self._dz = g * u0, g * u1, g * u2
        ex, ey, ez = 0.5 * g * u0, 0.5 * g * u1, 0.5 * g * u2
        w, x, y, z = self.qw, self.qx, self.qy, self.qz
        nw = w - ex * x - ey * y - ez * z
        nx = x + ex * w + ey * z - ez * y
        ny = y - ex * z + ey * w + ez * x
        nz = z + ex * y - ey * x + ez * w
        n = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        self.qw, self.qx, self.qy, self.qz = nw * n, nx * n, ny * n, nz * n
        self.bx += g * v0
        self.by += g * v1
        self.bz += g * v2

    def fuse_gravity(self) -> bool:
        """Fuse the mean specific force of the cycle as a gravity direction. True if fused."""
        T = self.cum_t - self._last_t
        if T <= 0.0:
            return False
        inv = 1.0 / T
        fn = (self.cum_vn - self._last_vn) * inv
        fe = (self.cum_ve - self._last_ve) * inv
        fd = (self.cum_vd - self._last_vd) * inv - G
        self._last_vn, self._last_ve, self._last_vd = self.cum_vn, self.cum_ve, self.cum_vd
        self._last_t = self.cum_t
        norm = math.sqrt(fn * fn + fe * fe + fd * fd)
        dev = norm - G
        if dev < 0.0:
            dev = -dev
        if dev > self.acc_gate or norm < 1e-3:
            self.gravity_skipped += 1
            self.gravity_ratio = 0.0
            return False
        s = self.acc_noise
        r = (s * s + self.acc_adapt * dev * dev) / (G * G)
        inv = 1.0 / norm
        # z_n = R f / |f| ~ (-dth... ): x component measures dth_y, -y measures dth_x.
        # The direction error near 180 deg (upside-down estimate) is not a small angle:
        # clamp the innovation to the linear range instead of fusing a wrong sign.
        zx, zy = fn * inv, fe * inv
        if fd > 0.0:  # estimate more than 90 deg off in tilt
            zx = 1.0 if zx >= 0.0 else -1.0
            zy = 1.0 if zy >= 0.0 else -1.0
        # Gate far out (the adaptive noise already absorbs manoeuvres); 10 SD.
        r1 = self._scalar_update(1, zx, r, 100.0)
        # Sequential processing: the first update rotated the estimate by d = (dx, dy, dz)
        # (NED), so the measured direction seen from the new estimate is z + d x z.
        zz = fd * inv
        zy = zy + self._dz * zx - self._dx * zz
        r2 = self._scalar_update(0, -zy, r, 100.0)
        self.gravity_ratio = r1 if r1 > r2 else r2
        self.gravity_fused += 1
        return True

    def field_to_ned(self, mx: float, my: float, mz: float) -> tuple[float, float, float]:
        """A body field sample (gauss, FRD) rotated into NED with the current attitude."""
        w, x, y, z = self.qw, self.qx, self.qy, self.qz
        tx = 2.0 * (y * mz - z * my)
        ty = 2.0 * (z * mx - x * mz)
        tz = 2.0 * (x * my - y * mx)
        return (mx + w * tx + (y * tz - z * ty), my + w * ty + (z * tx - x * tz),
                mz + w * tz + (x * ty - y * tx))

    def fuse_heading(self, mx: float, my: float, mz: float) -> bool:
        """Fuse a calibrated field sample (gauss, body FRD) taken now. True if fused."""
        mn, me, md = self.field_to_ned(mx, my, mz)
        return self.fuse_field_ned(mn, me, md)

    def fuse_field_ned(self, mn: float, me: float, md: float) -> bool:
        """Fuse a field already rotated into NED (with the attitude of its sample time, so the
        delay until fusion and averaging over a rotating body cost nothing): heading, and
        inclination when enabled. True if the heading was fused."""
        h2 = mn * mn + me * me
        if h2 < 1e-8:
            self.heading_rejected += 1
            return False
        innov = _wrap(self.decl - math.atan2(me, mn))
        if not self.heading_aligned:
            # First field after a start without one: rotate about NED z, no update.
            self._yaw_reset(innov)
            self.incl_ref = math.atan2(md, math.sqrt(h2))
            self.heading_aligned = True
            return True
        r = self.mag_noise * self.mag_noise / h2
        # H of the tilt-compensated heading: a tilt error rotates the field's vertical part
        # into the horizontal plane, d(heading)/d(dth) = [m_d m_n, m_d m_e, -h^2] / h^2.
        k = md / h2 * self.heading_coupling
        ratio = self._update(-k * mn, -k * me, 1.0, innov, r, self.mag_gate2)
        self.heading_ratio = ratio
        if ratio > 1.0:
            self.heading_rejected += 1
            return False
        self.heading_fused += 1
        if self.fuse_inclination:
            # Inclination: rotating by dth about the horizontal axis across the field
            # (-sin psi, cos psi, 0) tilts the field by that angle, so
            # incl_est = incl + (-sin psi dth_x + cos psi dth_y), H = [sin psi, -cos psi, 0];
            # the heading update just applied (dx, dy) moved the estimate by its share.
            h = math.sqrt(h2)
            c, sn = mn / h, me / h
            innov2 = self.incl_ref - math.atan2(md, h) + (-sn * self._dx + c * self._dy)
            r2 = self.mag_noise * self.mag_noise / (h2 + md * md)
            self.inclination_ratio = self._update(sn, -c, 0.0, innov2, r2, self.mag_gate2)
        return True

    def _yaw_reset(self, dpsi: float) -> None:
        c, s = math.cos(0.5 * dpsi), math.sin(0.5 * dpsi)
        w, x, y, z = self.qw, self.qx, self.qy, self.qz
        self.qw = c * w - s * z
        self.qx = c * x - s * y
        self.qy = c * y + s * x
        self.qz = c * z + s * w
        A = self.A
        A[2] = A[5] = A[6] = A[7] = 0.0
        A[8] = 0.2 * 0.2

    # ----------------------------------------------------------------- outputs
    def tilt_variance(self) -> float:
        """Variance (rad^2) of the tilt error (sum of the NED x and y error variances)."""
        return self.A[0] + self.A[4]

    def yaw_variance(self) -> float:
        return self.A[8]
