<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>c130_bringup</name>
  <version>0.1.0</version>
  <description>
    Brings up the C-130 fault-tolerant-control graph: the plant, the fault injector and a
    controller as processes started through ros2 run, and the tools that run trials on it.
  </description>
  <maintainer email="maintainers@c130-ftc.org">C-130 FTC maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>c130_fuel_sim</exec_depend>
  <exec_depend>c130_ftc_controllers</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- The MCAP writer and reader; from PyPI (requirements.txt) where rosdep has no key. -->
  <exec_depend>python3-mcap</exec_depend>
  <!-- The live view's Foxglove WebSocket server (foxglove-sdk) and its client
       (websockets); from PyPI (requirements.txt): rosdep has no key for foxglove-sdk. -->
  <exec_depend>python3-websockets</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
