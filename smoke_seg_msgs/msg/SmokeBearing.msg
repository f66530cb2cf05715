# One plume base's bearing as a ray in the world: where a camera was and which way it saw the
# plume base, at the image's time. What a fuse node intersects across frames and vehicles.

# The detection's track (smoke_seg_msgs/SmokeDetection track_id) in the publishing node.
uint32 track_id
# Whether the temporal filter has confirmed that track.
bool confirmed
# The camera's position, WGS84 (degrees; metres above the ellipsoid, as sensor_msgs/NavSatFix).
float64 latitude
float64 longitude
float64 altitude
# The ray's direction at the camera: azimuth clockwise from true north and elevation above the
# local horizontal (east-north-up at the camera), radians.
float64 azimuth
float64 elevation
# Standard deviation of the direction (each axis), radians: the pixel and the attitude together.
float64 sigma
