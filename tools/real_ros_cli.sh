#!/usr/bin/env bash
# The real ROS 2 Jazzy command line (`ros2 launch`, node, topic, param, pkg, run, service,
# interface) from its jazzy sources, against the installed epc_ros in .venv. PyPI has the rclpy
# runtime but not launch, launch_ros or ros2cli (PyPI's `launch` is an unrelated package), so
# this builds them in a scratch environment outside the repository:
#
#   tools/real_ros_cli.sh                      build (or check) the environment, print its path
#   tools/real_ros_cli.sh ros2 launch epc_ros wheelchair.launch.py namespace:=chair1
#   tools/real_ros_cli.sh ros2 node list --no-daemon
#
# EPC_ROS_REAL_CLI (default /tmp/epc_ros_real_cli) holds the sources (git archives of the jazzy
# branches of ros2/ros2cli, ros2/launch, ros2/launch_ros, ros2/rosidl_runtime_py and
# ros2/rcl_interfaces), a Python 3.11 venv that sees .venv's site-packages through a .pth line
# (rclpy, the message wheels, epc_ros), each Python package installed into it with
# `pip install --no-deps`, their pure PyPI dependencies pinned below, and composition_interfaces
# (launch_ros imports it; no wheel) built with cmake + rosidl against .venv as
# tools/setup_env.sh builds epc_ros_msgs. Sources come from EPC_ROS_MIRROR (bare git dirs
# <mirror>/ros2+<repo>/repo) when present, else a shallow clone from GitHub. A stamp keyed on the
# commits and this script makes a second run only check. Nothing here is committed or needed by
# `make test` (the launch plans are tested in test/tools/test_sim_launch.py).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${EPC_ROS_VENV:-$ROOT/.venv}"
CLI="${EPC_ROS_REAL_CLI:-/tmp/epc_ros_real_cli}"
MIRROR="${EPC_ROS_MIRROR:-/work/.mirror}"
BRANCH=jazzy
PYTHON="$VENV/bin/python"
REPOS=(ros2cli launch launch_ros rosidl_runtime_py rcl_interfaces)
# Python packages, in dependency order: <repo>/<directory holding setup.py>.
PACKAGES=(
  rosidl_runtime_py/.
  launch/launch launch/launch_xml launch/launch_yaml
  launch_ros/launch_ros
  ros2cli/ros2cli ros2cli/ros2pkg ros2cli/ros2run ros2cli/ros2node ros2cli/ros2topic
  ros2cli/ros2param ros2cli/ros2service ros2cli/ros2interface
  launch_ros/ros2launch
)
# Their pure-Python PyPI dependencies that .venv lacks (exact pins), and lifecycle_msgs (a wheel).
# (PyYAML, packaging, setuptools come from .venv; wheel builds the sources' setup.py.)
PIP_DEPS=(osrf-pycommon==2.0.2 lark==1.3.1 argcomplete==3.7.2 psutil==7.2.2 wheel==0.45.1
          ros-jazzy-lifecycle-msgs==2.0.3)

die() { echo "real_ros_cli: $*" >&2; exit 1; }
[ -x "$PYTHON" ] || die "$VENV does not exist; run make setup first."

commit_of() {  # $1 = repo: the jazzy commit of the mirror or of a fresh bare clone
  local git_dir="$MIRROR/ros2+$1/repo"
  if [ ! -d "$git_dir" ]; then
    git_dir="$CLI/git/$1.git"
    [ -d "$git_dir" ] || git clone -q --bare --depth 1 --branch "$BRANCH" \
      "https://github.com/ros2/$1.git" "$git_dir" || die "cloning ros2/$1 ($BRANCH) failed."
  fi
  echo "$git_dir $(git --git-dir="$git_dir" rev-parse "refs/heads/$BRANCH")"
}

