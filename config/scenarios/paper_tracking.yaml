# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
description: >
  The paper's tracking test (Fig. 4, Table 2): y_d = sin t m, 10 s, zero initial
  state, Table 1 rig with documented estimates, no measurement noise.
rig: paper
duration: 10.0
control_rate: 1000.0
seed: 1
noise: false
controller:
  # the paper's start: the reference at once, 1 m/s with the piston at rest
  reference: {type: sine, amplitude: 1.0, omega: 1.0, start: immediate}
