# Every reference marker of one frame, in the reference's order.

# As in TactileFeatures: stamp = capture time, frame_id = the sensor.
std_msgs/Header header
# The frame's position in its source's stream, from 0.
uint64 sequence
Marker[] markers
