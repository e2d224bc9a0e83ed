<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>c130_ftc_controllers</name>
  <version>0.1.0</version>
  <description>
    Fault-tolerant controllers for the C-130 fuel system on one topic contract: model
    predictive control, offline RL and online RL by variable n-step tree backup (Ahmed,
    Khorasgani and Biswas, 2018), and the none / all_open / random baselines.
  </description>
  <maintainer email="maintainers@c130-ftc.org">C-130 FTC maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>c130_fuel_sim</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
