<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>coop_kinematics</name>
  <version>0.1.0</version>
  <description>
    Kinematics of serial robots by the product of matrix exponentials, and of two
    cooperating robots: per-robot nodes turn sensor_msgs/JointState into the tip pose,
    twists, accelerations and Jacobian; a cooperation node publishes the tool's motion
    relative to the workpiece.
  </description>
  <maintainer email="maintainers@coop-kinematics.dev">coop-kinematics maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <!-- cooperative_servo: ~/pause_servo (SetBool), ~/collision_markers (MarkerArray) -->
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-sympy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- analyze_bag: plots and progress bar; rosbags (bags) and pyarrow (Parquet) have no
       rosdep key and come with pip from requirements/base.txt -->
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>ament_index_python</test_depend>
  <test_depend>pinocchio</test_depend>
  <test_depend>domain_coordinator</test_depend>
  <test_depend>example-robot-data</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
