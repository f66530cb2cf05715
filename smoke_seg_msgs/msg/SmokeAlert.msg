# Temporally filtered smoke alert, one per processed image. header is the input image's header.
std_msgs/Header header
# true from the frame a confirmed track raised the alert until alert_clear_after seconds pass
# without a detection continuing it.
bool active
# Number of detections in this image whose tracks are confirmed.
uint32 confirmed_count
# Largest area fraction among those detections (0 when none).
float32 max_area_fraction
# Seconds (by image stamps) since the current alert was raised; 0 when not active.
float64 seconds_since_first_confirmed
# When the current alert was raised (the image stamp); zero when not active.
builtin_interfaces/Time since
# The alerting track's score: the mean of its regions' peak smoke probabilities over its last
# confirm_n sightings (0 when not active).
float32 confidence
# The alerting track's novelty when last seen: the share of the cells its regions covered that lie
# outside the camera's habitual detection places (the scenery memory; 1 without one; 0 when not
# active). The alert is raised by novel sightings and clears once its track covers habitual
# cells only for alert_clear_after seconds.
float32 novelty
# The alerting track (the detections' track_id); 0 when not active.
uint32 track_id
# The alerting track's area (fraction of the image, all its regions) when last seen, and when
# first seen.
float32 area_fraction
float32 start_area_fraction
# Where the alerting track's fire is: one element once it has been located (a pose matched its
# images), none otherwise (never a made-up position).
SmokeLocation[<=1] location
