# Rotor speed commands from the attitude task ("+" layout: 1 front, 2 right, 3 aft, 4 left).
std_msgs/Header header
uint64 cycle              # cycle id of the plant state it was computed from
float64[4] rotor_speeds   # rad/s
bool saturated            # the mixer clamped at least one rotor
