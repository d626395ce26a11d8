<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rrr3_testing</name>
  <version>0.1.0</version>
  <description>Testing one's own controller on the 3-RRR cell: run_cell_in_process (the simulator, the trajectory and a built-in mode, a plug-in law or one's own rclpy node in one process, on a private context and DDS domain, in lockstep) and the pytest plugin rrr3_testing (entry-point group pytest11) with the fixture rrr3_cell.</description>
  <maintainer email="rrr3@example.com">rrr3 cell team</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rrr3_msgs</exec_depend>
  <exec_depend>rrr3_model</exec_depend>
  <exec_depend>rrr3_common</exec_depend>
  <exec_depend>rrr3_sim</exec_depend>
  <exec_depend>rrr3_control</exec_depend>
  <exec_depend>rrr3_study</exec_depend>
  <exec_depend>rrr3_recording</exec_depend>
  <exec_depend>rrr3_bringup</exec_depend>
  <exec_depend>python3-pytest</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
