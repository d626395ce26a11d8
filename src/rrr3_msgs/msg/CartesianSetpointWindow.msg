# Consecutive setpoints of a planned path, published ahead of need (the trajectory node's
# window_rate_hz): setpoint i is the desired platform motion at stamp_ns[i] (simulation time,
# increasing); its pose, velocity and acceleration are entries 3i, 3i+1, 3i+2 of the arrays below
# (flat arrays: a window of 100 setpoints is four array copies to read, not 100 messages).
# Order of every triple: x [m], y [m], phi [rad] (as CartesianSetpoint).
std_msgs/Header header    # stamp: the simulation time (/clock) the window was made at
int64[] stamp_ns          # [ns of simulation time], one per setpoint
float64[] pose            # 3 per setpoint: x, y [m]; phi [rad]
float64[] velocity        # 3 per setpoint [m/s, m/s, rad/s]
float64[] acceleration    # 3 per setpoint [m/s^2, m/s^2, rad/s^2]
