# Plant (simulated 3-RRR) settings: rrr3_sim.plant.PlantConfig.  Robot geometry, inertia and gravity
# come from rrr3_model/config/robot.yaml.
# Entry format (rrr3_model.schema): type, default, unit, description (unit in brackets), lo/hi
# (inclusive, every element), size, choices, read_only (default true). The one source of the
# defaults, the ROS declarations, the dataclass's field checks, docs/nodes.md and the --params-file
# files (tools/params_schema.py).

# Control period [s]: the torque command is held over dt (zero-order hold).  1 kHz.
dt:
  type: double
  default: 0.001
  unit: s
  description: simulation step = control period dt [s]
  lo: 1.0e-06
  hi: 1.0

# Integrator sub-steps per control period and integrator name (rk4: classical Runge-Kutta 4).
substeps:
  type: int
  default: 1
  unit: '-'
  description: integrator sub-steps per dt [-]
  lo: 1
  hi: 1000

integrator:
  type: string
  default: rk4
  unit: '-'
  description: fixed-step integrator [-]
  choices: [rk4]

# Actuator torque limit per joint [N m] (symmetric saturation, reported per step).  Chosen at 10x
# the paper's disturbance amplitude (20 N m): the butterfly itself needs a few N m, so the limit
# only acts on faults or violent transients.
torque_limit:
  type: double_array
  default: [200.0, 200.0, 200.0]
  unit: N m
  description: actuator torque limit per joint [N m]
  lo: 1.0e-06
  hi: 1000000.0
  size: 3

# Singularity stop [dimensionless, in [0, 1)]: the plant raises (PlantStateError, with both margins
# in the message) instead of taking a state whose smaller normalised singularity margin
# (rrr3_model.closed_form.margin_terms: type 1 = min |sin| of the elbow angles, type 2 = inverse
# condition number of the homogenised A) is below this value.  Near a singularity the dynamics turn
# stiff and fixed-step RK4 returns garbage long before an exactly singular state; the butterfly keeps
# both margins above 0.65 (docs/home-pose.md).  0 = stop only at exactly singular states.
singularity_stop_margin:
  type: double
  default: 0.001
  unit: '-'
  description: stop the plant when the smaller normalised singularity margin falls below this [-]
  lo: 0.0
  hi: 0.999999

# Initial state.  initial_pose: [] means robot.yaml's home_pose (the plant knows no path; whoever
# runs a path, the closed loop, the cell or the launch file, passes the path's start pose and
# velocity from the trajectory, rrr3_study.scenario.start_state).  initial_velocity
# [m/s, m/s, rad/s]: zeros = at rest.
initial_pose:
  type: double_array
  default: []
  unit: m, m, rad
  description: initial platform pose (x, y, phi) [m, m, rad]; [] = robot.yaml's home_pose
  lo: -10.0
  hi: 10.0

initial_velocity:
  type: double_array
  default: [0.0, 0.0, 0.0]
  unit: m/s, m/s, rad/s
  description: initial platform velocity [m/s, m/s, rad/s]
  lo: -100.0
  hi: 100.0
  size: 3

# Disturbance torque on the active joints (rrr3_sim.disturbance): none | harmonic | harmonics |
# step | noise.  The paper's is the named disturbance `harmonic` in config/disturbances.yaml.
disturbance:
  type: mapping
  default: {model: none}
  unit: '-'
  description: disturbance torque on the active joints [-] (rrr3_sim.disturbance config mapping; the node declares it flat as disturbance.*, disturbance_parameters.yaml)
