"""The simulated epc_ros graph (the nodes of `epc-ros sim`), ended by the plant.

    ros2 launch epc_ros sim.launch.py scenario:=wheelchair_short_elastic [out:=DIR]

The plan (nodes, order, parameters, exit rule) is epc_ros.graph.launch_plans.sim_plan.
"""

from epc_ros.ros_io.launch_actions import sim_launch_description


def generate_launch_description():
    return sim_launch_description()
