<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypenamespace="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>smoke_seg_node</name>
  <version>0.1.0</version>
  <description>The smoke_seg ROS 2 node (camera images in; smoke masks, detections, alerts, bearings and fire locations out), the fleet's fuse node and the bag tools, built by cargo; the launch and parameter files. `ros2 run smoke_seg_node smoke_seg_node`, `ros2 launch smoke_seg_node smoke_seg_node.launch.yaml`.</description>
  <maintainer email="maintainers@smoke-seg.invalid">smoke_seg maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>

  <!-- the messages the node publishes, for `ros2 topic echo` and rclpy subscribers -->
  <exec_depend>smoke_seg_msgs</exec_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
