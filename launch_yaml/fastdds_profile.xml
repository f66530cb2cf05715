<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS (rmw_fastrtps_cpp) profile for large images from RustDDS: a UDPv4 transport with a
     4 MiB receive buffer, built-in transports off. Without it, 640x480 rgb8 and larger images
     from smoke_seg_node are lost by Fast DDS subscribers. Use it with
     FASTRTPS_DEFAULT_PROFILES_FILE=/path/to/fastdds_profile.xml. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_big_buffers</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="smoke_seg_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>udp_big_buffers</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
