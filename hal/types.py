"""Sample types handed from drivers (real or simulated) to the firmware.

Every sample is a frozen, slotted dataclass; field names carry unit and frame
(``gyro_x_rad_s`` is the body-FRD x rate in rad/s), and ``timestamp_ns`` is the time of
validity of the sample in integer nanoseconds of the monotonic clock (PX4's
``timestamp_sample``). ``device_id`` identifies the source; simulated devices use ids with
:data:`DEVTYPE_SIM` in the top byte, as PX4 SIH does.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

DEVTYPE_SIM = 0xFE
"""Device type byte of every simulated device (top byte of ``device_id``)."""


def sim_device_id(index: int) -> int:
    """Device id of the ``index``-th simulated device of one kind."""
    return (DEVTYPE_SIM << 24) | (index & 0xFFFFFF)


class Health(IntEnum):
    """Health of one device, as drivers report it."""

    OK = 0
    DEGRADED = 1  # answering, but with errors, stuck or out-of-range data
    FAILED = 2  # not answering / refused at start-up
    ABSENT = 3  # not configured on this board


@dataclass(frozen=True, slots=True)
class ImuSample:
    """Gyro and accelerometer sample, body FRD frame."""

    timestamp_ns: int
    device_id: int
    gyro_x_rad_s: float
    gyro_y_rad_s: float
    gyro_z_rad_s: float
    accel_x_m_s2: float  # specific force (reads -g on z when level and still)
    accel_y_m_s2: float
    accel_z_m_s2: float
    temperature_c: float


@dataclass(frozen=True, slots=True)
class MagSample:
    """Magnetic field, body FRD frame, gauss."""

    timestamp_ns: int
    device_id: int
    x_gauss: float
    y_gauss: float
    z_gauss: float


@dataclass(frozen=True, slots=True)
class BaroSample:
    """Static pressure and sensor temperature."""

    timestamp_ns: int
    device_id: int
    pressure_pa: float
    temperature_c: float


@dataclass(frozen=True, slots=True)
class PositionSample:
    """Position (and optionally velocity) fix in the local NED frame.

    ``timestamp_ns`` is the time the measurement is valid for (before the transport
    latency); ``received_ns`` when it reached the firmware.
    """

    timestamp_ns: int
    received_ns: int
    device_id: int
    north_m: float
    east_m: float
    down_m: float
    std_m: float
    vel_north_m_s: float = float("nan")
    vel_east_m_s: float = float("nan")
    vel_down_m_s: float = float("nan")


@dataclass(frozen=True, slots=True)
class EscStatus:
    """Telemetry of one ESC (DroneCAN esc.Status or simulated)."""

    timestamp_ns: int
    index: int
    rpm: float
    voltage_v: float
    current_a: float
    temperature_c: float
    error_count: int


@dataclass(frozen=True, slots=True)
class BatterySample:
    """Battery voltage and current."""

    timestamp_ns: int
    voltage_v: float
    current_a: float
    remaining_frac: float
