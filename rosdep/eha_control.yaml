# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
#
# rosdep keys of eha_control's dependencies that Ubuntu 24.04 has no apt package
# for (pip) or that we name to be sure of (apt).  Add this file as a rosdep
# source once (README "On a lab machine"):
#   echo "yaml file://$PWD/src/eha_control/rosdep/eha_control.yaml" |
#     sudo tee /etc/ros/rosdep/sources.list.d/50-eha_control.list && rosdep update
# pip keys on Ubuntu 24.04 need PIP_BREAK_SYSTEM_PACKAGES=1 (PEP 668).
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
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-mcap-ros2-support-pip:
  debian:
    pip:
      packages: [mcap-ros2-support]
  ubuntu:
    pip:
      packages: [mcap-ros2-support]
python3-lz4:
  debian: [python3-lz4]
  ubuntu: [python3-lz4]
python3-zstandard:
  debian: [python3-zstandard]
  ubuntu: [python3-zstandard]
python3-dask:
  debian: [python3-dask]
  ubuntu: [python3-dask]
python3-distributed:
  debian: [python3-distributed]
  ubuntu: [python3-distributed]
