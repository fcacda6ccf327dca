#!/usr/bin/env bash
# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
#
# Set up ./.venv (first run only), then run the main job: the simulated rig,
# the FT-DOTC controller and the recorder as three ROS 2 processes, the closed
# loop recorded to an MCAP bag, and the run's metrics computed from the bag.
# Extra arguments go to `eha demo` (e.g. --scenario paper_noise --loop realtime).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/setup.sh"
cd "$root"
exec "${EHA_VENV:-$root/.venv}/bin/eha" demo "$@"
