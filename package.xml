<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>direct_str_ros</name>
  <version>0.1.0</version>
  <description>
    Direct self-tuning regulator (direct model-reference adaptive control) for an uncertain
    first-order plant, deployed as rclpy nodes: simulated plant, reference generator,
    reference model, adaptive controller and a lockstep simulation clock.
  </description>
  <maintainer email="maintainers@direct-str-ros.dev">direct_str_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- pip only (no rosdep key): rosbags for run_scenario's bags; the tests read them with
       mcap and mcap-ros2-support (setup.py's 'test' extra) -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <!-- the compiled offline loop is tested when numba is there -->
  <test_depend>python3-numba</test_depend>
  <!-- the install test builds the package with colcon and finds it in the ament index -->
  <test_depend>ament_index_python</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
