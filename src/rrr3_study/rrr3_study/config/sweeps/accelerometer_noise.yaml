# Accelerometer noise per mode: the joint acceleration from an accelerometer (white noise of the given
# density [rad/s^2/sqrt(Hz)], per-sample std = density / sqrt(1 ms)), the paper's harmonic
# disturbance, 5 s. Only the AFC modes read the acceleration; FLRAC is the reference.
# 3 modes x 7 densities = 21 runs.
name: accelerometer_noise
base:
  disturbance: harmonic
  sensor_overrides: {acceleration: accelerometer, seed: 1}
grid:
  mode: [flrac, flrac_afc, rac_afc]
  sensor_overrides.accelerometer_noise_density: [0.0, 0.001, 0.003, 0.01, 0.03, 0.1, 0.3]
figures:
  - {kind: curve, x: sensor_overrides.accelerometer_noise_density, value: rms_pos_err_m, by: mode,
     log_x: true, log_y: true, file: accelerometer_noise.png}
