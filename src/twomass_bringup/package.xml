<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>twomass_bringup</name>
  <version>0.2.0</version>
  <description>Graph files, the launcher that starts them, bag replay through estimator nodes</description>
  <maintainer email="dev@twomass.invalid">twomass developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>twomass_common</exec_depend>
  <exec_depend>twomass_bags</exec_depend>
  <exec_depend>twomass_plant</exec_depend>
  <exec_depend>twomass_control</exec_depend>
  <exec_depend>twomass_estimators</exec_depend>
  <exec_depend>twomass_sim</exec_depend>
  <exec_depend>twomass_nodes</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-setproctitle</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
