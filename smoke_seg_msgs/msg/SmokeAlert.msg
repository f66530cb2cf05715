# Temporally filtered smoke alert, one per processed image. header is the input image's header.
std_msgs/Header header
# true while at least one confirmed detection is present.
bool active
# Number of confirmed detections in this image.
uint32 confirmed_count
# Largest area fraction among confirmed detections (0 when none).
float32 max_area_fraction
# Seconds (by image stamps) since the current alert was first confirmed; 0 when not active.
float64 seconds_since_first_confirmed
