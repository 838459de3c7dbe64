"""Control allocation: (thrust, torques) -> actuator commands, with saturation flags."""

SAT_THRUST = 1  # thrust clipped at 0 or at the rotors' maximum
SAT_YAW = 2  # yaw torque reduced to keep thrust
SAT_ROLL = 4  # roll actuator at its limit
SAT_PITCH = 8  # pitch actuator at its limit
SAT_MOTOR = 16  # a motor at its min or max
