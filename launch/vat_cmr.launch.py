"""Launch the vat-cmr node from the installed vat_cmr package.

    ros2 launch vat_cmr vat_cmr.launch.py
    ros2 launch vat_cmr vat_cmr.launch.py params_file:=/path/robot.yaml namespace:=robot

A launch_ros Node, so what a parent launch sets reaches it: a
PushRosNamespace (or the namespace argument) becomes `-r __ns:=`, SetRemap
rules become `-r from:=to`, SetParameter and parameter files become
`--params-file`, all after `--ros-args`, which `vat-cmr node` parses as rcl
does. The default parameters are the installed share/vat_cmr/config/vat_cmr.yaml.

The node is a plain executable on RustDDS (no rcl): launch_ros finds it in
lib/vat_cmr, where colcon-ros-cargo installs it.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory("vat_cmr")
    return LaunchDescription([
        DeclareLaunchArgument(
            "params_file",
            default_value=os.path.join(share, "config", "vat_cmr.yaml"),
            description="the node's parameters (a `vat_cmr:` or `/**:` block)"),
        DeclareLaunchArgument(
            "namespace", default_value="",
            description="pushed below any namespace of a parent launch"),
        Node(
            package="vat_cmr",
            executable="vat-cmr",
            name="vat_cmr",
            namespace=LaunchConfiguration("namespace"),
            arguments=["node"],
            parameters=[LaunchConfiguration("params_file")],
            output="screen",
            # The node refuses to speak DDS outside a private network
            # namespace unless told it is on a robot's network.
            additional_env={"VAT_CMR_ALLOW_NETWORK": "1"},
        ),
    ])
