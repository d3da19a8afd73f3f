<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mm_bringup</name>
  <version>0.1.0</version>
  <description>How the robot runs: configuration, process orchestration, MCAP recording, replay and analysis (the mm command line).</description>
  <maintainer email="maintainers@mm-decentralized.invalid">mm maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>mm_description</exec_depend>
  <exec_depend>mm_control</exec_depend>
  <exec_depend>mm_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-pyarrow-pip</exec_depend>
  <exec_depend>python3-ray-pip</exec_depend>
  <exec_depend>python3-optuna-pip</exec_depend>
  <exec_depend>python3-cmaes-pip</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-websockets</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
