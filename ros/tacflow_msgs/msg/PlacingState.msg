# The placing controller node's state, one message per control step.

std_msgs/Header header
# The controller's state: hold, descend, place, release, done or fault.
string state
# Why the last step commanded no motion (a refused input), empty when it moved.
string fault
# The inputs the node refused since it started, by kind (stale, out_of_order, frozen,
# implausible, malformed, no_input).
string[] refused_kinds
uint64[] refused_counts
# Steps taken since the node started.
uint64 steps
