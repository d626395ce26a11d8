<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rrr3_recording</name>
  <version>0.1.0</version>
  <description>Recording of the 3-RRR cell: the recorder node (rosbag2 bags, MCAP or SQLite), bag reading into runs, reindexing of interrupted bags, per-step coverage.</description>
  <maintainer email="rrr3@example.com">rrr3 cell team</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rrr3_msgs</exec_depend>
  <exec_depend>rrr3_common</exec_depend>
  <exec_depend>rrr3_model</exec_depend>
  <exec_depend>rrr3_control</exec_depend>
  <exec_depend>rrr3_study</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
