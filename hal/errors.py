"""Typed errors raised by the HAL layer."""


class HalError(Exception):
    """Base class for HAL errors."""


class BackendUnavailable(HalError):
    """A HAL backend was asked for by name but cannot be loaded (unknown or missing dependency)."""


class BusError(HalError):
    """A bus transaction failed (EIO, ETIMEDOUT, NAK). Drivers catch it and mark health."""


class DeviceIdentityError(HalError):
    """A device answered with the wrong identity (WHO_AM_I, PROM CRC) at start-up."""
