<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>twomass_sim</name>
  <version>0.2.0</version>
  <description>The ROS-free closed loop: simulate into a bag, remake the shipped models</description>
  <maintainer email="dev@twomass.invalid">twomass developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>twomass_common</exec_depend>
  <exec_depend>twomass_bags</exec_depend>
  <exec_depend>twomass_plant</exec_depend>
  <exec_depend>twomass_control</exec_depend>
  <exec_depend>twomass_estimators</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
