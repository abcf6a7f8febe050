"""Launch the simulated epc_ros graph on a ROS machine (the same nodes as `epc-ros sim`).

    ros2 launch epc_ros sim.launch.py params_file:=<run>/params.yaml

`epc-ros sim` writes such a params file (vehicle config + scenario + sim wiring) into each
run directory. The nodes, their order and their executables are epc_ros.graph.nodes'
SIM_NODES and NODES, read from the installed package, as `epc-ros sim` reads them.
"""

from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from epc_ros.graph.nodes import NODES, SIM_NODES
from launch import LaunchDescription


def generate_launch_description():
    params_file = LaunchConfiguration("params_file")
    nodes = [
        Node(package="epc_ros", executable=NODES[name].executable, name=name, output="screen",
             parameters=[params_file])
        for name in SIM_NODES
    ]
    return LaunchDescription([
        DeclareLaunchArgument("params_file",
                              description="parameters of every node (see `epc-ros sim`)"),
        *nodes,
    ])
