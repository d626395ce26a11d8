# The recorder executable's parameters (rrr3_common.params.load_node_settings); use_sim_time is
# rclpy's own. Entry format: see rrr3_sim simulator_node.yaml.
output_dir:
  default: ""
  description: "bag directory to create; '' = rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory [-]"
storage:
  default: mcap
  description: "rosbag2 storage plugin [-]"
  choices: [mcap, sqlite3]
topics:
  default: [""]
  description: "topics to record, relative names resolved against the recorder's namespace; a cell topic's type is known, any other's is read from the graph; [''] = every cell topic (rrr3_recording.bag_io.CELL_TOPICS) [-]"
overwrite:
  default: false
  description: "replace an existing bag directory at output_dir [-]"
smoke_test:
  default: false
  description: "record into a temporary folder (removed at the end) to check the executable [-]"
all:
  default: false
  description: "record every topic of the graph, also topics that appear later (as ros2 bag record -a; hidden topics and the recorder's own status excluded); topics then adds nothing [-]"
discovery_timeout:
  default: 5.0
  description: "how long to wait at start for a publisher to tell the type of a named topic that is not a cell topic; later ones are subscribed when they appear [s wall]"
  lo: 0.0
  hi: 3600.0
flush_period:
  default: 0.25
  description: "at most this much recording stays in memory: the MCAP chunk is closed and written (sqlite3: committed) at least this often, so a SIGKILL loses at most about this much; 0 = rosbags' default (1 MiB chunks, sqlite3 commit at the end) [s wall]"
  lo: 0.0
  hi: 3600.0
status_period:
  default: 1.0
  description: "publish diagnostic_msgs/DiagnosticStatus on recorder/status (messages, gaps, missing steps per topic) this often; 0 = no status topic [s wall]"
  lo: 0.0
  hi: 3600.0
own_loop:
  default: false
  description: "executable only (real time across processes): wait on a wait set holding just the recorded topics' subscriptions and take their messages directly (rrr3_common.own_loop); the executor (timers, graph polls, status, /clock for use_sim_time receive stamps) gets a non-blocking turn every 10 ms [-]"
exit_on_done:
  default: true
  description: "executable: end (exit 0, the bag finalised, as after SIGINT) once the run is over, i.e. the recorded topics had a publisher and none but the recorder's own is left (the simulator, trajectory and controller ended; with all, any other node keeps it up, every node publishing /rosout); false records until stopped; cell_processes and the launch file end their nodes themselves and set it false [-]"
batches:
  default: false
  description: "take the per-step topics the simulator and the controller also publish in batches (clock, actuators/state, platform/state, disturbance, joint_states, simulator/status, actuators/command; controller/status) from their batch topics simulator/batch and controller/batch instead (the simulator's record_batch_steps, the controller's status_batch_samples) and write their messages into the bag on their own topics, as without; so no per-step delivery reaches the recorder (docs/recording.md, Batches) [-]"
