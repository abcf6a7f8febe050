# rosdep keys epc_ros needs that ros/rosdistro's python.yaml does not define (pip-only).
# Add as a source:  echo "yaml file://$PWD/rosdep/epc_ros.yaml" |
#   sudo tee /etc/ros/rosdep/sources.list.d/50-epc-ros.list && rosdep update
python3-rosbags-pip:
  debian:
    pip:
      packages: [rosbags]
  ubuntu:
    pip:
      packages: [rosbags]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap, mcap-ros2-support]
  ubuntu:
    pip:
      packages: [mcap, mcap-ros2-support]
# zstd (file- and message-compressed bags): Debian and Ubuntu ship it as python3-zstandard.
python3-zstandard:
  debian: [python3-zstandard]
  ubuntu: [python3-zstandard]
# The studio's browser tests (selenium; the browser itself, Debian's chromium and
# chromium-driver, is installed by make setup, which needs it before rosdep could run).
python3-selenium:
  debian: [python3-selenium]
  ubuntu: [python3-selenium]
