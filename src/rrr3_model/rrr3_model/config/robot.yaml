# 3-RRR planar parallel manipulator: the paper's values (Appendix A and section 4).
# The single source of truth for rrr3_model.RobotParams (and for the ROS parameters of the nodes).
# Flat keys and flat lists only, so that every entry is a valid ROS 2 parameter.
# Entry format (rrr3_model.schema): type, default, unit, description (unit in brackets), lo/hi
# (inclusive, every element), size, choices, read_only (default true). The one source of the
# defaults, the ROS declarations, the dataclass's field checks, docs/nodes.md and the --params-file
# files (tools/params_schema.py).

# Link lengths [m]: l1 active (motor-elbow), l2 passive (elbow-platform joint),
# l3 platform centre to platform joint.
l1:
  type: double
  default: 0.4
  unit: m
  description: active link length l1 [m] (Appendix A)
  lo: 0.001
  hi: 10.0

l2:
  type: double
  default: 0.6
  unit: m
  description: passive link length l2 [m] (Appendix A)
  lo: 0.001
  hi: 10.0

l3:
  type: double
  default: 0.4
  unit: m
  description: platform centre to platform joint l3 [m] (Appendix A)
  lo: 0.001
  hi: 10.0

# Motor (base joint) positions x_oi, y_oi [m] (A.9-A.10).
base_x:
  type: double_array
  default: [0.0, 1.0, 0.5]
  unit: m
  description: motor x positions x_oi [m] (A.9)
  lo: -10.0
  hi: 10.0
  size: 3

base_y:
  type: double_array
  default: [0.0, 0.0, 0.8660254037844386]
  unit: m
  description: motor y positions y_oi [m] (A.10)
  lo: -10.0
  hi: 10.0
  size: 3

# Platform joint angle offsets [rad] (A.6-A.8): phi_i = phi + offset_i, and platform joint i sits at
# (x, y) - l3 (cos phi_i, sin phi_i) (A.4-A.5).  pi/6, 5 pi/6, -pi/2.
platform_joint_offsets:
  type: double_array
  default: [0.5235987755982988, 2.6179938779914944, -1.5707963267948966]
  unit: rad
  description: platform joint offsets phi_i - phi [rad] (A.6-A.8)
  lo: -7.0
  hi: 7.0
  size: 3

# Masses [kg] and inertias [kg m^2] (bodies 1-3 active links, 4-6 passive links, 7 platform).
active_link_mass:
  type: double_array
  default: [3.0, 3.0, 3.0]
  unit: kg
  description: active link masses m1..m3 [kg]
  lo: 1.0e-06
  hi: 1000.0
  size: 3

active_link_inertia:
  type: double_array
  default: [0.04, 0.04, 0.04]
  unit: kg m^2
  description: active link inertias I1..I3 [kg m^2]
  lo: 1.0e-09
  hi: 1000.0
  size: 3

passive_link_mass:
  type: double_array
  default: [1.0, 1.0, 1.0]
  unit: kg
  description: passive link masses m4..m6 [kg]
  lo: 1.0e-06
  hi: 1000.0
  size: 3

passive_link_inertia:
  type: double_array
  default: [0.12, 0.12, 0.12]
  unit: kg m^2
  description: passive link inertias I4..I6 [kg m^2]
  lo: 1.0e-09
  hi: 1000.0
  size: 3

platform_mass:
  type: double
  default: 8.0
  unit: kg
  description: platform mass m7 [kg]
  lo: 1.0e-06
  hi: 1000.0

platform_inertia:
  type: double
  default: 0.0817
  unit: kg m^2
  description: platform inertia I7 [kg m^2]
  lo: 1.0e-09
  hi: 1000.0

# Reference point of the printed link inertias: 'centroidal' (about the link's centre of mass, which
# sits at mid-length) or 'proximal' (about the link's base-side joint: the motor for an active link,
# the elbow for a passive link; then I_c = I - m (l/2)^2).  The paper prints 0.04 = m l1^2/12 (a
# centroidal rod value) and 0.12 = m l2^2/3 (a rod about its end); 'proximal' is impossible for the
# active links (it would give a negative centroidal inertia).  See docs/dynamics.md.
inertia_reference_active:
  type: string
  default: centroidal
  unit: '-'
  description: reference point of the printed active link inertias [-]
  choices: [centroidal, proximal]

inertia_reference_passive:
  type: string
  default: centroidal
  unit: '-'
  description: reference point of the printed passive link inertias [-]
  choices: [centroidal, proximal]

# Gravity in the plane of motion [m/s^2]; (0, 0) = horizontal plane (the default reading).
gravity:
  type: double_array
  default: [0.0, 0.0]
  unit: m/s^2
  description: 'gravity in the plane of motion [m/s^2] (0, 0: horizontal)'
  lo: -100.0
  hi: 100.0
  size: 2

# Working mode of each leg: the sign in A.1, theta_i = alpha_i + mode_i * psi_i.
# Chosen by the home-pose analysis (docs/home-pose.md): "+++" (theta_i = alpha_i + psi_i for every
# leg).  Its mirror image "---" with phi_0 = +112.5 deg is equally good; the other six are worse.
working_modes:
  type: int_array
  default: [1, 1, 1]
  unit: '-'
  description: working mode sign per leg in A.1 [-] (+1 or -1)
  lo: -1
  hi: 1
  size: 3

# Home pose (x_p0, y_p0, phi_0) [m, m, rad]: centre of the butterfly path (Eq. 33-34).
# Chosen by the home-pose analysis (docs/home-pose.md): phi_0 = -112.5 deg; along the whole path
# both normalised singularity margins stay >= 0.6566 (type 1: 0.6567, type 2: 0.6566).
home_pose:
  type: double_array
  default: [0.4917, 0.2895, -1.9635]
  unit: m, m, rad
  description: butterfly centre (x_p0, y_p0, phi_0) [m, m, rad]
  lo: -10.0
  hi: 10.0
  size: 3
