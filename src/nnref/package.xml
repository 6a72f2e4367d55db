<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>nnref</name>
  <version>0.1.0</version>
  <description>
    Neural reference compensation for force-tracking impedance control on a sealed controller:
    two-link plant with a stiff wall, a sealed impedance controller and an online neural network
    that rewrites only the desired trajectory.
  </description>
  <maintainer email="maintainers@nnref.dev">nnref maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- What the code imports (tests/test_package_xml.py checks it): ROS packages by name,
       Python modules by rosdep key; the *-pip keys are PyPI packages (requirements.txt). The
       optional [rl] extra (requirements-rl.txt: stable-baselines3, torch) is not declared. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-gymnasium-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
