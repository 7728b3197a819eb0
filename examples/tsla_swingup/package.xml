<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tsla_swingup</name>
  <version>0.1.0</version>
  <description>Energy swing-up (Astrom and Furuta 2000) with an LQR catch: an example TS-LA controller plugin (tsla.controllers entry point swingup).</description>
  <maintainer email="team@ts-la.dev">TS-LA team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>tsla_controllers</exec_depend>
  <exec_depend>tsla_msgs_py</exec_depend>
  <exec_depend>tsla_plant</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
