# A tacflow node's counters, published once a second and when the node stops.

std_msgs/Header header
# The node: sensor or pair.
string node
# Frames or messages taken in.
uint64 taken
# Messages published on the node's main topic.
uint64 published
# Inputs the node could not use, by kind (malformed, encoding, size, decode, skipped, unpaired,
# ...), each logged once per kind.
string[] problem_kinds
uint64[] problem_counts
# The newest problem, in words; empty while there is none.
string last_problem
