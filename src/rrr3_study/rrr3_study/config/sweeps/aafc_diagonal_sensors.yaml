# Online IN: FLRAC-AAFC with the diagonal tuner (aafc_estimator: diagonal, off by default), the
# sensor models of aafc_sensors (exact, finite-difference acceleration, accelerometer noise
# 0.01 / 0.03 / 0.1 rad/s^2/sqrt(Hz)), harmonic, every starting IN, 5 s. 5 x 5 = 25 runs
# (docs/adaptive-afc.md, "A diagonal IN").
name: aafc_diagonal_sensors
base:
  mode: flrac_aafc
  disturbance: harmonic
  controller_overrides: {aafc_estimator: diagonal}
grid:
  controller_overrides.afc_inertia: [0.05, 0.1, 0.6, 0.7, 1.0]
  zip:
    sensor_overrides.acceleration: [exact, finite_difference, accelerometer, accelerometer, accelerometer]
    sensor_overrides.accelerometer_noise_density: [0.0, 0.0, 0.01, 0.03, 0.1]
    sensor_overrides.seed: [1, 1, 1, 1, 1]
