# Online IN: the model-based combination (the AFC's IN -> M(theta) of the exact model: the ideal the
# online IN is compared with) on the cases of aafc_frequency_20 / _40 and aafc_undisturbed. 6 x 3 = 18 runs.
name: aafc_ideal
base:
  mode: flrac_afc
  disturbance: harmonic
  controller_overrides: {afc_combination: model_based}
grid:
  disturbance.omega: [1.0, 5.0, 20.0, 50.0, 100.0, 200.0]
  disturbance.amplitude: [0.0, 20.0, 40.0]
