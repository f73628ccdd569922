<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dapcf</name>
  <version>0.1.0</version>
  <description>
    Disturbance-aware planning and control for quadrotor flight in narrow space: C++17 core
    (model, simulator, dual-loop INDI observers, MDNMPC, disturbance-aware planner, runtime).
    The core needs no ROS; this manifest lets colcon build it inside a ROS 2 workspace, where it
    installs the layer libraries, headers and a CMake package (find_package(dapcf), docs/ros2.md).
  </description>
  <maintainer email="dapcf@example.org">DAPCF developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>cmake</buildtool_depend>
  <!-- The MAVLink C headers are generated at configure/build time by pymavlink's mavgen. -->
  <buildtool_depend>python3</buildtool_depend>
  <build_depend>python3-pymavlink</build_depend>
  <depend>eigen</depend>
  <depend>coinor-libipopt-dev</depend>
  <depend>liboctomap-dev</depend>
  <depend>libdynamicedt3d-dev</depend>
  <depend>ompl</depend>
  <depend>libssl-dev</depend>
  <depend>pkg-config</depend>
  <build_depend>liblbfgspp-dev</build_depend>
  <test_depend>gtest</test_depend>
  <test_depend>libbenchmark-dev</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
