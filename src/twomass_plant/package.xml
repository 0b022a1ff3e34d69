<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>twomass_plant</name>
  <version>0.2.0</version>
  <description>Two-mass plant (eqs. 1-4): shaft, backlash, friction, torque loop, encoders</description>
  <maintainer email="dev@twomass.invalid">twomass developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>twomass_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
