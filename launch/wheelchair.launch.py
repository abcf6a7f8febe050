"""Bring up the wheelchair's epc_ros nodes on a robot: controller, input, odometry, driver.

    ros2 launch epc_ros wheelchair.launch.py namespace:=NS params_file:=FILE use_sim_time:=false

Arguments and remaps: epc_ros.graph.launch_plans.bringup_arguments("wheelchair"); any
node's exit ends the launch (see that module).
"""

from epc_ros.ros_io.launch_actions import bringup_launch_description


def generate_launch_description():
    return bringup_launch_description("wheelchair")
