# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
# FT-DOTC tuned for the worst case over a box: eha tune --robust --scenario test_bench_tracking (48 candidate sets, 767 simulations, 1221 s)
# cost = worst case of RMS e1 (t > 1 s) / 1 mm over the variants + 1000 x the diverged fraction, subject to max|u| <= 15 V and TV(u) <= 1500 V on every variant (penalty 100 per unit of relative excess); rules (36) hard
# box: 62 variants of config/robustness.yaml; tuned worst 0.261 mm, median 0.072 mm, 0 diverged (certificate: docs/tuning/test_bench_robust.md)
# Every scaled gain is explicit and the model.* it was tuned for is here: run it
#   eha simulate --scenario test_bench_tracking --params THIS_FILE
#   ros2 run eha_control ftdotc_node --ros-args --params-file config/ftdotc.yaml --params-file THIS_FILE
/**/ftdotc_node:
  ros__parameters:
    controller: ftdotc
    latency_samples: 1
    gains:
      tau: 0.03626617832410372
      delta_t: 0.10879853497231115
      a1: 57.91
      a2: 58.01
      a3: 63.11
      a4: 39.17
      a5: 420.5
      theta2: 0.1386
      theta3: 4000000.0
      theta5: 6.623999999999999
      phi2: 0.013786950351691269
      phi3: 200000.0
      phi5: 0.39999999999999997
      c23: 9.182736455463731
      c34: 8.136491172992816e-18
      c45: 187.6
      dz_width: 0.00188
      dz_filter_omega: 600.0
    observer:
      beta2: 14.905483545396583
      beta3: 18191.99005448977
      beta5: 69.31448431551463
      lambda2: 116.5
      lambda3: 6868130.998407834
      lambda5: 178.88543819998318
      kappa2: 300.0
      kappa3: 300.0
      kappa5: 300.0
      filter_omega: 430.8
      omega_pos: 289.5259573855167
      omega_spool: 1257.9722415994813
      kq_adapt_rate: 5.294188935049447
    limits:
      command_rate: 60.800000000000004
    model:
      m: 100.0
      A_p: 0.0015
      V0: 0.00025
      beta_e: 1200000000.0
      k_e: 0.1
      omega_v: 500.0
      zeta_v: 0.8
      P_s: 21000000.0
      b: 800.0
      k_q: 2.52e-07
      deadzone_pos: 0.01
      deadzone_neg: 0.01
