<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ahis_live</name>
  <version>0.1.0</version>
  <description>Live view of the rig: the graph's topics over the Foxglove WebSocket protocol (foxglove-sdk) and a browser scope served on localhost. Read-only.</description>
  <maintainer email="rig-software@ahis.example.org">AHIS rig software team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>ahis_common</exec_depend>
  <exec_depend>ahis_msgs</exec_depend>
  <exec_depend>ahis_sysid</exec_depend>
  <exec_depend>ahis_safety</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <!-- foxglove-sdk and websockets come from PyPI (requirements.txt); no rosdep key -->
  <exec_depend>rcl_interfaces</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
