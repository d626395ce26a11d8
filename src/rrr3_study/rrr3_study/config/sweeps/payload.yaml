# Payload on the platform, 0 to +100 % of the platform (8 kg, 0.0817 kg m^2, robot.yaml), in the plant
# only (the controller's model stays nominal), per mode, the paper's harmonic disturbance, 5 s.
# 4 modes x 6 payloads = 24 runs.
name: payload
base:
  disturbance: harmonic
grid:
  mode: [rac, flrac, flrac_afc, rac_afc]
  zip:
    plant_robot_overrides.payload_mass: [0.0, 1.6, 3.2, 4.8, 6.4, 8.0]
    plant_robot_overrides.payload_inertia: [0.0, 0.01634, 0.03268, 0.04902, 0.06536, 0.0817]
figures:
  - {kind: curve, x: plant_robot_overrides.payload_mass, value: rms_pos_err_m, by: mode, file: payload.png}
