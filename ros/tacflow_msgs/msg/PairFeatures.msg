# Two sensors' features (the two fingers of a parallel gripper), in sensor 1's (left's)
# tactile frame: x right, z up. Unknown values are NaN.

# stamp: the mean of the two frames' capture times, s; frame_id: the pair node's.
std_msgs/Header header

# Diff = mean z-displacement of sensor 1 minus that of sensor 2 (paper eq. 4), px.
float32 diff_px
# Diff in mm of gel; NaN when either sensor has no scale.
float32 diff_mm
# Mean of the two sensors' curls, sensor 2's mirrored when the node is asked to, dimensionless.
float32 curl
# Each sensor's curl in sensor 1's frame, dimensionless.
float32 curl_left
float32 curl_right
# Capture time of the left frame minus the right frame's, ms.
float64 skew_ms
# Each frame's sequence number in its source.
uint64 sequence_left
uint64 sequence_right
# Each frame's flags; both empty for a clear pair.
string[] flags_left
string[] flags_right
# Whether each sensor's contact slides against its gel (gross slip: the object slides in the
# grasp).
bool gross_slip_left
bool gross_slip_right
