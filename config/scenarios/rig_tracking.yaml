# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
description: >
  Any rig (--set rig=NAME|FILE): the base of eha robustness on a rig the box
  does not list, which sets the reference from the rig's stroke and valve;
  noise on, 10 s, 1 kHz, the reference at once.
rig: realistic
duration: 10.0
control_rate: 1000.0
seed: 1
noise: true
controller:
  reference: {type: sine, amplitude: 0.05, omega: 1.0, start: immediate}
