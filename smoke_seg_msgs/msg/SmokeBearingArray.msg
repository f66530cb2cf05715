# The world bearings of one image's smoke regions (only while a pose matched the image: the
# node never guesses one). header is the input image's header.
std_msgs/Header header
SmokeBearing[] bearings
