# The position task's output, the attitude task's setpoint (NED, FRD).
std_msgs/Header header
uint64 cycle          # cycle id of the plant state it was computed from
float64 thrust        # collective thrust, N
float64 roll          # rad
float64 pitch         # rad
float64 yaw           # rad
float64[3] sliding    # sliding variables s_x, s_y, s_z
float64[3] accel_cmd  # commanded acceleration U (m/s^2, NED), before limits
