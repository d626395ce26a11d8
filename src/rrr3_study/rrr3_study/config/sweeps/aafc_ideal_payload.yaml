# Online IN: the model-based combination (ideal; the controller's model stays nominal, the plant
# carries the payload) on the cases of aafc_payload. 6 runs.
name: aafc_ideal_payload
base:
  mode: flrac_afc
  disturbance: harmonic
  controller_overrides: {afc_combination: model_based}
grid:
  zip:
    plant_robot_overrides.payload_mass: [0.0, 1.6, 3.2, 4.8, 6.4, 8.0]
    plant_robot_overrides.payload_inertia: [0.0, 0.01634, 0.03268, 0.04902, 0.06536, 0.0817]
