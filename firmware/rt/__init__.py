"""Real-time executive on Linux: scheduling, absolute-deadline clock, timing statistics.

The RT process (:mod:`firmware.rt.executive`) runs the flight loop at a fixed rate under
``SCHED_FIFO`` with memory locked; the companion (:mod:`firmware.companion.process`) talks to
it only through the shared-memory rings of :mod:`firmware.bridge.shm`.
"""
