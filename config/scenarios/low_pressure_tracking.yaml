# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
description: >
  low_pressure rig (low-pressure axis, A_p = 6.5 cm^2): y_d = 0.05 sin(1.5 t) m
  (peak 75 mm/s, 12 % of the valve's no-load speed), noise on.
rig: low_pressure
duration: 10.0
control_rate: 1000.0
seed: 1
noise: true
controller:
  reference: {type: sine, amplitude: 0.05, omega: 1.5, start: immediate}
