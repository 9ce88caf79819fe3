<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>flap_analysis</name>
  <version>0.1.0</version>
  <description>QSBE model, cycle-averaged reduction and stability slopes; live analysis node and offline bag analyzer.</description>
  <maintainer email="flap@example.org">flap developers</maintainer>
  <license>Apache-2.0</license>

  <!-- optional at run time: without it /tf_static is derived from /robot_description -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>flap_common</exec_depend>
  <exec_depend>flap_bag</exec_depend>
  <exec_depend>flap_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- rosbags (PyPI, pinned in requirements.txt) reads and writes bags without rosbag2 -->
  <!-- foxglove-sdk (PyPI, pinned in requirements.txt): foxglove_node's WebSocket server -->
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- dask and distributed (PyPI, pinned in requirements.txt): only for the scheduler option of flap-analyze -->

  <test_depend>python3-pytest</test_depend>
  <!-- websockets (PyPI, pinned in requirements.txt): the test client of foxglove_node -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
