# Every fire located (smoke_seg_fuse: fused across the vehicles it listens to).
std_msgs/Header header
SmokeLocation[] locations
