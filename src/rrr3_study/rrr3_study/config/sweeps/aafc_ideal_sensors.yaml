# Online IN: the model-based combination (ideal) on the cases of aafc_sensors. 5 runs.
name: aafc_ideal_sensors
base:
  mode: flrac_afc
  disturbance: harmonic
  controller_overrides: {afc_combination: model_based}
grid:
  zip:
    sensor_overrides.acceleration: [exact, finite_difference, accelerometer, accelerometer, accelerometer]
    sensor_overrides.accelerometer_noise_density: [0.0, 0.0, 0.01, 0.03, 0.1]
    sensor_overrides.seed: [1, 1, 1, 1, 1]
