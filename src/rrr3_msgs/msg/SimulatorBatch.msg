# The simulator's data messages of a span of steps, in one message for a recorder in another
# process (the simulator's record_batch_steps): each array holds, in publishing order, exactly the
# messages the simulator made for that topic over the span (with its decimation, re-sent samples
# and event statuses included), whatever the live topic carries. The recorder writes them into
# its bag one by one, on their own topics (docs/recording.md, "Batches").
uint64 session                       # this run's token (ActuatorState.session)
uint64 sequence                      # 0, 1, 2 ... per batch: a gap means a lost batch
uint64 first_step                    # the span's steps, first_step .. last_step
uint64 last_step
rosgraph_msgs/Clock[] clock          # clock
ActuatorState[] state                # actuators/state
PlatformState[] platform             # platform/state
Disturbance[] disturbance            # disturbance
# actuators/command: every TorqueCommand the simulator received over the span, in order of
# receipt (applied, stale, refused or rejected alike), as it came
TorqueCommand[] commands
sensor_msgs/JointState[] joint_states  # joint_states
SimulatorStatus[] status             # simulator/status
