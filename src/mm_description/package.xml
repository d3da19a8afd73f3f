<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mm_description</name>
  <version>0.1.0</version>
  <description>What the robot is: Table I parameters, the generated URDF, kinematics and the Pinocchio dynamics model of Fareh et al. (Robotica 2019); the topic contract and the parameter schema; and how every node process of the workspace runs (mm_description.runtime, whose node-shell modules import rclpy).</description>
  <maintainer email="maintainers@mm-decentralized.invalid">mm maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <!-- compiles the batched engine's contraction; without it the same numbers in numpy, slower -->
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-sympy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
