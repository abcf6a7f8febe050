"""Launch plans (``epc_ros.graph.launch_plans``) as ``launch_ros`` actions, for launch/*.py.

Imports ``launch`` and ``launch_ros`` when called (a ROS install has them; the pip-only
environment of ``make test`` does not, so the plans are tested and this adapter is run by
hand under the real ``ros2 launch``).
"""

from __future__ import annotations

from pathlib import Path

from epc_ros.graph.launch_plans import (
    LaunchPlan,
    bringup_arguments,
    bringup_plan,
    sim_plan,
)

__all__ = ["bringup_launch_description", "plan_actions", "sim_launch_description"]


def plan_actions(plan: LaunchPlan, *, reason: str) -> list:
    """One ``launch_ros.actions.Node`` per node of ``plan``; a node that ends the launch
    shuts it down when it exits, with ``reason``."""
    from launch.actions import Shutdown
    from launch_ros.actions import Node

    actions = []
    for node in plan.nodes:
        extra: dict = {}
        if plan.environment:
            extra["additional_env"] = dict(plan.environment)
        if node.ends_launch:
            extra["on_exit"] = [Shutdown(reason=f"{node.name} exited: {reason}")]
        actions.append(Node(package="epc_ros", executable=node.executable, name=node.name,
                            namespace=node.namespace, output="screen",
                            parameters=list(node.parameters),
                            remappings=list(node.remappings), **extra))
    return actions


def bringup_launch_description(vehicle: str):
    """``<vehicle>.launch.py``: the arguments of ``bringup_arguments``, then the nodes."""
    from ament_index_python.packages import get_package_share_directory
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch.substitutions import LaunchConfiguration

    from launch import LaunchDescription

    arguments = bringup_arguments(vehicle)

    def nodes(context):
        values = {argument.name: LaunchConfiguration(argument.name).perform(context)
                  for argument in arguments}
        params_file = values.pop("params_file") or str(
            Path(get_package_share_directory("epc_ros")) / "config" / f"{vehicle}.yaml")
        plan = bringup_plan(vehicle, params_file=params_file,
                            namespace=values.pop("namespace"),
                            use_sim_time=values.pop("use_sim_time"), device_topics=values)
        return plan_actions(plan, reason="the bring-up needs every node")

    return LaunchDescription([
        *(DeclareLaunchArgument(argument.name, default_value=argument.default,
                                description=argument.description) for argument in arguments),
        OpaqueFunction(function=nodes),
    ])


def sim_launch_description():
    """``sim.launch.py``: a bundled scenario (``scenario:=NAME``) on a fresh run directory,
    or a given ``params_file:=``; the launch ends when the plant does."""
    from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction
    from launch.substitutions import LaunchConfiguration

    from launch import LaunchDescription

    def nodes(context):
        params_file = LaunchConfiguration("params_file").perform(context)
        namespace = LaunchConfiguration("namespace").perform(context).strip()
        realtime = LaunchConfiguration("realtime").perform(context).lower() == "true"
        messages = []
        from epc_ros.tools.sim import fresh_run, launch_environment

        if not params_file:
            run_dir, params_file = fresh_run(
                LaunchConfiguration("scenario").perform(context) or None,
                LaunchConfiguration("out").perform(context) or None, realtime=realtime,
                namespace=namespace or "/")
            messages.append(LogInfo(msg=f"epc_ros sim: run directory {run_dir}"))
        else:
            run_dir = Path(params_file).resolve().parent  # epc-ros sim wrote it there
        plan = sim_plan(params_file, namespace=namespace,
                        environment=launch_environment(run_dir, realtime=realtime))
        return messages + plan_actions(plan, reason="the simulation is over")

    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="default",
                              description="a bundled scenario name or a scenario file"),
        DeclareLaunchArgument("out", default_value="",
                              description="run directory (default: runs/<scenario>-<time>)"),
        DeclareLaunchArgument("realtime", default_value="false",
                              description="run in real time instead of lockstep"),
        DeclareLaunchArgument("params_file", default_value="",
                              description="run on this params file instead (one that "
                              "`epc-ros sim` wrote; its bag directory must not exist yet)"),
        DeclareLaunchArgument("namespace", default_value="", description="of every node"),
        OpaqueFunction(function=nodes),
    ])
