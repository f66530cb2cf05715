# One connected smoke region found in one image by smoke_seg.
# Pixel coordinates are in the source image (not the model input): x right, y down, origin top-left.

# Identity of this region across frames, assigned by the temporal filter (0 when untracked).
uint32 track_id
# Mean smoke probability over the region's pixels, 0..1.
float32 score
# Highest smoke probability among the region's pixels, 0..1: the figure the alert's score averages.
float32 peak
# Smallest axis-aligned box holding the region (do_rectify is always false).
sensor_msgs/RegionOfInterest bbox
# Region size, in pixels and as a fraction of the image (width * height).
uint32 area_pixels
float32 area_fraction
# Centre of mass of the region's pixels.
float32 centroid_x
float32 centroid_y
# Plume base: the lowest smoke pixel (largest y; the mean x of that row's smoke pixels).
# This is where the fire is, and what localisation downstream needs.
float32 base_x
float32 base_y
# Bearing of the plume base in the camera optical frame, radians.
# azimuth: positive to the right of the optical axis (+x); elevation: positive above it (-y).
float64 base_azimuth
float64 base_elevation
# true: computed from camera_info intrinsics (K, or P when rectified);
# false: from the node's nominal horizontal field of view with the principal point at the image centre.
bool bearing_from_intrinsics
# Temporal filter state: frames in which this track was seen, when it was first seen,
# and whether it has been confirmed (seen in k of the last n frames).
uint32 frames_seen
builtin_interfaces/Time first_seen
bool confirmed
