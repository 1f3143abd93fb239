<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ebus_msgs_py</name>
  <version>0.1.0</version>
  <description>The ebus-abs contract: CAN matrix (DBC), E2E-protected frame codecs, topic table, QoS, units.</description>
  <maintainer email="team@ebus-abs.invalid">ebus-abs team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-cantools-pip</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
