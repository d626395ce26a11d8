<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rrr3_study</name>
  <version>0.1.0</version>
  <description>ROS-free studies of the 3-RRR cell (no ROS import): scenarios, the closed loop (reference and compiled engines), divergence, metrics, sweeps and their figures, plots, animation, the adaptive-AFC study.</description>
  <maintainer email="rrr3@example.com">rrr3 cell team</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>

  <exec_depend>rrr3_model</exec_depend>
  <exec_depend>rrr3_sim</exec_depend>
  <exec_depend>rrr3_control</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pandas</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
