# Torque command for the three active joints, to be held over the next simulator step.
# header.stamp and step echo the ActuatorState sample the command answers (lockstep pairing).
std_msgs/Header header
uint64 step
# Echo of ActuatorState.session of the sample answered; the simulator refuses any other value.
uint64 session
# [N m] joints 1, 2, 3: must hold exactly 3 finite values. Unbounded on purpose (like ros2_control's
# Float64MultiArray command interface), so that a wrong-length command reaches the simulator over
# DDS, where it is rejected (logged, counted, zero torque for that step) instead of being cut or
# padded by a fixed-size array.
float64[] effort
