<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vat_cmr</name>
  <version>0.1.0</version>
  <description>Visual-audio-tactile cross-modal retrieval (VAT-CMR) as a ROS 2 node, written in Rust on ros2-client and RustDDS.</description>
  <maintainer email="vat-cmr@example.com">vat-cmr maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- The node speaks DDS itself (RustDDS): no rcl, no C message libraries
       to link. vat_cmr_msgs is here so that a workspace builds it first and
       `ros2 interface` / rclpy peers know the node's types. -->
  <depend>vat_cmr_msgs</depend>

  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <export>
    <!-- colcon-ros-cargo: `cargo ament-build` installs the binary into
         lib/vat_cmr (where `ros2 run` and launch_ros look), package.xml and
         the ament index marker, and [package.metadata.ros] install_to_share
         of Cargo.toml (config/, launch/, onnx/models). -->
    <build_type>ament_cargo</build_type>
  </export>
</package>
