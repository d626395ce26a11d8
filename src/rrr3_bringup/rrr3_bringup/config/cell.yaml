# The cell executable's own parameters (rrr3_common.params.load_node_settings). The graph nodes'
# parameters come from the scenario (rrr3_study config/scenarios/<name>.yaml) and the packages' YAML.
# Entry format: see rrr3_sim simulator_node.yaml.
scenario:
  default: demo
  description: "scenario name (rrr3_study/config/scenarios/<name>.yaml) or YAML path [-]"
output_dir:
  default: ""
  description: "results folder; '' = none. The bag goes to <output_dir>/bag [-]"
record:
  default: true
  description: "record a rosbag2 bag into <output_dir>/bag (needs output_dir) [-]"
timing:
  default: lockstep
  description: "simulator timing [-]"
  choices: [lockstep, realtime]
control_rate_hz:
  default: 0.0
  description: "control rate: the simulator samples for the controller and takes its command every plant rate / control_rate_hz plant steps (a whole number, refused before anything starts otherwise), the plant integrating at its own step under a zero-order hold; the controller's control_period and the trajectory's grid period follow it (rrr3_bringup.graph_parameters); 0 = the plant rate [Hz]"
  lo: 0.0
  hi: 1.0e+6
executor:
  default: events
  description: "executor of the one process: events (rclpy.experimental.EventsExecutor, about 2x faster here) or single_threaded [-]"
  choices: [single_threaded, events]
mode:
  default: ""
  description: "controller mode; '' = the scenario's [-]"
duration:
  default: 0.0
  description: "run length [s of simulation]; 0 = the scenario's"
  lo: 0.0
  hi: 1.0e+6
wall_timeout:
  default: 0.0
  description: "give up after this long [s wall]; 0 = 60 s + 30 x duration"
  lo: 0.0
  hi: 1.0e+6
overwrite:
  default: false
  description: "replace an existing bag in <output_dir>/bag [-]"
report:
  default: true
  description: "after recording, write metrics.json and the figures into <output_dir> (rrr3_bringup.report) [-]"
animation:
  default: false
  description: "with report: also write <output_dir>/animation.gif, the mechanism moving (rrr3_study.animation) [-]"
foxglove_port:
  default: 0
  description: "live view: the simulator serves the run to the Foxglove app on this TCP port (rrr3_sim simulator foxglove_port; docs/visualization.md); 0 = off [-]"
  lo: 0
  hi: 65535
foxglove_rate_hz:
  default: 30.0
  description: "live view: the simulator's foxglove_rate_hz [Hz of simulation time]"
  lo: 0.1
  hi: 1000.0
smoke_test:
  default: false
  description: "tiny run of the default scenario, timing and executor (0.02 s, no recording) to check the executable [-]"
domain_id:
  default: -1
  description: "DDS domain of the run; -1 = ROS_DOMAIN_ID if set, else a free one of its own (rrr3_bringup.isolation, docs/processes.md) [-]"
  lo: -1
  hi: 232
