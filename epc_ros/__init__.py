"""epc_ros: the elastic path controller for ROS 2 Jazzy (functional core, imperative shell)."""

__version__ = "0.1.0"
