<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>c130_example_controllers</name>
  <version>0.1.0</version>
  <description>Example controller plugins for the C-130 fuel-system arena: a rule of thumb
    (mirror_pairs) and a policy trained in Gymnasium (learned_policy), with its trainer.</description>
  <maintainer email="maintainers@c130-ftc.org">C-130 FTC maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>c130_fuel_sim</exec_depend>
  <exec_depend>c130_ftc_controllers</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
