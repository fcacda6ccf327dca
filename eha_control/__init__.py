# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
eha_control: FTDO + FT-DOTC control of an electro-hydraulic actuator.

    valve driver ──y, P_L, v_e──► nodes/ftdotc_node ──u──► valve driver
    (eha_sim rig,                  │  control/supervisor: step or hold,
     a real valve)                 │    faults, limits, latch
                                   │  control/controllers: Controller.step
                                   │    observer (FTDO) ─► Δ̂ ─► law (22)-(24)
                                   └─► recorder_node ──► bag/ ──► analysis/
    eha_sim/simulate.py runs the same supervisor and Controller offline;
    studies/ run it many times (comparison, tuning, robustness, bench).

control/, analysis/, bag/, studies/ and eha_sim/ import no ROS; nodes/ are
the rclpy adapters; commands/ are the ``eha`` sub-commands.
"""

__version__ = '0.1.0'
