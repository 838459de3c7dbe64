"""Servo and ESC outputs on pulse channels (Linux sysfs PWM or a PCA9685 channel).

Servos (aileron pairs): deflection (rad, positive as the airframe defines it) ->
``pulse = neutral + trim + sign * deflection * us_per_rad``, the deflection first limited
to the linkage's throw, the pulse then to [min_us, max_us]; refresh 50..333 Hz (analog
servos 50 Hz, digital ones up to 333 Hz).

ESCs: normalised throttle 0..1. Standard PWM at up to 490 Hz (400 Hz here; 1000..2000 us) or
OneShot125 (125..250 us pulses, one eighth of the standard widths, repeated at up to 4 kHz;
run here as a continuous PWM at the board's rate). ``throttle <= 0``, NaN, disarmed, or
the arming window after start-up all give the stop pulse: ESCs arm on seeing the stop
pulse for a while after power-up (BLHeli/SimonK behaviour), so that is what they get for
``arm_time_s`` before any throttle is passed through. ``throttle > 0`` maps to
``min_us + t (max_us - min_us)`` (min_us may sit above stop_us to keep the motor turning).

A failed write (BusError) is counted in the bank's health, never raised.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from hal.drivers.health import HF, DeviceHealth
from hal.drivers.nxp.pca9685 import Pca9685
from hal.errors import BusError, HalError
from hal.interfaces import Clock
from hal.linux.pwm import SysfsPwm
from hal.types import EscStatus, Health


class PulseChannel(Protocol):
    label: str

    def set_pulse_us(self, pulse_us: float) -> None: ...


class SysfsPulse:
    """A sysfs PWM channel as a pulse channel (duty_cycle in ns)."""

    __slots__ = ("pwm", "label")

    def __init__(self, pwm: SysfsPwm) -> None:
        self.pwm = pwm
        self.label = pwm.label

    def set_pulse_us(self, pulse_us: float) -> None:
        self.pwm.set_duty_ns(int(round(pulse_us * 1000.0)))


class PcaPulse:
    """One PCA9685 channel; the bank flushes the chip once per write."""

    __slots__ = ("chip", "channel", "label")

    def __init__(self, chip: Pca9685, channel: int) -> None:
        self.chip = chip
        self.channel = channel
        self.label = f"{chip.name}:{channel}"

    def set_pulse_us(self, pulse_us: float) -> None:
        self.chip.set_pulse_us(self.channel, pulse_us)


@dataclass(frozen=True, slots=True)
class ServoChannel:
    """One servo (board file ``[[servo]]``)."""

    name: str
    index: int  # position in the deflection vector the allocation writes
    rate_hz: float = 50.0
    neutral_us: float = 1500.0
    min_us: float = 1000.0
    max_us: float = 2000.0
    us_per_rad: float = 636.6  # vehicle file [servo] pwm_us_per_rad
    trim_us: float = 0.0
    reversed: bool = False
    max_deflection_rad: float = 0.349  # vehicle file [fins] max_deflection_rad

    def __post_init__(self) -> None:
        if not 50.0 <= self.rate_hz <= 333.0:
            raise HalError(f"servo {self.name}: rate_hz {self.rate_hz} outside 50..333")
        if not 0.0 < self.min_us < self.max_us < 1e6 / self.rate_hz:
            raise HalError(
                f"servo {self.name}: need 0 < min_us < max_us < period "
                f"({1e6 / self.rate_hz:.0f} us)"
            )
        if not self.min_us <= self.neutral_us + self.trim_us <= self.max_us:
            raise HalError(f"servo {self.name}: neutral_us + trim_us outside [min_us, max_us]")

    def pulse_us(self, deflection_rad: float) -> float:
        d = deflection_rad
        lim = self.max_deflection_rad
        if not d == d:  # NaN: hold neutral
            d = 0.0
        elif d > lim:
            d = lim
        elif d < -lim:
            d = -lim
        if self.reversed:
            d = -d
        p = self.neutral_us + self.trim_us + d * self.us_per_rad
        return self.min_us if p < self.min_us else (self.max_us if p > self.max_us else p)

    @property
    def safe_us(self) -> float:
        return self.neutral_us + self.trim_us


ESC_PROTOCOLS = {
    # protocol: (default stop/min, max pulse us, allowed rate range Hz)
    "pwm": (1000.0, 2000.0, (50.0, 490.0)),
    "oneshot125": (125.0, 250.0, (50.0, 4000.0)),
}


@dataclass(frozen=True, slots=True)
class EscChannel:
    """One PWM ESC (board file ``[[esc]]`` with driver sysfs or pca9685)."""

    name: str
    index: int  # position in the throttle vector
    protocol: str = "pwm"
    rate_hz: float = 400.0
    stop_us: float = 1000.0
    min_us: float = 1000.0
    max_us: float = 2000.0

    def __post_init__(self) -> None:
        if self.protocol not in ESC_PROTOCOLS:
            raise HalError(f"esc {self.name}: protocol {self.protocol!r} not pwm/oneshot125")
        lo, hi = ESC_PROTOCOLS[self.protocol][2]
        if not lo <= self.rate_hz <= hi:
            raise HalError(f"esc {self.name}: rate_hz {self.rate_hz} outside {lo:g}..{hi:g}")
        if not 0.0 < self.stop_us <= self.min_us < self.max_us < 1e6 / self.rate_hz:
            raise HalError(
                f"esc {self.name}: need 0 < stop_us <= min_us < max_us < period "
                f"({1e6 / self.rate_hz:.0f} us)"
            )

    def pulse_us(self, throttle: float) -> float:
        if not throttle > 0.0:  # also NaN
            return self.stop_us
        if throttle > 1.0:
            throttle = 1.0
        return self.min_us + throttle * (self.max_us - self.min_us)


class _Bank:
    def __init__(self, name: str, chips: Sequence[Pca9685], missing: int = 0) -> None:
        """``missing``: configured channels that could not be opened (DEGRADED; all: FAILED)."""
        self.h = DeviceHealth(name, fail_after=50)
        self.h.set(HF.STARTING, False)
        self.chips = tuple(chips)
        self.missing = missing

    def _set(self, ch: PulseChannel, pulse: float) -> None:
        try:
            ch.set_pulse_us(pulse)
        except BusError as exc:
            self.h.count_error(exc)
            self.h.op_failed()
        else:
            self.h.op_ok(False)

    def _flush(self) -> None:
        for chip in self.chips:
            chip.flush()

    def health(self) -> Health:
        if self.missing and not self.channels:  # type: ignore[attr-defined]
            return Health.FAILED
        worst = self.h.state()
        if self.missing and worst < Health.DEGRADED:
            worst = Health.DEGRADED
        for chip in self.chips:
            s = chip.health()
            if s > worst:
                worst = s
        return worst


class ServoBank(_Bank):
    """:class:`hal.interfaces.ServoOutputs` over pulse channels.

    With a ``clock``, the channels are written at most once per servo frame (1 / the
    fastest channel's rate): a 50 Hz servo takes one pulse width per 20 ms whatever the loop
    rate, and on a PCA9685 each write is a ~225 us I2C transfer that would otherwise be
    repeated every 2 ms tick for nothing. ``pulses`` always holds the latest command.
    """

    def __init__(
        self,
        channels: Sequence[tuple[ServoChannel, PulseChannel]],
        chips: Sequence[Pca9685] = (),
        name: str = "servos",
        missing: int = 0,
        clock: Clock | None = None,
    ) -> None:
        super().__init__(name, chips, missing)
        self.channels = tuple(channels)
        self.pulses = [c.safe_us for c, _ in self.channels]
        self.clock = clock
        rate = max((c.rate_hz for c, _ in self.channels), default=50.0)
        self.frame_ns = int(1e9 / rate)
        self.next_write_ns = 0

    def write(self, deflections_rad: Sequence[float]) -> None:
        n = len(deflections_rad)
        pulses = self.pulses
        due = True
        if self.clock is not None:
            now = self.clock.monotonic_ns()
            due = now >= self.next_write_ns
            if due:
                self.next_write_ns = now + self.frame_ns
        for i, (cfg, ch) in enumerate(self.channels):
            idx = cfg.index
            p = cfg.pulse_us(deflections_rad[idx] if idx < n else 0.0)
            pulses[i] = p
            if due:
                self._set(ch, p)
        if due:
            self._flush()

    def safe(self) -> None:
        for i, (cfg, ch) in enumerate(self.channels):
            self.pulses[i] = cfg.safe_us
            self._set(ch, cfg.safe_us)
        self._flush()


class EscBank(_Bank):
    """:class:`hal.interfaces.EscOutputs` over PWM pulse channels (no telemetry)."""

    def __init__(
        self,
        channels: Sequence[tuple[EscChannel, PulseChannel]],
        clock: Clock,
        arm_time_s: float = 2.0,
        chips: Sequence[Pca9685] = (),
        name: str = "escs",
        missing: int = 0,
    ) -> None:
        super().__init__(name, chips, missing)
        self.channels = tuple(channels)
        self.clock = clock
        self.arm_until_ns = clock.monotonic_ns() + int(arm_time_s * 1e9)
        self.pulses = [c.stop_us for c, _ in self.channels]
        if arm_time_s > 0:
            self.h.set(HF.STARTING, True)

    def write(self, throttle: Sequence[float], armed: bool) -> None:
        if self.h.flags & HF.STARTING:
            if self.clock.monotonic_ns() < self.arm_until_ns:
                armed = False  # still in the ESCs' arming window: stop pulse
            else:
                self.h.set(HF.STARTING, False)
        n = len(throttle)
        pulses = self.pulses
        for i, (cfg, ch) in enumerate(self.channels):
            idx = cfg.index
            p = cfg.pulse_us(throttle[idx] if armed and idx < n else 0.0)
            pulses[i] = p
            self._set(ch, p)
        self._flush()

    def safe(self) -> None:
        for i, (cfg, ch) in enumerate(self.channels):
            self.pulses[i] = cfg.stop_us
            self._set(ch, cfg.stop_us)
        self._flush()

    def status(self) -> Sequence[EscStatus]:
        return ()


def throttle_of_pulse(cfg: EscChannel, pulse_us: float) -> float:
    """Inverse of :meth:`EscChannel.pulse_us` (0 at or below the stop pulse); SIL uses it."""
    if pulse_us <= cfg.stop_us or pulse_us < cfg.min_us:
        return 0.0
    return min(1.0, (pulse_us - cfg.min_us) / (cfg.max_us - cfg.min_us))


def deflection_of_pulse(cfg: ServoChannel, pulse_us: float) -> float:
    """Inverse of :meth:`ServoChannel.pulse_us` within the limits."""
    d = (pulse_us - cfg.neutral_us - cfg.trim_us) / cfg.us_per_rad
    return -d if cfg.reversed else d


__all__ = [
    "EscBank",
    "EscChannel",
    "PcaPulse",
    "PulseChannel",
    "ServoBank",
    "ServoChannel",
    "SysfsPulse",
    "deflection_of_pulse",
    "throttle_of_pulse",
]
