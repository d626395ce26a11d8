# What the controller did for the sample at header.stamp (simulation time).
std_msgs/Header header
uint64 step
string mode                        # rac | flrac | flrac_afc | rac_afc | flrac_aafc | rac_aafc
float64[3] pose_error              # x_des - x_act: [m, m, rad]
float64[3] velocity_error          # [m/s, m/s, rad/s]
float64[3] disturbance_estimate    # AFC estimate tau_d* [N m] (zeros without AFC)
float64[3] effort                  # commanded torque [N m] (after the controller's own limit)
bool saturated                     # the command was clipped to the torque limit
bool near_singularity              # a singularity margin fell below its threshold
float64 singularity_margin         # smallest normalised margin of both singularity kinds [-]
bool setpoint_stale                # no setpoint for this instant: the last one is held
uint32 rejected_inputs             # every rejected input so far (= the three counts below)
string message                     # human-readable note ('' when all is well)
# Rejected inputs, each kind counted since start (rejected_inputs above is their sum), each logged
# (throttled, with the running count):
uint32 rejected_samples            # sensor samples with NaN/inf: the last good torque was held
uint32 rejected_setpoints          # non-finite, unreachable or singular setpoints (the controller's model, setpoint_min_margin)
uint32 stale_setpoints             # setpoints that came after their sample had been answered: dropped
bool setpoint_held                 # this sample's setpoint was refused: the last good one is held (setpoint_stale is set too)
float64[3] inertia_estimate        # online AFC inertia IN, diagonal [kg m^2] (estimated in every mode, applied by *_aafc)
