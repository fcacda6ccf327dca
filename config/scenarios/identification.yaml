# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
description: >
  Identification experiment on the realistic rig (eha identify): a low-gain PID
  around a slow sine, a multi-sine command dither and constant openings in
  both directions up to 9 V (viscous friction needs the speed), inside the
  stroke window +-0.2 m (end stops at +-0.3 m) and |u| <= 9.5 V; noise on.
  Perturb the true rig with --set rig.model_error.k_q=1.2 etc.
rig: realistic
duration: 40.0
control_rate: 1000.0
seed: 1
noise: true
controller:
  controller: identification
  latency_samples: 0
  reference: {type: sine, amplitude: 0.08, omega: 0.5, start: immediate}
  identification:
    y_min: -0.2
    y_max: 0.2
    u_limit: 9.5
