<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ebus_sim</name>
  <version>0.1.0</version>
  <description>ebus-abs bring-up and tooling: scenarios, graph runner, lockstep clock, MCAP recorder and replayer, metrics, reports, the ebus CLI.</description>
  <maintainer email="team@ebus-abs.invalid">ebus-abs team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ebus_msgs_py</exec_depend>
  <exec_depend>ebus_plant</exec_depend>
  <exec_depend>ebus_bcu</exec_depend>
  <exec_depend>ebus_mcu</exec_depend>
  <exec_depend>ebus_vcu</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-pydantic</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-can</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
