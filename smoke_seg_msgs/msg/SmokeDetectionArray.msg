# All smoke regions found in one image. header is the input image's header.
std_msgs/Header header
# Size of the source image the pixel coordinates refer to.
uint32 image_width
uint32 image_height
# The model that produced the mask (its file name and PIDNet variant).
string model
SmokeDetection[] detections
