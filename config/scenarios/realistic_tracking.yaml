# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (see LICENSE for the full text).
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
  # The rig's default gain set (docs/robustness.md). The valve gain is 10x
  # smaller than the paper rig's, so every 1/(c_g h) in the chain is 10x larger
  # and sensor noise reaches the valve 10x amplified: a slower position loop
  # (a2), a slower FTDO filter and slower spool stages keep TV(u) below
  # 1000 V per 10 s; searched for the worst case over a critical subset of the
  # robustness box (docs/derivation.md 10.4).
  latency_samples: 3
  gains: {a2: 41.8, a3: 38.0, a4: 13.7, a5: 118.0, c45: 66.0, dz_width: 0.00692,
          theta5: 11.4}
  observer: {filter_omega: 296.0, omega_pos: 300.0, omega_spool: 404.0,
             kq_adapt_rate: 5.63, beta2: 26.1}
