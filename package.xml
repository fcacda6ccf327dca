<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>eha_control</name>
  <version>0.1.0</version>
  <description>Finite-time disturbance-observer control (FTDO + FT-DOTC) of an electro-hydraulic actuator: rig model, controller, ROS 2 nodes, MCAP recording and offline analysis.</description>
  <maintainer email="eha-control@example.com">eha_control maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- mypyc (part of mypy) compiles the controller's hot path, control/compiled.py;
       without it the same sources build and run interpreted -->
  <build_depend>python3-mypy</build_depend>
  <build_depend>python3-dev</build_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend version_gte="0.10.11">python3-rosbags-pip</exec_depend>
  <exec_depend version_gte="1.6.0">python3-mcap-pip</exec_depend>
  <!-- the studies' executor (studies/executor.py): an embedded LocalCluster or a lab's cluster -->
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <!-- io.*.type DynamicJointState (ros2_control rigs); the package runs without it -->
  <exec_depend>control_msgs</exec_depend>

  <test_depend>ament_copyright</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-mypy</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-mcap-ros2-support-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
