# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (see setup.py for the full text).
description: >
  Realistic rig: 90 L/min valve, +-10 V command, end stops, asymmetric dead
  zone, measurement noise; reference scaled to 0.05 sin t m.
rig: realistic
duration: 10.0
control_rate: 1000.0
seed: 1
noise: true
controller:
  reference: {type: sine, amplitude: 0.05, omega: 1.0}
  # The valve gain is 10x smaller than the paper rig's, so every 1/(c_g h) in
  # the chain is 10x larger: slower inner stages keep sensor noise off the valve
  # (measured: u total variation 10500 V -> 6200 V over 10 s, J 0.0138 -> 0.0070).
  gains: {a3: 50.0, a4: 150.0, a5: 200.0}
