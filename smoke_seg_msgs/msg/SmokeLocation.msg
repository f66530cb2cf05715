# Where a fire is: the estimated ground position of one plume's base.
# header: the stamp of the newest bearing used; frame_id "wgs84".
std_msgs/Header header
# The track in the publishing node (smoke_seg_node: the detections' track_id; smoke_seg_fuse:
# its fire number, stable while the fire is seen).
uint32 track_id
# WGS84, degrees; metres above the ellipsoid.
float64 latitude
float64 longitude
float64 altitude
# Covariance of the position in east-north-up metres at the fire, row-major (as
# sensor_msgs/NavSatFix's position_covariance).
float64[9] position_covariance
# false: one view, the latest ray met flat ground at the ground altitude;
# true: bearings from different positions intersected (least squares, outliers rejected).
bool triangulated
# How many bearings were used, and how many rejected as outliers.
uint32 bearing_count
uint32 rejected_count
# Largest distance between the cameras of the bearings used, metres.
float64 baseline
# RMS angle by which the bearings used miss the estimate, radians.
float64 rms_miss
# Distance from the newest bearing's camera, metres.
float64 range
