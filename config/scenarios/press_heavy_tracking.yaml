# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
description: >
  press_heavy rig (heavy press cylinder, A_p = 0.02 m^2): y_d = 0.1 sin(0.5 t) m
  (peak 50 mm/s, 26 % of the valve's no-load speed), noise on.
rig: press_heavy
duration: 10.0
control_rate: 1000.0
seed: 1
noise: true
controller:
  reference: {type: sine, amplitude: 0.1, omega: 0.5, start: immediate}
