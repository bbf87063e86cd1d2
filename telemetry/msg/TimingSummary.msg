# One task's timing over the last second (published once a second per task).
std_msgs/Header header
string task
uint64 releases
float64 rate_hz
float64 last_latency_us
float64 p50_latency_us    # upper edges of logarithmic buckets, at most 19 % above
float64 p99_latency_us
float64 max_latency_us
float64 max_exec_us
uint64 misses
uint64 overruns
uint64 skipped
uint64 total_releases
uint64 total_misses
# The run so far, as weakly-hard constraints count misses (deadline misses and skipped
# releases): the longest run of consecutive misses, and the most misses in any window of 10, 100
# and 1000 consecutive releases.
uint64 max_consecutive_misses
uint32[3] max_misses_in_window
