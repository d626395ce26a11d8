# Sensing of the three active (base) joints at header.stamp (simulation time), as a real cell's
# encoders, tachometers, accelerometers and torque sensors would give it.
# step is the simulator's step index k (t_k = k * dt); a TorqueCommand answers it by echoing it.
std_msgs/Header header
uint64 step
# Run token: a random non-zero number the simulator draws at start-up and announces with every
# sample; a TorqueCommand must echo it, so a command from another cell's controller or a stray
# publisher (which never saw this run's samples) is refused.
uint64 session
float64[3] position      # theta_1..3 [rad]
float64[3] velocity      # [rad/s]
float64[3] acceleration  # [rad/s^2], measured over the step that ended at header.stamp
float64[3] effort        # measured actuator torque [N m] applied over that step (after saturation)
