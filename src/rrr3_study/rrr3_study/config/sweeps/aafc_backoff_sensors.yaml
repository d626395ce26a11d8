# Online IN: FLRAC-AAFC with the back-off on (as aafc_backoff_frequency) on the cases of
# aafc_sensors (exact, finite-difference, accelerometer 0.01 / 0.03 / 0.1), every starting IN, 5 s.
# 5 x 5 = 25 runs.
name: aafc_backoff_sensors
base:
  mode: flrac_aafc
  disturbance: harmonic
  # the back-off on the tuner without its start options (first stairs, pooled measurement and
  # first growth, on by default): the back-off is the other answer to the same sawtooth
  controller_overrides: {aafc_backoff: 0.9, aafc_backoff_release: 1.003,
                         aafc_start_stair_samples: 6, aafc_pool_forgetting: 0.0,
                         aafc_start_step_factor: 0.0}
grid:
  controller_overrides.afc_inertia: [0.05, 0.1, 0.6, 0.7, 1.0]
  zip:
    sensor_overrides.acceleration: [exact, finite_difference, accelerometer, accelerometer, accelerometer]
    sensor_overrides.accelerometer_noise_density: [0.0, 0.0, 0.01, 0.03, 0.1]
    sensor_overrides.seed: [1, 1, 1, 1, 1]
