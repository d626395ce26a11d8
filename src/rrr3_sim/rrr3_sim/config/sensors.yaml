# Sensor models of the active joints (rrr3_sim.sensor_models.SensorConfig; docs/robustness.md), and
# the simulator's sensors.* parameters. The defaults are the exact sensors every result so far used
# (bit-identical). The paper: the applied torque comes from a torque or current sensor, the
# acceleration from an accelerometer.
# Entry format (rrr3_model.schema): type, default, unit, description (unit in brackets), lo/hi
# (inclusive, every element), size, choices, read_only (default true). The one source of the
# defaults, the ROS declarations, docs/nodes.md and the --params-file files (tools/params_schema.py).

encoder_counts_per_rev:
  type: int
  default: 0
  unit: counts/rev
  description: encoder counts per revolution of each joint angle, 0 = exact angle [counts/rev]
  lo: 0
  hi: 1000000000

velocity:
  type: string
  default: exact
  unit: '-'
  description: joint velocity, exact or difference of the measured angles over dt [-]
  choices: [exact, difference]

acceleration:
  type: string
  default: exact
  unit: '-'
  description: joint acceleration, exact, finite_difference of the measured velocities, or accelerometer (exact + bias + white noise) [-]
  choices: [exact, finite_difference, accelerometer]

accelerometer_noise_density:
  type: double
  default: 0.0
  unit: rad/s^2/sqrt(Hz)
  description: accelerometer white-noise density, per-sample std = density / sqrt(dt) [rad/s^2/sqrt(Hz)]
  lo: 0.0
  hi: 1000000.0

accelerometer_bias:
  type: double_array
  default: [0.0, 0.0, 0.0]
  unit: rad/s^2
  description: accelerometer bias per joint [rad/s^2]
  lo: -1000000.0
  hi: 1000000.0
  size: 3

torque:
  type: string
  default: exact
  unit: '-'
  description: actuator torque (effort), exact (the applied torque of the last step) or noisy [-]
  choices: [exact, noisy]

torque_noise_std:
  type: double
  default: 0.0
  unit: N m
  description: torque sensor noise, std per sample [N m]
  lo: 0.0
  hi: 1000000.0

seed:
  type: int
  default: 0
  unit: '-'
  description: seed of the sensor noise generator (numpy default_rng; the same seed, the same run) [-]
  lo: 0
  hi: 2147483647
