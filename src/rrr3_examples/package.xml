<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rrr3_examples</name>
  <version>0.1.0</version>
  <description>Examples of extending the 3-RRR cell from a package of one's own: example_ctc, a computed-torque PD registered as a controller plug-in (entry-point group rrr3_control.controllers); foreign_pd, a controller node of one's own that imports only rclpy, the message packages and numpy and speaks the simulator's command protocol.</description>
  <maintainer email="rrr3@example.com">rrr3 cell team</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>

  <exec_depend>rrr3_control</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rrr3_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>rrr3_bringup</test_depend>
  <test_depend>rrr3_model</test_depend>
  <test_depend>rrr3_sim</test_depend>
  <test_depend>rrr3_study</test_depend>
  <test_depend>rrr3_testing</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
