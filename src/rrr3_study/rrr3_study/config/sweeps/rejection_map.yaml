# Rejection map: FLRAC-AFC, AFC inertia IN x disturbance frequency (1-200 rad/s), the paper's 20 N m
# harmonic on joint 1, 5 s butterfly. The heatmap draws the time-delay-estimation stability bound
# IN < 2 min eig(M) along the path (0.66 kg m^2 at the default home pose). 8 x 7 = 56 runs.
name: rejection_map
base:
  mode: flrac_afc
  disturbance: harmonic
grid:
  controller_overrides.afc_inertia: [0.05, 0.1, 0.2, 0.4, 0.6, 0.7, 0.8]
  disturbance.omega: [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0]
figures:
  - {kind: heatmap, x: disturbance.omega, y: controller_overrides.afc_inertia, value: rms_pos_err_m,
     log_x: true, bound: tde, file: rejection_map.png}
