# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
# FT-DOTC tuned for the worst case over a box: eha tune --robust --scenario realistic_tracking (48 candidate sets, 718 simulations, 1027 s)
# cost = worst case of RMS e1 (t > 1 s) / 1 mm over the variants + 1000 x the diverged fraction, subject to max|u| <= 15 V and TV(u) <= 1500 V on every variant (penalty 100 per unit of relative excess); rules (36) hard
# box: 62 variants of config/robustness.yaml; tuned worst 0.037 mm, median 0.018 mm, 0 diverged (certificate: docs/tuning/realistic_robust.md)
# Every scaled gain is explicit and the model.* it was tuned for is here: run it
#   eha simulate --scenario realistic_tracking --params THIS_FILE
#   ros2 run eha_control ftdotc_node --ros-args --params-file config/ftdotc.yaml --params-file THIS_FILE
/**/ftdotc_node:
  ros__parameters:
    controller: ftdotc
    latency_samples: 3
    gains:
      tau: 0.05
      delta_t: 0.15000000000000002
      a1: 103.8
      a2: 20.53
      a3: 20.4
      a4: 40.94
      a5: 113.1
      theta2: 0.1
      theta3: 1000000.0
      theta5: 8.28
      phi2: 0.05
      phi3: 100000.0
      phi5: 1.0
      c23: 1.0
      c34: 1.0e-14
      c45: 46.9
      dz_width: 0.0094
      dz_filter_omega: 300.0
    observer:
      beta2: 18.1
      beta3: 10000.0
      beta5: 50.0
      lambda2: 71.35
      lambda3: 3000000.0
      lambda5: 100.0
      kappa2: 300.0
      kappa3: 300.0
      kappa5: 300.0
      filter_omega: 521.5
      omega_pos: 210.0
      omega_spool: 413.01687692431767
      kq_adapt_rate: 3.84
    limits:
      command_rate: 30.400000000000002
    model:
      m: 440.0
      A_p: 0.01
      V0: 0.004
      beta_e: 1000000000.0
      k_e: 0.49
      omega_v: 152.0
      zeta_v: 0.92
      P_s: 10000000.0
      b: 2000.0
      k_q: 1.0e-07
      deadzone_pos: 0.3
      deadzone_neg: 0.25