build() {
  local log="$CLI/build.log" key="" repo line git_dir commit site
  declare -A where
  for repo in "${REPOS[@]}"; do
    mkdir -p "$CLI/git"
    line="$(commit_of "$repo")"; git_dir="${line% *}"; commit="${line#* }"
    where[$repo]="$git_dir"; key+="$repo@$commit "
  done
  key+="$(sha256sum "${BASH_SOURCE[0]}" | cut -d' ' -f1) $VENV"
  if [ -f "$CLI/ready.stamp" ] && [ "$(cat "$CLI/ready.stamp")" = "$key" ]; then return 0; fi
  echo "real_ros_cli: building the ROS 2 $BRANCH command line in $CLI (log: $log)" >&2
  rm -rf "$CLI/src" "$CLI/build" "$CLI/ready.stamp"
  mkdir -p "$CLI/src"
  : > "$log"
  for repo in "${REPOS[@]}"; do
    mkdir -p "$CLI/src/$repo"
    git --git-dir="${where[$repo]}" archive "refs/heads/$BRANCH" | tar -x -C "$CLI/src/$repo"
  done
  # The venv and its PyPI pins (the slow part) are kept while the pins and .venv stay the same.
  local venv_key="${PIP_DEPS[*]} $VENV"
  if [ ! -f "$CLI/venv.stamp" ] || [ "$(cat "$CLI/venv.stamp")" != "$venv_key" ]; then
    rm -rf "$CLI/venv" "$CLI/venv.stamp"
    "$PYTHON" -m venv "$CLI/venv" >> "$log" 2>&1 || die "creating $CLI/venv failed (see $log)."
    site="$("$CLI/venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
    # .venv's site-packages after this venv's own, its .pth files processed (site.addsitedir).
    echo "import site; site.addsitedir('$("$PYTHON" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')')" \
      > "$site/epc_ros_dev_venv.pth"
    "$CLI/venv/bin/python" -m pip install -q --no-deps "${PIP_DEPS[@]}" >> "$log" 2>&1 \
      || die "pip install of ${PIP_DEPS[*]} failed (see $log)."
    echo "$venv_key" > "$CLI/venv.stamp"
  fi
  local package
  for package in "${PACKAGES[@]}"; do
    "$CLI/venv/bin/python" -m pip install -q --no-deps --no-build-isolation "$CLI/src/$package" \
      >> "$log" 2>&1 || die "pip install of $package failed (see $log)."
  done
  # composition_interfaces with rosidl against .venv's (already path-rewritten) cmake exports.
  { env AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV" PATH="$VENV/bin:$PATH" \
      cmake -S "$CLI/src/rcl_interfaces/composition_interfaces" -B "$CLI/build/composition_interfaces" \
        -DCMAKE_INSTALL_PREFIX="$CLI/venv" -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF \
        -DPython3_EXECUTABLE="$VENV/bin/python" \
    && cmake --build "$CLI/build/composition_interfaces" -j "$(nproc 2>/dev/null || echo 2)" \
    && cmake --install "$CLI/build/composition_interfaces"; } >> "$log" 2>&1 \
    || die "building composition_interfaces (cmake + rosidl) failed (see $log)."
  (cli_exports; "$CLI/venv/bin/python" -c \
    'import launch, launch_ros.actions, composition_interfaces.srv, ros2cli, rosidl_runtime_py') \
    >> "$log" 2>&1 || die "the built environment does not import (see $log)."
  echo "$key" > "$CLI/ready.stamp"
}

cli_exports() {  # what a sourced install of epc_ros plus the ROS 2 CLI would set
  export VIRTUAL_ENV="$CLI/venv"
  export AMENT_PREFIX_PATH="$CLI/venv:$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  # The wheels' vendored libraries: ros_wheels_bootstrapper.pth would add them for a Python whose
  # sys.prefix is .venv; this venv's prefix is not, so name them here.
  local libs
  libs="$(printf '%s:' "$("$PYTHON" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"/ros_*.libs)"
  export LD_LIBRARY_PATH="$CLI/venv/lib:$VENV/lib:${libs%:}${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  export PATH="$CLI/venv/bin:$VENV/bin:$VENV/lib/epc_ros:$PATH"
  export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
  export PYTHONUNBUFFERED=1
}

build
if [ "$#" -eq 0 ]; then
  echo "$CLI"
  exit 0
fi
cli_exports
exec "$@"
