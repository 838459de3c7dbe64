"""Linux bus layer and the ``linux`` HAL backend (board file -> drivers -> ``Hal``).

Buses sit on python-periphery (``/dev/i2c-N``, ``/dev/spidevB.C``, serial ttys); sysfs PWM is
written directly (see :mod:`hal.linux.pwm` for why). Every bus failure becomes a
:class:`hal.errors.BusError` subclass at this layer; drivers above never see ``OSError``.
"""
