<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ahis_studies</name>
  <version>0.1.0</version>
  <description>Simulation studies: time-domain scenarios, peak-value tables and ride/handling comparisons on the plant and LQG cores.</description>
  <maintainer email="rig-software@ahis.example.org">AHIS rig software team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>ahis_common</exec_depend>
  <exec_depend>ahis_plant_sim</exec_depend>
  <exec_depend>ahis_lqg</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
