<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>control_msgs</name>
  <version>5.0.0</version>
  <description>
    Test-only, wire-compatible subset of ros-controls/control_msgs (Jazzy/Kilted layout):
    FollowJointTrajectory and the tolerance messages it needs. Built into the e2e venv by
    tests/e2e/setup.sh because control_msgs has no PyPI wheel. Not for installation in a
    ROS 2 workspace (it would shadow the real control_msgs); colcon ignores it (COLCON_IGNORE).
  </description>
  <maintainer email="tray_transport@example.com">tray_transport</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>trajectory_msgs</depend>
  <depend>action_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
