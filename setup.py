"""Install epc_ros the ament_python way: the index marker, share/, and one executable per node."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE_NAME = "epc_ros"
HERE = Path(__file__).resolve().parent

# One `ros2 run epc_ros <name>` executable per node, added with the node (never a placeholder):
# name = module:function, name == module == node name. Tests and docs read this list from here.
NODE_EXECUTABLES = [
    "plant = epc_ros.nodes.plant:main",
    "operator = epc_ros.nodes.operator:main",
    "controller = epc_ros.nodes.controller:main",
    "recorder = epc_ros.nodes.recorder:main",
    "input = epc_ros.nodes.input:main",
    "odometry = epc_ros.nodes.odometry:main",
    "driver = epc_ros.nodes.driver:main",
    "replay = epc_ros.nodes.replay:main",
    "fault_injector = epc_ros.nodes.fault_injector:main",
    "studio = epc_ros.nodes.studio:main",
]

# The project's own command-line tools (see epc_ros/tools/cli.py for the subcommands).
CONSOLE_COMMANDS = [
    "epc-ros = epc_ros.tools.cli:main",
]


def tree_data_files(directory):
    """(share/epc_ros/<dir>, [files]) pairs for every file under a source directory, if present."""
    root = HERE / directory
    if not root.is_dir():
        return []
    entries = {}
    for path in sorted(root.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            relative = path.relative_to(HERE)
            entries.setdefault(str(Path("share", PACKAGE_NAME, relative.parent)), []).append(
                str(relative))
    return sorted(entries.items())


setup(
    name=PACKAGE_NAME,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE_NAME]),
        ("share/" + PACKAGE_NAME, ["package.xml"]),
        *tree_data_files("config"),
        *tree_data_files("msg_defs"),
        *tree_data_files("launch"),
        *tree_data_files("studio_web"),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="epc_ros maintainers",
    maintainer_email="epc_ros@example.com",
    description="Elastic path controller for ROS 2 Jazzy: wheelchair and Scooter vehicles.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": CONSOLE_COMMANDS + NODE_EXECUTABLES,
    },
)
