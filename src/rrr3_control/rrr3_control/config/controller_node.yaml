# The controller node's own parameters (rrr3_common.params.load_node_settings): what
# ControllerConfig (controller.yaml) does not hold. Entry format: see rrr3_sim simulator_node.yaml.
setpoint_timeout:
  default: 0.5
  description: "wait this long for a sample's setpoint before holding the last one and flagging setpoint_stale [s wall]"
  lo: 1.0e-4
  hi: 100.0
  read_only: false
status_decimation:
  default: 1
  description: "publish /controller/status every N samples (and whenever a flag or the message changes) [-]"
  lo: 1
  hi: 100000
  read_only: false
setpoint_stream:
  default: true
  description: "subscribe the per-setpoint stream setpoint (rrr3_msgs/CartesianSetpoint) beside the windows on setpoint/window (always subscribed); both feed one buffer by stamp: a window's setpoint of a stamp held already is ignored (duplicate_setpoints), a stream setpoint replaces what is held; false: windows only (cell_processes in real time, whose trajectory publishes windows) [-]"
status_batch_samples:
  default: 0
  description: "for a recorder in another process: every this many samples publish the controller/status messages made over them (status_decimation and the statuses on changes) as one rrr3_msgs/ControllerStatusBatch on controller/batch (reliable, transient local, depth 100), the partial batch on exit; the live controller/status then carries every status_live_decimation-th sample's status (docs/recording.md); 0 = off [samples]"
  lo: 0
  hi: 100000
status_live_decimation:
  default: 10
  description: "with status_batch_samples > 0: controller/status goes out live only for samples n with n % (status_decimation x N) == 0; the batches hold every status [-]"
  lo: 1
  hi: 100000
setpoint_capacity:
  default: 100000
  description: "setpoints kept while waiting for their samples; the oldest is dropped beyond [-]"
  lo: 1
  hi: 10000000
diagnostics_rate:
  default: 1.0
  description: "publish /diagnostics (DiagnosticArray) every 1/rate of simulation time (counted in samples); 0 = off [Hz of simulation time]"
  lo: 0.0
  hi: 1000.0
diagnostics_stale_samples:
  default: [1, 50]
  description: "diagnostics timing: WARN, ERROR at this many samples answered with a held (stale) setpoint within one diagnostics period [-]"
  lo: 1
  hi: 1000000000
diagnostics_rejected_inputs:
  default: [1, 10]
  description: "diagnostics inputs: WARN, ERROR at this many rejected sensor samples or setpoints within one diagnostics period [-]"
  lo: 1
  hi: 1000000000
diagnostics_faults:
  default: [1, 10]
  description: "diagnostics inputs: WARN, ERROR at this many samples without a control-law result (last torque held) within one diagnostics period [-]"
  lo: 1
  hi: 1000000000
diagnostics_saturated_samples:
  default: [1, 500]
  description: "diagnostics saturation: WARN, ERROR at this many torque-clipped samples within one diagnostics period [-]"
  lo: 1
  hi: 1000000000
diagnostics_singularity_margin:
  default: [0.2, 0.05]
  description: "diagnostics singularity: WARN, ERROR below this normalised singularity margin (smallest since the previous report) [-]"
  lo: 0.0
  hi: 1.0
newest_sample_only:
  default: false
  description: "real time: on each sample take every sample already queued and answer only the newest (the older ones are counted as skipped_samples, never answered: the simulator has stepped past them); false answers every sample in order, as lockstep needs [-]"
own_loop:
  default: false
  description: "executable only (real time): wait for samples and setpoints on a wait set holding just those two subscriptions and handle them directly; the executor (parameters, timers, graph checks) gets a non-blocking turn every 10 ms; saves the executor's per-callback cost (~0.1 ms here) twice per step [-]"
smoke_test:
  default: false
  description: "executables contract: accepted; the controller runs until stopped either way [-]"
name_check_wait:
  default: 3.0
  description: "executable start-up: watch the graph this long for another node of this fully qualified name and refuse to start (exit 2) if one shows up; Fast DDS discovery across processes takes up to ~2.5 s here, so a shorter wait can miss it; 0 = one look [s wall]"
  lo: 0.0
  hi: 60.0
name_check_period:
  default: 1.0
  description: "after start-up: look for a node of this fully qualified name this often and warn when one appears; 0 = never [s wall]"
  lo: 0.0
  hi: 3600.0
setpoint_min_margin:
  default: 0.01
  description: "refuse a setpoint whose pose is unreachable for the controller's own model, or whose smaller normalised singularity margin is below this, and hold the last good one (setpoint_held); the trajectory refuses paths below its check_margin 0.05, the simulator stops below 0.001 [-]"
  lo: 0.0
  hi: 1.0
exit_on_done:
  default: true
  description: "executable: end (exit 0, as after SIGINT) once the run is over, i.e. the simulator's writer of actuators/state had matched and is gone (done, stopped, interrupted; a killed simulator once its DDS lease expires); false keeps the controller up for the next run; cell_processes and the launch file end their nodes themselves and set it false [-]"
