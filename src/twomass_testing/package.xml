<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>twomass_testing</name>
  <version>0.2.0</version>
  <description>pytest fixtures for tests over a running graph: domains, processes, streams</description>
  <maintainer email="dev@twomass.invalid">twomass developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>twomass_bags</exec_depend>
  <exec_depend>twomass_common</exec_depend>
  <exec_depend>twomass_nodes</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-pytest</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
