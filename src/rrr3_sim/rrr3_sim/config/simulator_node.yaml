# The simulator node's own parameters (rrr3_common.params.load_node_settings): what no core
# dataclass holds. The plant's (dt, integrator, torque limit, start...) come from plant.yaml, the
# robot's from rrr3_model robot.yaml, the disturbance from plant.yaml / disturbances.yaml.
# Each entry: default, description (unit in brackets), optional lo/hi bounds, read_only (default
# true), choices. Write floats with a dot and an explicit exponent sign (1.0e+6): YAML 1.1.
timing:
  default: lockstep
  description: "lockstep: step k+1 only after the command answering step k; realtime: wall-clock timer, latest command held [-]"
  choices: [lockstep, realtime]
duration:
  default: 0.0
  description: "run length [s of simulation]; 0 = run until stopped"
  lo: 0.0
  hi: 1.0e+6
control_rate_hz:
  default: 0.0
  description: "control rate: the simulator publishes a sample (actuators/state) and expects the command answering it only every plant rate / control_rate_hz plant steps (a whole number, refused otherwise), the plant integrating at its own dt under a zero-order hold of the last command (a sampled-data system; realtime: the schedule, the watchdog, lateness and missed commands are per control period); the controller's control_period must be 1 / control_rate_hz (the runners set it: rrr3_bringup.graph_parameters); 0 = the plant rate 1 / dt, a sample every step [Hz]"
  lo: 0.0
  hi: 1.0e+6
command_timeout:
  default: 5.0
  description: "lockstep: stop with an error after this long without the answering command [s wall]"
  lo: 1.0e-3
  hi: 1.0e+4
resend_period:
  default: 0.2
  description: "lockstep: re-send the pending sample after this long without an answer (startup races) [s wall]"
  lo: 1.0e-3
  hi: 100.0
start_after_clock_subscriber:
  default: false
  description: "before the first step (both timings) wait also for a /clock subscriber, any one, not only for the controller; the cross-process graph sets it, and names the trajectory in required_clock_subscribers, since another /clock subscriber (a recorder's) can match first and /clock ticks sent before the trajectory is discovered are lost [-]"
watchdog_timeout:
  default: 0.05
  description: "realtime: zero torque after this long without a command [s wall]"
  lo: 1.0e-4
  hi: 100.0
clock_decimation:
  default: 1
  description: "publish /clock every N steps [-]"
  lo: 1
  hi: 100000
platform_decimation:
  default: 1
  description: "publish /platform/state every N steps [-]"
  lo: 1
  hi: 100000
disturbance_decimation:
  default: 1
  description: "publish /disturbance every N steps [-]"
  lo: 1
  hi: 100000
joint_state_decimation:
  default: 20
  description: "publish /joint_states every N steps [-]"
  lo: 1
  hi: 100000
status_decimation:
  default: 50
  description: "publish /simulator/status every N steps (and on events) [-]"
  lo: 1
  hi: 100000
record_batch_steps:
  default: 0
  description: "for a recorder in another process: every this many steps publish the data topics' messages of those steps (clock, actuators/state, platform/state, disturbance, joint_states, simulator/status, each with its decimation, and every TorqueCommand received) as one rrr3_msgs/SimulatorBatch on simulator/batch (reliable, transient local, depth 100), the partial batch at the run's end, on a stop and on SIGINT; the live data topics but actuators/state then carry every batch_live_decimation-th of their messages, and required_subscribers must subscribe to simulator/batch only (docs/recording.md); 0 = off [steps]"
  lo: 0
  hi: 100000
batch_live_decimation:
  default: 10
  description: "with record_batch_steps > 0: clock, platform/state, disturbance, joint_states and simulator/status go out live at every N-th of their messages (step k live when k % (its decimation x N) == 0; statuses with a message and the run's last /clock always), the batches hold every one; the trajectory's lookahead must cover clock_decimation x N steps [-]"
  lo: 1
  hi: 100000
publish_robot_description:
  default: true
  description: "publish the URDF of the robot (rrr3_model.urdf, the node's robot.* parameters) once at start on /robot_description (std_msgs/String, transient local, depth 1: late subscribers get it), for robot_state_publisher and RViz [-]"
marker_rate:
  default: 30.0
  description: "publish /robot_markers (MarkerArray of the mechanism and the actual-path trail, frame world) and /platform/pose at this rate; 0 = off [Hz of simulation time]"
  lo: 0.0
  hi: 1.0e+4
marker_trail_length:
  default: 100
  description: "points of the actual-path trail in /robot_markers (100 at 10 Hz: the last 10 s; each costs about 4 us to serialise) [-]"
  lo: 1
  hi: 100000
marker_trail_decimation:
  default: 3
  description: "add a trail point every N marker messages (3 at marker_rate 30 Hz: 10 Hz) [-]"
  lo: 1
  hi: 100000
diagnostics_rate:
  default: 1.0
  description: "publish /diagnostics (DiagnosticArray) at this rate, and once when the run ends; 0 = off [Hz of simulation time]"
  lo: 0.0
  hi: 1000.0
foxglove_port:
  default: 0
  description: "live view: serve the run to the Foxglove app on this TCP port (a Foxglove WebSocket server, foxglove-sdk: rrr3_sim.live_view; the app's Open connection, ws://localhost:PORT); 0 = off [-]"
  lo: 0
  hi: 65535
