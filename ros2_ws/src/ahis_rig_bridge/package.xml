<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ahis_rig_bridge</name>
  <version>0.1.0</version>
  <description>Real-rig bridge: binary serial link to the rig microcontroller (ADC frames up, command frames down) with the plant's topic contract, and a fake device for tests.</description>
  <maintainer email="rig-software@ahis.example.org">AHIS rig software team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>ahis_common</exec_depend>
  <exec_depend>ahis_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>ahis_plant_sim</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
