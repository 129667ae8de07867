# One reference marker in one frame.

uint8 MATCHED=0
uint8 INFERRED=1
uint8 MISSING=2

# Position in the reference frame, px, image axes (x right, y down).
float32[2] reference_px
# Position in this frame, px, image axes; a prediction for a MISSING marker.
float32[2] position_px
# Displacement [dx, dz], px, sensor frame (x right, z up).
float32[2] displacement_px
# MATCHED, INFERRED or MISSING.
uint8 state
# The dot touches the image border in the reference (its centroid is biased).
bool edge
# Local curl and divergence, dimensionless; NaN without enough matched neighbours.
float32 curl
float32 divergence
