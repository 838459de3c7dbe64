"""Board mounting: the one place where chip-frame SI values become body-FRD samples.

Drivers convert register counts to SI units in the *chip's* frame (the datasheet's axes) and
hand the floats to a :class:`Mounting`, which applies the board's rotation (chip -> body FRD,
from the board file) and its per-axis scale/offset calibration, then builds the sample. No
other code rotates or scales sensor data.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from hal.types import ImuSample, MagSample


def rotation_matrix(roll_deg: float, pitch_deg: float, yaw_deg: float) -> tuple[float, ...]:
    """Row-major R = Rz(yaw) Ry(pitch) Rx(roll): v_body = R v_chip (ZYX, degrees)."""
    r, p, y = (math.radians(a) for a in (roll_deg, pitch_deg, yaw_deg))
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    m = (
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
    # exact zeros and ones for the right-angle rotations boards use (no 1e-17 cross-talk)
    return tuple(float(round(v)) if abs(v - round(v)) < 1e-12 else v for v in m)


class Mounting:
    """Chip frame -> body FRD for one sensor: ``v_body = scale * (R v_chip) - offset``."""

    __slots__ = ("r", "sx", "sy", "sz", "ox", "oy", "oz")

    def __init__(
        self,
        rotation_deg: Sequence[float] = (0.0, 0.0, 0.0),
        scale: Sequence[float] = (1.0, 1.0, 1.0),
        offset: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        self.r = rotation_matrix(*rotation_deg)
        self.sx, self.sy, self.sz = (float(v) for v in scale)
        self.ox, self.oy, self.oz = (float(v) for v in offset)

    def apply(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        r = self.r
        return (
            self.sx * (r[0] * x + r[1] * y + r[2] * z) - self.ox,
            self.sy * (r[3] * x + r[4] * y + r[5] * z) - self.oy,
            self.sz * (r[6] * x + r[7] * y + r[8] * z) - self.oz,
        )

    def invert(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """Body -> chip (emulators use it to put body-frame truth into chip registers)."""
        r = self.r
        bx, by, bz = (x + self.ox) / self.sx, (y + self.oy) / self.sy, (z + self.oz) / self.sz
        return (
            r[0] * bx + r[3] * by + r[6] * bz,
            r[1] * bx + r[4] * by + r[7] * bz,
            r[2] * bx + r[5] * by + r[8] * bz,
        )


class ImuMounting:
    """Gyro and accelerometer share the package, hence the rotation; calibrations differ."""

    __slots__ = ("gyro", "accel")

    def __init__(self, gyro: Mounting, accel: Mounting) -> None:
        self.gyro = gyro
        self.accel = accel

    def imu_sample(
        self,
        t_ns: int,
        device_id: int,
        gx: float,
        gy: float,
        gz: float,
        ax: float,
        ay: float,
        az: float,
        temp_c: float,
    ) -> ImuSample:
        g, a = self.gyro, self.accel
        r = g.r
        bgx = g.sx * (r[0] * gx + r[1] * gy + r[2] * gz) - g.ox
        bgy = g.sy * (r[3] * gx + r[4] * gy + r[5] * gz) - g.oy
        bgz = g.sz * (r[6] * gx + r[7] * gy + r[8] * gz) - g.oz
        r = a.r
        bax = a.sx * (r[0] * ax + r[1] * ay + r[2] * az) - a.ox
        bay = a.sy * (r[3] * ax + r[4] * ay + r[5] * az) - a.oy
        baz = a.sz * (r[6] * ax + r[7] * ay + r[8] * az) - a.oz
        return ImuSample(t_ns, device_id, bgx, bgy, bgz, bax, bay, baz, temp_c)


def mag_sample(m: Mounting, t_ns: int, device_id: int, x: float, y: float, z: float) -> MagSample:
    bx, by, bz = m.apply(x, y, z)
    return MagSample(t_ns, device_id, bx, by, bz)


# PX4-style device ids (src/lib/drivers/device/Device.hpp DeviceStructure): bus type in
# bits 0-2, bus number 3-7, address 8-15, device type 16-23. Simulated devices put 0xFE in
# bits 24-31 (hal.types.sim_device_id), so the two never collide.
BUS_I2C = 1
BUS_SPI = 2
BUS_CAN = 3
BUS_SYSFS = 4
DEVTYPE = {"mpu9250": 0x24, "ak8963": 0x09, "ms5611": 0x3D, "pca9685": 0x51, "dronecan_esc": 0x70}


def device_id(bus_type: int, bus: int, address: int, devtype: str) -> int:
    return (bus_type & 7) | ((bus & 31) << 3) | ((address & 0xFF) << 8) | (DEVTYPE[devtype] << 16)
