# Online IN: FLRAC-AFC (fixed IN) against FLRAC-AAFC with the sensor models: exact, finite-difference
# acceleration, accelerometer noise 0.01 / 0.03 / 0.1 rad/s^2/sqrt(Hz); harmonic, 5 s.
# 2 x 5 x 5 = 50 runs.
name: aafc_sensors
base:
  disturbance: harmonic
grid:
  mode: [flrac_afc, flrac_aafc]
  controller_overrides.afc_inertia: [0.05, 0.1, 0.6, 0.7, 1.0]
  zip:
    sensor_overrides.acceleration: [exact, finite_difference, accelerometer, accelerometer, accelerometer]
    sensor_overrides.accelerometer_noise_density: [0.0, 0.0, 0.01, 0.03, 0.1]
    sensor_overrides.seed: [1, 1, 1, 1, 1]
