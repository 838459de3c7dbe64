"""Hardware abstraction layer: sample types, device interfaces, frame conventions.

Everything above the HAL (estimators, firmware) sees sensors and actuators only through
the protocols in :mod:`hal.interfaces` and the sample types in :mod:`hal.types`. The frame
and quaternion conventions of the whole stack are written down once, in :mod:`hal.frames`.
"""
