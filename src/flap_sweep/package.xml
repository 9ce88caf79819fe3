<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>flap_sweep</name>
  <version>0.1.0</version>
  <description>Sweep orchestrator, lossless recorder and the demo supervisor.</description>
  <maintainer email="flap@example.org">flap developers</maintainer>
  <license>Apache-2.0</license>

  <!-- optional at run time: without it /tf_static is derived from /robot_description -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>flap_common</exec_depend>
  <exec_depend>flap_bag</exec_depend>
  <exec_depend>flap_msgs</exec_depend>
  <exec_depend>flap_analysis</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- the launch files (launch/*.launch.py) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- rosbags (PyPI, pinned in requirements.txt) reads and writes bags without rosbag2 -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
