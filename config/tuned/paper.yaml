# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
#
# The paper rig's hand-searched FT-DOTC set: the package's defaults until the
# defaults were scaled from the model (docs/derivation.md 10.4, 11).  Every
# gain explicit, so it runs exactly as before on any rig:
#   eha simulate --scenario paper_tracking --params config/tuned/paper.yaml
#   ros2 run eha_control ftdotc_node --ros-args --params-file config/ftdotc.yaml \
#     --params-file config/tuned/paper.yaml
/**/ftdotc_node:
  ros__parameters:
    latency_samples: 3
    gains:
      tau: 0.05
      delta_t: 0.15
      a1: 21.0
      a2: 400.0
      a3: 29.7
      a4: 23.0
      a5: 425.0
      theta2: 0.1
      theta3: 1000000.0
      theta5: 8.28
      phi2: 0.05
      phi3: 100000.0
      phi5: 1.0
      c23: 1.0
      c34: 1.0e-16
      c45: 46.9
      dz_width: 0.0094
      dz_filter_omega: 300.0
    observer:
      beta2: 18.1
      beta3: 10000.0
      beta5: 50.0
      lambda2: 300.0
      lambda3: 3000000.0
      lambda5: 100.0
      kappa2: 300.0
      kappa3: 300.0
      kappa5: 300.0
      filter_omega: 579.0
      omega_pos: 210.0
      omega_spool: 883.0
      kq_adapt_rate: 3.84
    limits:
      command_rate: 1000.0   # u_max/s: unlimited, as the set was searched (the scaled default is 0.2 omega_v)
