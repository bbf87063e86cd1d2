# Something that happened to the run.
std_msgs/Header header
string kind          # started, joined, lost, fault, stopped
string participant   # plant, disturbance, or empty
string text          # for "stopped": the final report, JSON
