<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ebus_plant</name>
  <version>0.1.0</version>
  <description>Electric city bus plant: 7-DOF body, Burckhardt tyres and roads, pneumatic brakes, motor, driveline, battery; and the plant node.</description>
  <maintainer email="team@ebus-abs.invalid">ebus-abs team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ebus_msgs_py</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- numba (pip, requirements/requirements.txt) is optional: with it the plant runs its
       compiled cycle (ebus_plant.compiled), without it the reference, with the same results -->
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
