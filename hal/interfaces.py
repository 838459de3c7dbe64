"""Device interfaces the firmware is written against.

Reads are non-blocking polls: ``read()`` returns the newest sample not yet returned, or
``None``. Writes take plain floats in SI or normalised units and never block. A backend
(``sil``, ``linux``) provides a :class:`Hal` bundle with one object per role.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from hal.types import (
    BaroSample,
    BatterySample,
    EscStatus,
    Health,
    ImuSample,
    MagSample,
    PositionSample,
)


@runtime_checkable
class Clock(Protocol):
    def monotonic_ns(self) -> int:
        """Current time, integer ns of the monotonic clock (simulated time in lockstep)."""
        ...


@runtime_checkable
class Imu(Protocol):
    def read(self) -> ImuSample | None: ...
    def health(self) -> Health: ...


@runtime_checkable
class Magnetometer(Protocol):
    def read(self) -> MagSample | None: ...
    def health(self) -> Health: ...


@runtime_checkable
class Barometer(Protocol):
    def read(self) -> BaroSample | None: ...
    def health(self) -> Health: ...


@runtime_checkable
class PositionSource(Protocol):
    def read(self) -> PositionSample | None: ...
    def health(self) -> Health: ...


@runtime_checkable
class BatteryMonitor(Protocol):
    def read(self) -> BatterySample | None: ...
    def health(self) -> Health: ...


@runtime_checkable
class ServoOutputs(Protocol):
    """Control-surface servos. Deflections in rad, positive as defined by the airframe."""

    def write(self, deflections_rad: Sequence[float]) -> None: ...
    def safe(self) -> None:
        """Drive every servo to neutral."""
        ...

    def health(self) -> Health: ...


@runtime_checkable
class EscOutputs(Protocol):
    """Motor ESCs. Normalised throttle 0..1 (0 = stop); ``armed=False`` sends the stop value."""

    def write(self, throttle: Sequence[float], armed: bool) -> None: ...
    def safe(self) -> None:
        """Stop every motor."""
        ...

    def status(self) -> Sequence[EscStatus]: ...
    def health(self) -> Health: ...


@dataclass(slots=True)
class Hal:
    """The devices of one vehicle, as one backend provides them."""

    clock: Clock
    imu: Imu
    mag: Magnetometer | None
    baro: Barometer | None
    position: PositionSource | None
    servos: ServoOutputs | None
    escs: EscOutputs
    name: str = "unknown"
    extra: dict[str, object] = field(default_factory=dict)
    battery: BatteryMonitor | None = None

    def safe_outputs(self) -> None:
        """Every output to its safe value: ESCs stopped, servos neutral."""
        self.escs.safe()
        if self.servos is not None:
            self.servos.safe()
