# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
description: >
  test_bench rig (test bench actuator, A_p = 15 cm^2): y_d = 0.03 sin(3.1416 t) m
  (peak 94.2478 mm/s, 12 % of the valve's no-load speed), noise on.
rig: test_bench
duration: 10.0
control_rate: 1000.0
seed: 1
noise: true
controller:
  reference: {type: sine, amplitude: 0.03, omega: 3.1416, start: immediate}
