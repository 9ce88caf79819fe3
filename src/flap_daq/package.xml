<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>flap_daq</name>
  <version>0.1.0</version>
  <description>F/T acquisition: the daq_node and its sim, NI-DAQmx and ATI Net F/T backends.</description>
  <maintainer email="flap@example.org">flap developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>flap_common</exec_depend>
  <exec_depend>flap_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- nidaqmx (PyPI, pinned in requirements.txt) for backend:=nidaqmx only; imported lazily -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
