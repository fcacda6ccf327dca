# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
description: >
  Realistic rig: 90 L/min valve, +-10 V command, end stops, asymmetric dead
  zone, measurement noise; reference scaled to 0.05 sin t m.
rig: realistic
duration: 10.0
control_rate: 1000.0
seed: 1
noise: true
controller:
  # the results table's start: the reference at once (a lab run blends in)
  reference: {type: sine, amplitude: 0.05, omega: 1.0, start: immediate}
  # its robust-tuned set (eha tune --robust): config/tuned/realistic.yaml (--params); without
  # it the controller runs the defaults scaled from the model (derivation 11)
