#!/usr/bin/env bash
# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
#
# Set up ./.venv (first run only) and run the whole test suite: unit tests,
# closed-loop acceptance, real rclpy nodes over real topics, MCAP read-back,
# the colcon install-tree test, and the ament linters.  Extra arguments go to pytest.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/setup.sh"
cd "$root"
exec "${EHA_VENV:-$root/.venv}/bin/python" -m pytest -q -p no:cacheprovider test "$@"
