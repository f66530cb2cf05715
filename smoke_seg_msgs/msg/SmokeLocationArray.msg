# Every fire located: smoke_seg_node's ~/fire_locations, one per image with a pose (each
# confirmed track's estimate); smoke_seg_fuse's fire_locations (fused across the vehicles it
# listens to).
std_msgs/Header header
SmokeLocation[] locations
