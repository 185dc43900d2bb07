"""Launch the vat-cmr node beside other ROS 2 nodes.

    ros2 launch launch/vat_cmr.launch.py params_file:=config/vat_cmr.yaml

The node is a plain executable (no rcl); ExecuteProcess passes the ROS 2
arguments it understands (--params-file, -r, -p).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration


def generate_launch_description():
    params = LaunchConfiguration("params_file")
    ns = LaunchConfiguration("namespace")
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value="config/vat_cmr.yaml"),
        DeclareLaunchArgument("namespace", default_value="/"),
        DeclareLaunchArgument("vat_cmr", default_value="vat-cmr"),
        ExecuteProcess(
            cmd=[LaunchConfiguration("vat_cmr"), "node", "--params-file", params,
                 "--ros-args", "-r", ["__ns:=", ns]],
            output="screen",
            additional_env={"VAT_CMR_ALLOW_NETWORK": "1"},
        ),
    ])
