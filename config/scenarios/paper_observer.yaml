# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
description: >
  The paper's observer test (Fig. 3): open-loop valve input u = 2 sin(pi t);
  the FTDO only estimates Delta_2, Delta_3, Delta_5 (dead zone, friction, bias).
rig: paper
duration: 5.0
control_rate: 1000.0
seed: 1
noise: false
open_loop: {type: sine, amplitude: 2.0, omega: 3.141592653589793}
controller:
  reference: {type: zero, start: immediate}
  # the open-loop input reaches the simulated valve at once: tell the observer
  # (the default assumes a realtime loop's latency, docs/derivation.md 10.1)
  latency_samples: 0
  # the paper's FTDO alone: Delta_3 is the whole dead-zone effect, not a flow-gain error
  observer: {kq_adapt_rate: 0.0}
  # As in the paper, the observer's nominal model (2) has a linear valve, so
  # Delta_3 is the whole dead-zone effect the FTDO has to estimate.
  model: {deadzone_pos: 0.0, deadzone_neg: 0.0}
