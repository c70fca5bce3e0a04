<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ahis_safety</name>
  <version>0.1.0</version>
  <description>Rig safety: limit monitoring, trips, watchdogs and diagnostics.</description>
  <maintainer email="rig-software@ahis.example.org">AHIS rig software team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>ahis_common</exec_depend>
  <exec_depend>ahis_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
