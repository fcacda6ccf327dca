# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
description: >
  paper_tracking with band-limited white measurement noise on y, P_L and v_e
  (Fig. 7; the paper gives neither power nor sample time: config/rigs/paper.yaml).
rig: paper
duration: 10.0
control_rate: 1000.0
seed: 1
noise: true
controller:
  # the paper's start: the reference at once, 1 m/s with the piston at rest
  reference: {type: sine, amplitude: 1.0, omega: 1.0, start: immediate}
