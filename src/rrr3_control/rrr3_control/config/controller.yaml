# Controller parameters (rrr3_control.controllers.ControllerConfig). Flat keys and flat lists only,
# so that every entry is a valid ROS 2 parameter of the controller node. See docs/control.md.
# Entry format (rrr3_model.schema): type, default, unit, description (unit in brackets), lo/hi
# (inclusive, every element), size, choices, read_only (default true). The one source of the
# defaults, the ROS declarations, the dataclass's field checks, docs/nodes.md and the --params-file
# files (tools/params_schema.py).

# mode: a mode of the controller registry (rrr3_control.registry, the entry-point group
# rrr3_control.controllers): the built-in rac | flrac | flrac_afc | rac_afc | flrac_aafc | rac_aafc
# (the last two: IN online) or an installed plug-in (docs/extending.md). No choices here: the
# registry checks the name (UnknownModeError lists the registered modes).
mode:
  type: string
  default: flrac_afc
  unit: '-'
  description: control law, a mode of the controller registry (built-in or plug-in); may change at run time between built-in modes [-]
  read_only: false

# [s] (1 kHz): the spacing the controller expects between sample stamps (it must equal the plant's
# dt, rrr3_sim plant.yaml: a spacing that is not a whole multiple raises SamplePeriodError) and the
# AFC filter's step.
control_period:
  type: double
  default: 0.001
  unit: s
  description: control period [s] (the AFC filter's step)
  lo: 1.0e-06
  hi: 1.0

# RAC outer loop (Eq. 17), per axis x, y, phi: the paper's Kp = 60, Ki = 0, Kd = 40.
# kp: [1/s^2]
kp:
  type: double_array
  default: [60.0, 60.0, 60.0]
  unit: 1/s^2
  description: RAC proportional gain per axis x, y, phi [1/s^2] (Eq. 17; paper 60)
  lo: 0.0
  hi: 1000000.0
  size: 3

# kd: [1/s]
kd:
  type: double_array
  default: [40.0, 40.0, 40.0]
  unit: 1/s
  description: RAC derivative gain per axis [1/s] (Eq. 17; paper 40)
  lo: 0.0
  hi: 1000000.0
  size: 3

# Fuzzy PD (FLRAC), two-level tuning after Mann, Hu and Gosine (2001).
# Normalisation ranges e_max = 1/S_e per axis [m, m, rad], from the linear RAC run with the paper's
# harmonic disturbance (20 sin 50t N m on joint 1), 5 s butterfly started on the path, 1 kHz, exact
# model: e_max = max(max|e|, (Kd/Kp) max|e'|), x and y sharing the position value, so that both
# normalised inputs of that run stay inside [-1, 1] (rrr3_control.fuzzy.derive_error_ranges).
# Regenerate: python -m rrr3_study.closed_loop derive-ranges  (printed [0.05038, 0.05038, 0.2231] for the home pose [0.4917, 0.2895, -1.9635]).
# The undisturbed run cannot serve: with an exact model its errors are at the level of the
# discretisation (~1e-6 m), which would saturate the fuzzy inputs at once.
fuzzy_e_max:
  type: double_array
  default: [0.05038, 0.05038, 0.2231]
  unit: m, m, rad
  description: fuzzy normalisation ranges e_max = 1/S_e per axis [m, m, rad] (Eq. 28-29)
  lo: 1.0e-09
  hi: 100.0
  size: 3

# Level-2 (nonlinear) tuning: inner input peaks (S1, S2) of the error and of the error-rate input.
# (1/3, 2/3) is the linear level-1 controller. Mann et al.'s values were not found in the stored
# material; (0.2, 0.5) raises the small-signal gains by 1/(3*0.2) = 1.67 and leaves the full-scale
# output (the largest command) unchanged. See docs/control.md.
fuzzy_peaks_e:
  type: double_array
  default: [0.2, 0.5]
  unit: '-'
  description: 'level-2 tuning: inner error-input peaks (S1, S2) [-]'
  lo: 1.0e-06
  hi: 1.0
  size: 2

fuzzy_peaks_de:
  type: double_array
  default: [0.2, 0.5]
  unit: '-'
  description: 'level-2 tuning: inner rate-input peaks (S1, S2) [-]'
  lo: 1.0e-06
  hi: 1.0
  size: 2

# fuzzy_inference: product_sum (centre average) | min_max (centroid)
fuzzy_inference:
  type: string
  default: product_sum
  unit: '-'
  description: fuzzy inference [-]
  choices: [product_sum, min_max]

# AFC (Eq. 32): IN = diag(0.1, 0.1, 0.1) kg m^2 (paper).
# afc_inertia: [kg m^2]
afc_inertia:
  type: double_array
  default: [0.1, 0.1, 0.1]
  unit: kg m^2
  description: AFC estimated inertia IN per joint [kg m^2] (Eq. 32; paper 0.1)
  lo: 0.0
  hi: 100.0
  size: 3

# afc_combination: classic: tau = IN theta_ref'' + tau_d* | model_based: CT + tau_d*
afc_combination:
  type: string
  default: classic
  unit: '-'
  description: 'how AFC combines with RAC [-] (classic: tau = IN theta_ref'''' + tau_d*)'
  choices: [classic, model_based]

# afc_cutoff_hz: first-order low-pass on tau_d* [Hz]; 0 = off (noiseless sensors)
afc_cutoff_hz:
  type: double
  default: 0.0
  unit: Hz
  description: first-order low-pass on tau_d* [Hz]; 0 = off
  lo: 0.0
  hi: 1000000.0

# Anti-windup band [N m]: the measured torque Q enters Eq. 32 only within +-afc_torque_band of the
# controller's own last command (and within torque_limit), so a torque it did not command (a stray
# publisher's burst) is not applied again by the AFC. 10 N m = 5 % of the limit: far above a torque
# sensor's noise, far below a stray burst; when the actuators obey it never acts (docs/robustness.md).
afc_torque_band:
  type: double
  default: 10.0
  unit: N m
  description: 'AFC anti-windup: band around the own last command that the measured torque is held to [N m]'
  lo: 0.0
  hi: 1.0e+6

# Safety: the controller's own torque limit [N m] and the normalised singularity margin below which
# the command is flagged near_singularity [-].
torque_limit:
  type: double_array
  default: [200.0, 200.0, 200.0]
  unit: N m
  description: controller torque limit per joint [N m]
  lo: 1.0e-06
  hi: 1000000.0
  size: 3

singularity_threshold:
  type: double
  default: 0.05
  unit: '-'
  description: normalised singularity margin below which the command is flagged near_singularity [-]
  lo: 0.0
  hi: 1.0

# A plug-in law (a registry mode without a compiled step) that raises, returns a non-finite torque
# or one of another shape is caught at the boundary (rrr3_control.controllers.PluginController):
# the sample is a fault (counted in law_faults) and the command is the last good torque (hold) or
# zeros (zero). The built-in modes hold the last good torque on their own faults.
plugin_fault_torque:
  type: string
  default: hold
  unit: '-'
  description: torque a plug-in law's failed step sends, the last good one or zeros [-]
  choices: [hold, zero]

# Online estimate of IN (modes flrac_aafc, rac_aafc; rrr3_control.inertia_estimation,
# docs/adaptive-afc.md). It starts from afc_inertia, estimates the joint-space inertia M from the
# measured torque and acceleration increments dQ = M dA, and applies IN = c I with
# c = 2 kappa lambda_min(M estimate), within [aafc_inertia_min, aafc_inertia_max]. No model used.
aafc_estimator:
  type: string
  default: contraction
  unit: '-'
  description: 'online IN estimator [-] (contraction: measured TDE contraction, IN = c I; diagonal: the same per joint, IN diagonal; rls: least squares with forgetting; gradient: NLMS; schedule, climb: references that measure nothing, aafc_schedule_*)'
  choices: [climb, contraction, diagonal, gradient, rls, schedule]

aafc_forgetting:
  type: double
  default: 0.99
  unit: '-'
  description: RLS forgetting factor per informative sample [-] (memory about 1/(1 - factor) samples)
  lo: 0.5
  hi: 1.0

aafc_initial_covariance:
  type: double
  default: 1000.0
  unit: (rad/s^2)^-2
  description: RLS initial covariance P0 = value x I [(rad/s^2)^-2]
  lo: 1.0e-09
  hi: 1.0e+12

aafc_covariance_max:
  type: double
  default: 10000.0
  unit: (rad/s^2)^-2
  description: RLS bound of trace(P) against wind-up [(rad/s^2)^-2]
  lo: 1.0e-09
  hi: 1.0e+12

aafc_gradient_gain:
  type: double
  default: 0.1
  unit: '-'
  description: normalised gradient (NLMS) step for aafc_estimator gradient [-], in (0, 2)
  lo: 1.0e-09
  hi: 1.999

aafc_excitation_min:
  type: double
  default: 0.01
  unit: rad/s^2
  description: dead zone of the estimator on the norm of the acceleration increment [rad/s^2]
  lo: 0.0
  hi: 1.0e+6

# kappa: IN = c I with c <= 2 kappa lambda_min(M estimate); the TDE loop contracts iff c < 2 lambda_min(M),
# so kappa < 1 leaves 1/kappa room for an over-stated estimate (docs/adaptive-afc.md). 0.95 (the
# default: the best setting the adaptive-AFC study found); it bounds aafc_step_factor and
# aafc_tracking_factor (<= 2 kappa = 1.9) and aafc_shape_spread (< 1 / kappa = 1.053).
aafc_contraction_margin:
  type: double
  default: 0.95
  unit: '-'
  description: 'contraction margin kappa [-]: IN <= 2 kappa lambda_min(estimated M)'
  lo: 0.01
  hi: 0.999

aafc_inertia_min:
  type: double
  default: 0.05
  unit: kg m^2
  description: floor of the online IN [kg m^2] (also used while the estimate is not positive definite)
  lo: 1.0e-06
  hi: 100.0

aafc_inertia_max:
  type: double
  default: 5.0
  unit: kg m^2
  description: ceiling of the online IN [kg m^2] (a plausibility bound)
  lo: 1.0e-06
  hi: 100.0

# The contraction estimator (default): IN = c I is held for aafc_stair_samples samples; over the
# stair the fast TDE mode's eigenvalue rho is measured from the sign-demodulated second difference of
# the measured torque (lag-1 least squares); at the stair's end an alternating mode (rho > 0, i.e.
# c > lambda_min(M)) sets c = 2 kappa c / (1 + rho) = 2 kappa lambda_min (measured), otherwise c grows
# by aafc_step_factor (aafc_tracking_factor once a mode has been measured). Both factors <= 2 kappa:
# a stair from below lambda_min cannot pass 2 kappa lambda_min (docs/adaptive-afc.md).
aafc_step_factor:
  type: double
  default: 1.8
  unit: '-'
  description: growth of the online IN per stair until a fast mode is measured [-] (<= 2 aafc_contraction_margin)
  lo: 1.0
  hi: 2.0

aafc_tracking_factor:
  type: double
  default: 1.05
  unit: '-'
  description: growth per stair once a fast mode has been measured (follows a rising lambda_min) [-]
  lo: 1.0
  hi: 2.0

aafc_stair_samples:
  type: int
  default: 6
  unit: samples
  description: samples IN is held between two corrections (the measurement window) [samples]
  lo: 6
  hi: 1000000

# Back-off of the contraction estimator (docs/adaptive-afc.md): a stair that
# measures a growing mode (rho > 1) at c caps the IN at aafc_backoff x c; the cap rises by
# aafc_backoff_release per stair. It only lowers the IN. 1.0 = off (the default).
aafc_backoff:
  type: double
  default: 1.0
  unit: '-'
  description: 'cap of the online IN after a measured growing mode, as a fraction of the IN at which it grew [-] (1: off)'
  lo: 0.01
  hi: 1.0

aafc_backoff_release:
  type: double
  default: 1.0
  unit: '-'
  description: growth of the back-off cap per stair [-] (1 = the cap only falls)
  lo: 1.0
  hi: 2.0

# The contraction estimator's first stairs (docs/adaptive-afc.md): until a fast
# mode has been measured, IN is held for aafc_start_stair_samples samples per stair instead of
# aafc_stair_samples (not the very first stair: the starting IN may be above the bound). Each stair
# still grows IN by at most aafc_step_factor <= 2 kappa, so the contraction argument is unchanged;
# shorter stairs reach the region sooner from a small start. 4 (the default: the best setting the
# adaptive-AFC study found); 6 = as every stair.
aafc_start_stair_samples:
  type: int
  default: 4
  unit: samples
  description: samples per stair until a fast mode has been measured (the first stairs) [samples]
  lo: 4
  hi: 1000000

# Pooled measurement of the contraction estimator (docs/adaptive-afc.md): each
# stair j's lag-1 sums give 1 + rho_j = c_j / lambda_min; the stairs are pooled, weighted by their
# energy sum y^2 and with this forgetting per pooled stair, into one least-squares lambda_min, so that a
# noisy stair does not set c alone (with white accelerometer noise, single stairs cut c often).
# Only stairs that measured an alternating mode (rho_j > 0) enter the pool, so the pooled lambda_min
# is a convex combination of the stairs' own measurements c_j / (1 + rho_j).
# 0.95 (the default: the best setting the adaptive-AFC study found); 0 = off (each stair alone).
aafc_pool_forgetting:
  type: double
  default: 0.95
  unit: '-'
  description: 'forgetting per pooled stair of the pooled lambda_min measurement [-] (0: each stair alone)'
  lo: 0.0
  hi: 0.999

# A stair whose own rho > 1 (a growing mode) and whose energy exceeds this factor times the pool's
# mean energy per stair acts on its own rho when that is larger than the pooled one (the cut of a
# growing mode is not diluted by the pool; a noisy stair of ordinary energy is).
aafc_pool_loud_factor:
  type: double
  default: 20.0
  unit: '-'
  description: energy factor over the pool's mean above which a stair with a growing mode acts on its own rho [-]
  lo: 1.0e-06
  hi: 1.0e+12

# Faster first growth of the contraction estimator (docs/adaptive-afc.md): until
# a fast mode has been measured, each stair grows IN by this factor instead of aafc_step_factor.
# At most 2: a stair from below lambda_min(M) then ends below 2 lambda_min, still inside the region
# where the loop contracts (without the margin kappa of aafc_step_factor <= 2 kappa); the
# correction of a measured mode still grows IN by at most aafc_step_factor. 2.0 (the default: the
# best setting the adaptive-AFC study found); 0 = off (aafc_step_factor).
aafc_start_step_factor:
  type: double
  default: 2.0
  unit: '-'
  description: 'growth of the online IN per stair until a fast mode is measured [-] (0: aafc_step_factor; else 1 .. 2)'
  lo: 0.0
  hi: 2.0

# A reference instead of an estimator (aafc_estimator: schedule; for studies, it measures
# nothing): IN = afc_inertia for the first aafc_schedule_steps samples, then
# aafc_schedule_inertia I, a value known beforehand (the best fixed IN of a case, found by a
# sweep): what the samples spent at the start cost when the IN to switch to is known
# (docs/adaptive-afc.md, "References that know the best IN in hindsight"). aafc_estimator: climb
# is the fastest climb the contraction argument admits (the first stair at afc_inertia, then
# aafc_start_step_factor per aafc_start_stair_samples samples), stopped at aafc_schedule_inertia.
# The schedule starts at afc_inertia as given, the climb at its mean within [aafc_inertia_min,
# aafc_inertia_max] (as the contraction tuner); the IN they move to is kept within that range.
# The controller node warns when one of them is chosen; samples count from the controller's
# reset, not from a switch to an aafc mode.
aafc_schedule_steps:
  type: int
  default: 0
  unit: '-'
  description: 'aafc_estimator schedule: samples at afc_inertia before the switch to aafc_schedule_inertia [-]'
  lo: 0
  hi: 1000000000

aafc_schedule_inertia:
  type: double
  default: 0.6
  unit: kg m^2
  description: 'aafc_estimator schedule: the IN after aafc_schedule_steps samples; climb: where the climb stops [kg m^2]'
  lo: 1.0e-06
  hi: 100.0

# aafc_estimator: diagonal (off by default): the contraction tuner per joint, IN = diag(d_i), each
# d_i from its joint's own measured contraction; the per-joint factors of a stair's correction
# differ by at most aafc_shape_spread gamma, which must be < 1 / aafc_contraction_margin: then
# the corrected loop contracts with its fastest mode at most 2 kappa gamma < 2 (docs/adaptive-afc.md).
aafc_shape_spread:
  type: double
  default: 1.05
  unit: '-'
  description: 'aafc_estimator diagonal: largest ratio between the joints'' correction factors in a stair [-] (1: all alike; < 1 / aafc_contraction_margin)'
  lo: 1.0
  hi: 100.0
