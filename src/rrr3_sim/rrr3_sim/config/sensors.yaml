# Sensor models of the active joints (rrr3_sim.sensor_models.SensorConfig; docs/robustness.md).
# The defaults are the exact sensors every result so far used (bit-identical). The paper: the applied
# torque comes from a torque or current sensor, the acceleration from an accelerometer.

# Encoder counts per revolution of each joint's angle; 0 = exact angle (no quantisation).
encoder_counts_per_rev: 0
# Joint velocity: exact | difference ((theta_k - theta_(k-1)) / dt of the measured angles).
velocity: exact
# Joint acceleration: exact (the plant's theta'' at t_k) | finite_difference ((v_k - v_(k-1)) / dt of
# the measured velocities) | accelerometer (exact + bias + white noise of the given density).
acceleration: exact
accelerometer_noise_density: 0.0   # [rad/s^2/sqrt(Hz)]: per-sample std = density / sqrt(dt)
accelerometer_bias: [0.0, 0.0, 0.0]   # [rad/s^2] per joint
# Actuator torque (effort): exact (the applied torque of the last step) | noisy (+ white noise).
torque: exact
torque_noise_std: 0.0              # [N m] per sample
# Seed of the noise generator (numpy default_rng): the same seed gives the same run.
seed: 0
