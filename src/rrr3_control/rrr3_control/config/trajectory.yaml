# The butterfly path of the paper (Eq. 33-34):
#   x = x_p0 + A cos(omega_x t),  y = y_p0 + A sin(omega_y t),  phi = phi_0,  0 <= t <= duration.
# Flat keys only, so that every entry is a valid ROS 2 parameter of the trajectory node.
# The home pose (x_p0, y_p0, phi_0) is NOT repeated here: it comes from rrr3_model's robot.yaml
# (home_pose), the single source of truth; pass home_pose as an override to move the path.
# Entry format (rrr3_model.schema): type, default, unit, description (unit in brackets), lo/hi
# (inclusive, every element), size, choices, read_only (default true). The one source of the
# defaults, the ROS declarations, the dataclass's field checks, docs/nodes.md and the --params-file
# files (tools/params_schema.py).

# amplitude: A [m] (Eq. 33-34)
amplitude:
  type: double
  default: 0.1
  unit: m
  description: butterfly amplitude A [m] (Eq. 33-34; paper 0.1)
  lo: 0.0
  hi: 10.0

# omega_x: 0.4 pi [rad/s] (Eq. 33)
omega_x:
  type: double
  default: 1.2566370614359172
  unit: rad/s
  description: x angular frequency [rad/s] (Eq. 33; paper 0.4 pi)
  lo: 0.0
  hi: 10000.0

# omega_y: 0.8 pi [rad/s] (Eq. 34)
omega_y:
  type: double
  default: 2.5132741228718345
  unit: rad/s
  description: y angular frequency [rad/s] (Eq. 34; paper 0.8 pi)
  lo: 0.0
  hi: 10000.0

# duration: [s]; the paper stops at 5 s
duration:
  type: double
  default: 5.0
  unit: s
  description: length of the moving path [s] (paper 5)
  lo: 1.0e-06
  hi: 1000000.0

# After the duration: hold the final pose with zero velocity and acceleration (the paper stops at
# 5 s; the final pose equals the start pose, but the desired y-velocity jumps from A omega_y to 0).
hold_after_end:
  type: bool
  default: true
  unit: '-'
  description: after duration hold the final pose at rest [-]

# check_path(): number of samples over [0, duration] and the smallest acceptable normalised
# singularity margin (both kinds) along the path [-].
check_samples:
  type: int
  default: 501
  unit: '-'
  description: samples of the start-up path check [-]
  lo: 2
  hi: 10000000

check_margin:
  type: double
  default: 0.05
  unit: '-'
  description: smallest acceptable normalised singularity margin along the path [-]
  lo: 0.0
  hi: 1.0

# The home pose: [] = robot.yaml's home_pose (load_trajectory_params; the trajectory node declares
# that value); an override moves the path.
home_pose:
  type: double_array
  default: []
  unit: m, m, rad
  description: "butterfly centre (x_p0, y_p0, phi_0) [m, m, rad]; [] = robot.yaml's home_pose"
  lo: -10.0
  hi: 10.0
