# Health of the simulator at header.stamp (simulation time).
std_msgs/Header header
uint64 step
string timing                      # lockstep | realtime
uint32 rejected_commands           # malformed torque commands (NaN, inf, wrong length) so far
uint32 saturated_steps             # steps in which the applied torque was clipped, so far
uint32 deadline_misses             # realtime: steps started later than due + deadline_tolerance
uint32 missed_commands             # steps run without a fresh command (watchdog or late command)
uint32 refused_commands            # commands whose session is not this run's (stray or other cell)
uint32 stale_commands              # commands for a step already passed (duplicate, late or garbage)
uint32 watchdog_trips              # realtime: times the watchdog tripped so far
uint64 session                     # this run's token (ActuatorState.session)
bool clock_running                 # false while the start state is held (realtime: until step 0 is answered)
string[] command_publishers        # nodes on the graph publishing on the command topic
string[] intruders                 # of those, every one but the paired controller (seen so far)
bool saturated                     # the torque of the last step was clipped
bool watchdog_tripped              # realtime: the controller fell silent, zero torque applied
float64 singularity_margin         # smallest normalised margin of both singularity kinds [-]
string message
