# Online IN: FLRAC-AFC with a fixed IN against FLRAC-AAFC (IN online, started from that IN), payload
# 0 to +100 % of the platform (8 kg, 0.0817 kg m^2) in the plant only, the paper's harmonic
# disturbance, 5 s. 2 modes x 5 IN x 6 payloads = 60 runs (the model-based ideal:
# aafc_ideal_payload; study: python -m rrr3_study.adaptive_afc_study, docs/adaptive-afc.md).
name: aafc_payload
base:
  disturbance: harmonic
grid:
  mode: [flrac_afc, flrac_aafc]
  controller_overrides.afc_inertia: [0.05, 0.1, 0.6, 0.7, 1.0]
  zip:
    plant_robot_overrides.payload_mass: [0.0, 1.6, 3.2, 4.8, 6.4, 8.0]
    plant_robot_overrides.payload_inertia: [0.0, 0.01634, 0.03268, 0.04902, 0.06536, 0.0817]
