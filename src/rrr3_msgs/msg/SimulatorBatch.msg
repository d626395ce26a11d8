# The simulator's data messages of a span of steps, in one message for a recorder in another
# process (the simulator's record_batch_steps): it holds, in publishing order, exactly the
# messages the simulator made for each topic over the span (with its decimation, re-sent samples
# and event statuses included), whatever the live topic carries. The recorder writes them into
# its bag one by one, on their own topics (docs/recording.md, "Batches").
#
# clock, actuators/state, platform/state and disturbance come as columns, one row per message
# (flat arrays, three values a row for a vector: entries 3i, 3i+1, 3i+2 of message i), since
# their messages have a fixed form (empty frame_id, this batch's session, the disturbance model
# below): serialising ten steps of them is a few array copies, not forty nested messages. The
# events and decimated topics (commands, joint_states, status) come as the messages themselves.
uint64 session                       # this run's token (ActuatorState.session)
uint64 sequence                      # 0, 1, 2 ... per batch: a gap means a lost batch
uint64 first_step                    # the span's steps, first_step .. last_step
uint64 last_step
# clock: rosgraph_msgs/Clock, its stamp [ns of simulation time] per message
int64[] clock_ns
# actuators/state: rrr3_msgs/ActuatorState per row (header.stamp, step, session, 4 vectors)
int64[] state_ns
uint64[] state_step
float64[] state_position             # 3 per row [rad]
float64[] state_velocity             # 3 per row [rad/s]
float64[] state_acceleration         # 3 per row [rad/s^2]
float64[] state_effort               # 3 per row [N m]
# platform/state: rrr3_msgs/PlatformState per row
int64[] platform_ns
float64[] platform_pose              # 3 per row: x, y [m]; phi [rad]
float64[] platform_velocity          # 3 per row
float64[] platform_acceleration      # 3 per row
# disturbance: rrr3_msgs/Disturbance per row (model: disturbance_model)
int64[] disturbance_ns
float64[] disturbance_effort         # 3 per row [N m]
string disturbance_model
# actuators/command: every TorqueCommand the simulator received over the span, in order of
# receipt (applied, stale, refused or rejected alike), as it came
TorqueCommand[] commands
sensor_msgs/JointState[] joint_states  # joint_states
SimulatorStatus[] status             # simulator/status
