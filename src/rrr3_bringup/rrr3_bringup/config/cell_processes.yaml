# The cell_processes executable's own parameters (rrr3_common.params.load_node_settings). The
# children's parameters come from the scenario through rrr3_bringup.graph_parameters, as the
# launch file's do. Entry format: see rrr3_sim simulator_node.yaml.
scenario:
  default: demo
  description: "scenario name (rrr3_study/config/scenarios/<name>.yaml) or YAML path [-]"
mode:
  default: ""
  description: "controller mode; '' = the scenario's [-]"
disturbance:
  default: ""
  description: "named disturbance (rrr3_sim config/disturbances.yaml: none | harmonic); '' = the scenario's [-]"
duration:
  default: 0.0
  description: "run length [s of simulation]; 0 = the scenario's"
  lo: 0.0
  hi: 1.0e+6
timing:
  default: lockstep
  description: "simulator timing [-]"
  choices: [lockstep, realtime]
control_rate_hz:
  default: 0.0
  description: "control rate: the simulator samples for the controller and takes its command every plant rate / control_rate_hz plant steps (a whole number, refused before anything starts otherwise), the plant integrating at its own step under a zero-order hold; the controller's control_period and the trajectory's grid period follow it (rrr3_bringup.graph_parameters); 0 = the plant rate [Hz]"
  lo: 0.0
  hi: 1.0e+6
output_dir:
  default: ""
  description: "results folder: run.json, the children's parameter files and logs, and (record) the bag in <output_dir>/bag; '' = none [-]"
record:
  default: true
  description: "with output_dir: start the recorder too (the simulator waits for it: required_subscribers) [-]"
overwrite:
  default: false
  description: "replace a previous run in output_dir (its run.json, summary, logs, parameter files and, when recording, its bag); false: a run into an output_dir holding a run.json, or a bag when recording, is refused before anything starts (exit 1) [-]"
start_timeout:
  default: 60.0
  description: "wait this long for each child's 'ready' before the simulator starts [s wall]"
  lo: 1.0
  hi: 3600.0
wall_timeout:
  default: 0.0
  description: "stop the cell (exit 1) after this long [s wall]; 0 = 60 s + 30 x duration"
  lo: 0.0
  hi: 1.0e+6
stop_timeout:
  default: 15.0
  description: "after SIGINT/SIGTERM, wait this long for a child to exit before SIGKILL [s wall]"
  lo: 0.1
  hi: 600.0
realtime_priority:
  default: 0
  description: "timing realtime, opt-in: once each child is ready, run it (every thread) under SCHED_FIFO, the simulator and the controller at this priority, the trajectory at priority - 1, the recorder at priority - 2 (rrr3_bringup.scheduling); refused by the OS: a warning, normal scheduling, noted in run.json scheduling; 0 = normal scheduling; lockstep: unused [-]"
  lo: 0
  hi: 80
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
marker_rate:
  default: -1.0
  description: "the simulator's marker_rate (/robot_markers and /platform/pose) [Hz of simulation time]; negative (-1) = the graph's own: the simulator's 30 Hz in lockstep, off in real time (a MarkerArray costs about 1 ms of the simulator's thread, a whole 1 kHz period: docs/processes.md); 0 = off"
  lo: -1.0
  hi: 1.0e+4
smoke_test:
  default: false
  description: "tiny job: the default scenario for 0.02 s, lockstep, three processes, no recorder, in a temporary folder [-]"
