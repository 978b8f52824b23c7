<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>star_teleop</name>
  <version>0.1.0</version>
  <description>Data collection: skeleton-glove and tracker teleoperation (glove FK, orientation-aware DexPilot retargeting), the MCAP recorder and the 30 Hz dataset export. No PyTorch.</description>
  <maintainer email="star@example.org">STAR robot stack team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>star_msgs_py</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>eigenpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-h5py</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-opencv</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
