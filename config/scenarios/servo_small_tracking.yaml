# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
description: >
  servo_small rig (small servo cylinder, A_p = 5 cm^2): y_d = 0.02 sin(3.1416 t) m
  (peak 62.8319 mm/s, 6 % of the valve's no-load speed), noise on.
rig: servo_small
duration: 10.0
control_rate: 1000.0
seed: 1
noise: true
controller:
  reference: {type: sine, amplitude: 0.02, omega: 3.1416, start: immediate}
