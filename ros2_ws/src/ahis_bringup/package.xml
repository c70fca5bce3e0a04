<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ahis_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the rig graph: launch files, graph configurations, the ahis command-line tool and process supervision.</description>
  <maintainer email="rig-software@ahis.example.org">AHIS rig software team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>ahis_common</exec_depend>
  <exec_depend>ahis_msgs</exec_depend>
  <exec_depend>ahis_plant_sim</exec_depend>
  <exec_depend>ahis_lqg</exec_depend>
  <exec_depend>ahis_sysid</exec_depend>
  <exec_depend>ahis_safety</exec_depend>
  <exec_depend>ahis_rig_bridge</exec_depend>
  <exec_depend>ahis_studies</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>ahis_live</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
