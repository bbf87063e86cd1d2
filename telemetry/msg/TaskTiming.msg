# One release of one task of the executive's schedule. Instants are CLOCK_MONOTONIC ns.
std_msgs/Header header
string task               # its name in the schedule: "position", "attitude", "estimator", a user's task
uint64 release            # this task's release count
uint64 frame              # minor frame of the release
uint64 release_ns
uint64 start_ns           # 0 when skipped
uint64 end_ns
uint64 deadline_ns
float64 release_latency_us
float64 exec_us
float64 response_us
bool deadline_miss
bool overrun
bool skipped
