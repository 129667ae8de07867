# One frame's tactile features, as one line of `tacflow features`.
# Displacements are in the sensor frame: x right, z up (the image's y axis flipped).
# A value that is unknown for this frame is NaN (see `flags`); act only on frames whose
# `flags` is empty.

# stamp: the frame's capture time, s, on the sensor's monotonic clock.
# frame_id: the sensor (the node's frame_id parameter).
std_msgs/Header header

# The frame's name in its source (a file path, or SOURCE#SEQUENCE).
string frame
# The frame's position in its source's stream, from 0.
uint64 sequence
# Frames lost right before this one.
uint64 dropped_before

# Markers found in the reference frame.
uint32 markers_reference
# Dots accepted by detection in this frame.
uint32 markers_detected
# Markers matched to a dot of this frame.
uint32 matched
# Markers placed by their matched neighbours' motion.
uint32 inferred
# Markers neither matched nor inferred.
uint32 missing

# Mean displacement of the matched markers, [dx, dz], px of the input frame; NaN when none.
float32[2] mean_displacement_px
# The same in mm of gel; NaN without a scale.
float32[2] mean_displacement_mm
# mm of gel per px of the input frame; NaN without a scale.
float64 mm_per_px
# Mean curl over the markers with a valid field (the paper's Curl), dimensionless.
float32 curl
# Mean divergence over the markers with a valid field, dimensionless.
float32 divergence

# Contact: whether anything touches the gel (with hysteresis over the stream).
bool in_contact
# The contact's area, px^2 of the input frame (0 without contact), and mm^2 (NaN without a
# scale or a contact).
float32 contact_area_px2
float32 contact_area_mm2
# The contact's centroid [x, y], image px (x right, y down); NaN without contact.
float32[2] contact_centroid_px
# Slip inside the contact: the share of its markers that follow the stick motion, 0 to 1, and
# the footprint's slide against the gel, px; NaN when unknown.
float32 stick_ratio
float32 slip_px
# The stick share fell below its threshold (partial slip), and the contact slides against the
# gel (gross slip).
bool partial_slip
bool gross_slip

# The names of the set flags (no_markers, low_match, no_field, dot_overflow, tracking_lost,
# foreign_pattern, shading_changed, faint_dots, mirrored, image_damaged:
# docs/output-fields.md); empty for a clear frame.
string[] flags

# Wall time of the tracker on this frame, ms.
float64 elapsed_ms
# From the frame's receipt to its features, ms.
float64 latency_ms
