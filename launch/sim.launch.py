"""Launch the simulated epc_ros graph on a ROS machine (the same nodes as `epc-ros sim`).

    ros2 launch epc_ros sim.launch.py params_file:=<run>/params.yaml

`epc-ros sim` writes such a params file (vehicle config + scenario + sim wiring) into each
run directory. The node list must equal epc_ros/tools/sim_graph.py's SIM_NODES: a test
parses this file and checks it.
"""

from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

SIM_NODES = ("recorder", "controller", "driver", "input", "odometry", "operator", "plant")


def generate_launch_description():
    params_file = LaunchConfiguration("params_file")
    nodes = [
        Node(package="epc_ros", executable=name, name=name, output="screen",
             parameters=[params_file])
        for name in SIM_NODES
    ]
    return LaunchDescription([
        DeclareLaunchArgument("params_file",
                              description="parameters of every node (see `epc-ros sim`)"),
        *nodes,
    ])
