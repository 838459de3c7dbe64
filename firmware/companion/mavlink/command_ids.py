"""Command ids of the COMMAND records the companion sends to the RT loop.

The ids are the loop's own table, :class:`firmware.commands.CommandId` (one declaration); this
module fixes what the MAVLink side puts in ``p1..p7`` for each (float64; NaN = "keep"):

==================  ==========================================================================
ARM                 p1 1 = forced (MAV_CMD_COMPONENT_ARM_DISARM p2 = 21196)
DISARM              p1 1 = forced (in flight: emergency stop)
TAKEOFF             p1 altitude above the take-off point, m (> 0); p4 yaw, rad (NaN: keep)
LAND                none
SET_POSITION        p1..p3 north, east, down, m (local NED); p4 yaw, rad (NaN: keep)
SET_VELOCITY        p1..p3 north, east, down velocity, m/s; p4 yaw rate, rad/s
MANUAL              p1 x (pitch), p2 y (roll), p3 z (throttle, 0..1), p4 r (yaw), each
                    MANUAL_CONTROL / 1000; an axis the GCS marks unused (INT16_MAX) is 0
CALIBRATE_GYRO      none (vehicle still and disarmed)
REBOOT              p1 1 = reboot, 2 = shutdown (only disarmed)
HOLD                none: hold the current position (link-loss failsafe)
==================  ==========================================================================
"""

from __future__ import annotations

from firmware.commands import CommandId

LoopCommand = CommandId

__all__ = ["CommandId", "LoopCommand"]