foxglove_host:
  default: 127.0.0.1
  description: "live view: the address the Foxglove server binds (0.0.0.0: every interface, for an app on another machine) [-]"
foxglove_rate_hz:
  default: 30.0
  description: "live view: a sample of the run (scene, pose, joints, torques) every 1 / this of simulation time; the desired poses and the diagnostics come at their own nodes' rates [Hz of simulation time]"
  lo: 0.1
  hi: 1000.0
diagnostics_deadline_misses:
  default: [1, 50]
  description: "diagnostics timing: WARN, ERROR at this many deadline misses within one diagnostics period [-]"
  lo: 1
  hi: 1000000000
diagnostics_missed_commands:
  default: [1, 50]
  description: "diagnostics timing: WARN, ERROR at this many steps without a fresh command within one diagnostics period [-]"
  lo: 1
  hi: 1000000000
diagnostics_rejected_commands:
  default: [1, 10]
  description: "diagnostics inputs: WARN, ERROR at this many rejected torque commands within one diagnostics period [-]"
  lo: 1
  hi: 1000000000
diagnostics_stale_commands:
  default: [1, 50]
  description: "diagnostics timing: WARN, ERROR at this many commands for a step already passed within one diagnostics period [-]"
  lo: 1
  hi: 1000000000
diagnostics_refused_commands:
  default: [1, 10]
  description: "diagnostics inputs: WARN, ERROR at this many commands of another session (stray or other cell) within one diagnostics period; any intruder publishing commands is WARN [-]"
  lo: 1
  hi: 1000000000
diagnostics_saturated_steps:
  default: [1, 500]
  description: "diagnostics saturation: WARN, ERROR at this many torque-clipped steps within one diagnostics period [-]"
  lo: 1
  hi: 1000000000
diagnostics_singularity_margin:
  default: [0.2, 0.05]
  description: "diagnostics singularity: WARN, ERROR below this normalised singularity margin (the plant stops at singularity_stop_margin) [-]"
  lo: 0.0
  hi: 1.0
smoke_test:
  default: false
  description: "executables contract: a run of its own; realtime: no start-up wait and no hold, the clock starts at once (the watchdog applies zero torque without a controller); lockstep: runs until stopped or done either way [-]"
required_subscribers:
  type: string_array
  default: []
  description: "node names that must subscribe to EVERY topic the simulator publishes before the first step, in both timings: 'recorder' matches a node of that name in any namespace, '/ns/recorder' exactly (a separate recorder: ['recorder']); bounded by start_wait_timeout [-]"
start_wait_timeout:
  default: 0.0
  description: "before the first step (both timings): stop with an error after this long waiting for the subscribers (the controller's, start_after_clock_subscriber, required_clock_subscribers, required_subscribers); 0 = command_timeout. Across processes 30 s (graph_parameters.CROSS_PROCESS_SIMULATOR: discovery of a process started earlier took up to 2.6 s here, docs/processes.md) [s wall]"
  lo: 0.0
  hi: 3600.0
required_clock_subscribers:
  type: string_array
  default: []
  description: "node names that must subscribe to clock (the graph shows each of them, and DDS has matched as many /clock subscribers as the graph shows) before the first step, in both timings: the nodes that run on the simulator's clock (the separate trajectory: ['trajectory']; a realtime run does not wait for it otherwise, and a reader discovered late misses the run: docs/processes.md); 'trajectory' matches a node of that name in any namespace, '/ns/trajectory' exactly; bounded by start_wait_timeout [-]"
summary_path:
  default: ""
  description: "write the run's summary JSON here when the simulator exits (done, stopped, SIGINT/SIGTERM), atomically (temporary file + rename): steps, times, real-time factor, command and deadline counters, lateness p50/p99/max, done, error, session, intruders (docs/nodes.md); '' = none [path]"
deadline_tolerance:
  default: 5.0e-4
  description: "realtime: a step is a deadline miss when it starts later than its due time t0 + (k + 1) dt plus this (default: half the 1 kHz period, the p99 lateness target) [s wall]"
  lo: 0.0
  hi: 10.0
intruder_check_period:
  default: 1.0
  description: "look at the graph for other publishers on the command topic this often (never per step) [s wall]"
  lo: 1.0e-2
  hi: 3600.0
command_interface:
  default: torque_command
  description: "the effort commands the simulator takes: torque_command (rrr3_msgs/TorqueCommand on actuators/command, step and session echoed), float64_multi_array (std_msgs/Float64MultiArray on forward_command_topic, a forward_command_controller's: the 3 actuated joints' efforts in order, answers the step awaiting a command) or joint_state (sensor_msgs/JointState on joint_command_topic, topic_based_ros2_control's: efforts by actuated joint name, answers the step of its header stamp); one writer on the topic in use, any other is an intruder [-]"
  choices: [torque_command, float64_multi_array, joint_state]
forward_command_topic:
  default: effort_controller/commands
  description: "command_interface float64_multi_array: the topic of the Float64MultiArray efforts (a forward_command_controller named effort_controller publishes on effort_controller/commands; relative: moved by the namespace) [-]"
joint_command_topic:
  default: joint_commands
  description: "command_interface joint_state: the topic of the JointState efforts (topic_based_ros2_control's joint_commands_topic; relative: moved by the namespace) [-]"
