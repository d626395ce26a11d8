# The trajectory node's own parameters (rrr3_common.params.load_node_settings): what
# ButterflyParams (trajectory.yaml) does not hold. The setpoint grid period defaults to the
# controller's control_period (controller.yaml). Entry format: see rrr3_sim simulator_node.yaml.
stream:
  default: true
  description: "publish the per-setpoint stream on setpoint (rrr3_msgs/CartesianSetpoint, one message per grid setpoint, lookahead ahead of /clock); the recorder records it as the bag's /setpoint; false with windows on: windows only [-]"
lookahead:
  default: 0.05
  description: "stream: publish setpoints this far ahead of /clock [s of simulation]; must cover the simulator's clock_decimation periods"
  lo: 0.0
  hi: 100.0
window_rate_hz:
  default: 0.0
  description: "publish windows of future setpoints on setpoint/window (rrr3_msgs/CartesianSetpointWindow: every grid setpoint not yet sent up to window_length ahead of /clock, consecutive windows never overlap) once per 1 / this of simulation time, at the first /clock of each such period; the trajectory then needs /clock only at this rate; 0 = no windows [Hz of simulation time]"
  lo: 0.0
  hi: 1000.0
window_length:
  default: 0.25
  description: "windows: reach this far ahead of /clock; must exceed the window period 1 / window_rate_hz (refused otherwise) and also cover the simulator's clock_decimation periods and the trajectory's wake_period, so that the controller's buffer holds the setpoint of every sample before it comes [s of simulation]"
  lo: 0.0
  hi: 100.0
marker_rate:
  default: 30.0
  description: "publish /setpoint/pose (PoseStamped, the desired pose at the /clock time) at this rate; 0 = off [Hz of simulation time]"
  lo: 0.0
  hi: 1.0e+4
path_marker_rate:
  default: 1.0
  description: "publish the whole desired path on /robot_markers (namespace desired_path, frame world) at the first /clock and then at this rate; 0 = off [Hz of simulation time]"
  lo: 0.0
  hi: 1000.0
max_catch_up:
  default: 1.0
  description: "a /clock advance needing more setpoints than the lookahead window is a burst (several ticks taken at once by a CPU-starved node: every setpoint in between is published) up to this much simulated time, beyond it a clock jump (only the window of the new time is published, the rest skipped and counted) [s of simulation]"
  lo: 0.0
  hi: 100.0
own_loop:
  default: false
  description: "executable only (real time across processes): wait for /clock on a wait set holding just that subscription and handle it directly (rrr3_common.own_loop), taking /clock at most every wake_period; the executor (parameters, timers, graph checks) gets a non-blocking turn every 10 ms [-]"
wake_period:
  default: 0.005
  description: "own_loop: after a wake, sleep until this long has passed before taking /clock again (the queued ticks are then taken together); the lookahead (windows: window_length) keeps the setpoints ahead meanwhile, so it must stay below lookahead / 2 (window_length / 2; refused otherwise); 0 = wake on every /clock [s wall]"
  lo: 0.0
  hi: 1.0
smoke_test:
  default: false
  description: "executables contract: accepted; the trajectory node runs until stopped either way [-]"
name_check_wait:
  default: 3.0
  description: "executable start-up: watch the graph this long for another node of this fully qualified name (two trajectories would both publish every setpoint) and refuse to start (exit 2) if one shows up; Fast DDS discovery across processes takes up to ~2.5 s here; 0 = one look [s wall]"
  lo: 0.0
  hi: 60.0
name_check_period:
  default: 1.0
  description: "after start-up: look for a node of this fully qualified name this often and warn when one appears; 0 = never [s wall]"
  lo: 0.0
  hi: 3600.0
exit_on_done:
  default: true
  description: "executable: end (exit 0, as after SIGINT) once the run is over, i.e. the simulator's writer of clock had matched and is gone (done, stopped, interrupted; a killed simulator once its DDS lease expires); false keeps the trajectory up for the next run; cell_processes and the launch file end their nodes themselves and set it false [-]"
