<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rrr3_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the 3-RRR cell: the runners (one-process cell, cell_processes, reproduce, report, sweep) and the launch file.</description>
  <maintainer email="rrr3@example.com">rrr3 cell team</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rrr3_msgs</exec_depend>
  <exec_depend>rrr3_common</exec_depend>
  <exec_depend>rrr3_model</exec_depend>
  <exec_depend>rrr3_sim</exec_depend>
  <exec_depend>rrr3_control</exec_depend>
  <exec_depend>rrr3_study</exec_depend>
  <exec_depend>rrr3_recording</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
