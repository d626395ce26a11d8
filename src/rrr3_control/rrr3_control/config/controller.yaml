# Controller parameters (rrr3_control.controllers.ControllerConfig). Flat keys and flat lists only,
# so that every entry is a valid ROS 2 parameter of the controller node. See docs/control.md.

mode: flrac_afc                 # rac | flrac | flrac_afc | rac_afc
# [s] (1 kHz): the spacing the controller expects between sample stamps (it must equal the plant's
# dt, rrr3_sim plant.yaml: a spacing that is not a whole multiple raises SamplePeriodError) and the
# AFC filter's step.
control_period: 0.001

# RAC outer loop (Eq. 17), per axis x, y, phi: the paper's Kp = 60, Ki = 0, Kd = 40.
kp: [60.0, 60.0, 60.0]          # [1/s^2]
kd: [40.0, 40.0, 40.0]          # [1/s]

# Fuzzy PD (FLRAC), two-level tuning after Mann, Hu and Gosine (2001).
# Normalisation ranges e_max = 1/S_e per axis [m, m, rad], from the linear RAC run with the paper's
# harmonic disturbance (20 sin 50t N m on joint 1), 5 s butterfly started on the path, 1 kHz, exact
# model: e_max = max(max|e|, (Kd/Kp) max|e'|), x and y sharing the position value, so that both
# normalised inputs of that run stay inside [-1, 1] (rrr3_control.fuzzy.derive_error_ranges).
# Regenerate: python -m rrr3_bringup.closed_loop derive-ranges  (printed [0.05038, 0.05038, 0.2231] for the home pose [0.4917, 0.2895, -1.9635]).
# The undisturbed run cannot serve: with an exact model its errors are at the level of the
# discretisation (~1e-6 m), which would saturate the fuzzy inputs at once.
fuzzy_e_max: [0.05038, 0.05038, 0.2231]
# Level-2 (nonlinear) tuning: inner input peaks (S1, S2) of the error and of the error-rate input.
# (1/3, 2/3) is the linear level-1 controller. Mann et al.'s values were not found in the stored
# material; (0.2, 0.5) raises the small-signal gains by 1/(3*0.2) = 1.67 and leaves the full-scale
# output (the largest command) unchanged. See docs/control.md.
fuzzy_peaks_e: [0.2, 0.5]
fuzzy_peaks_de: [0.2, 0.5]
fuzzy_inference: product_sum    # product_sum (centre average) | min_max (centroid)

# AFC (Eq. 32): IN = diag(0.1, 0.1, 0.1) kg m^2 (paper).
afc_inertia: [0.1, 0.1, 0.1]    # [kg m^2]
afc_combination: classic        # classic: tau = IN theta_ref'' + tau_d* | model_based: CT + tau_d*
afc_cutoff_hz: 0.0              # first-order low-pass on tau_d* [Hz]; 0 = off (noiseless sensors)
# Anti-windup band [N m]: the measured torque Q enters Eq. 32 only within +-afc_torque_band of the
# controller's own last command (and within torque_limit), so a torque it did not command (a stray
# publisher's burst) is not applied again by the AFC. 10 N m = 5 % of the limit: far above a torque
# sensor's noise, far below a stray burst; when the actuators obey it never acts (docs/robustness.md).
afc_torque_band: 10.0

# Safety: the controller's own torque limit [N m] and the normalised singularity margin below which
# the command is flagged near_singularity [-].
torque_limit: [200.0, 200.0, 200.0]
singularity_threshold: 0.05
