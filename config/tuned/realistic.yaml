# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
#
# The realistic rig's hand-searched FT-DOTC set (formerly the controller
# section of realistic_tracking; docs/robustness.md): searched for the worst
# case over a critical subset of the robustness box (docs/derivation.md 10.4).
#   eha simulate --scenario realistic_tracking --params config/tuned/realistic.yaml
/**/ftdotc_node:
  ros__parameters:
    latency_samples: 3
    gains:
      tau: 0.05
      delta_t: 0.15
      a1: 21.0
      a2: 41.8
      a3: 38.0
      a4: 13.7
      a5: 118.0
      theta2: 0.1
      theta3: 1000000.0
      theta5: 11.4
      phi2: 0.05
      phi3: 100000.0
      phi5: 1.0
      c23: 1.0
      c34: 1.0e-16
      c45: 66.0
      dz_width: 0.00692
      dz_filter_omega: 300.0
    observer:
      beta2: 26.1
      beta3: 10000.0
      beta5: 50.0
      lambda2: 300.0
      lambda3: 3000000.0
      lambda5: 100.0
      kappa2: 300.0
      kappa3: 300.0
      kappa5: 300.0
      filter_omega: 296.0
      omega_pos: 300.0
      omega_spool: 404.0
      kq_adapt_rate: 5.63
    limits:
      command_rate: 1000.0   # u_max/s: unlimited, as the set was searched (the scaled default is 0.2 omega_v)
