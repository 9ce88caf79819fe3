<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>flap_bag</name>
  <version>0.1.0</version>
  <description>rosbag2 I/O for flap (no rclpy): contract typestore and message definitions, the segmented crash-safe writer, metadata, recovery and salvage, the fast WrenchStamped reader.</description>
  <maintainer email="flap@example.org">flap developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>flap_common</exec_depend>
  <!-- the .msg files are read at run time to build the typestore -->
  <exec_depend>flap_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- rosbags (PyPI, pinned in requirements.txt) reads and writes bags without rosbag2 -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
