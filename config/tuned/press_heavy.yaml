# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
# FT-DOTC tuned for the worst case over a box: eha tune --robust --scenario press_heavy_tracking (48 candidate sets, 767 simulations, 1248 s)
# cost = worst case of RMS e1 (t > 1 s) / 1 mm over the variants + 1000 x the diverged fraction, subject to max|u| <= 15 V and TV(u) <= 1500 V on every variant (penalty 100 per unit of relative excess); rules (36) hard
# box: 62 variants of config/robustness.yaml; tuned worst 0.209 mm, median 0.069 mm, 0 diverged (certificate: docs/tuning/press_heavy_robust.md)
# Every scaled gain is explicit and the model.* it was tuned for is here: run it
#   eha simulate --scenario press_heavy_tracking --params THIS_FILE
#   ros2 run eha_control ftdotc_node --ros-args --params-file config/ftdotc.yaml --params-file THIS_FILE
/**/ftdotc_node:
  ros__parameters:
    controller: ftdotc
    latency_samples: 3
    gains:
      tau: 0.15766405597172278
      delta_t: 0.47299216791516835
      a1: 10.03
      a2: 11.74
      a3: 16.28
      a4: 8.629
      a5: 72.51
      theta2: 0.0176
      theta3: 986842.1052631579
      theta5: 0.40317693905817165
      phi2: 0.01585649934344184
      phi3: 200000.0
      phi5: 0.09868421052631578
      c23: 20.12101943636821
      c34: 8.155297222071445e-17
      c45: 11.418477319944596
      dz_width: 0.00188
      dz_filter_omega: 148.02631578947367
    observer:
      beta2: 3.625858137786093
      beta3: 4184.555264167342
      beta5: 9.769824182282472
      lambda2: 30.0
      lambda3: 757691.1539672823
      lambda5: 10.888056071187947
      kappa2: 300.0
      kappa3: 300.0
      kappa5: 300.0
      filter_omega: 228.3
      omega_pos: 66.59729724245572
      omega_spool: 212.17455642959413
      kq_adapt_rate: 1.2177791495763333
    limits:
      command_rate: 15.0
    model:
      m: 8000.0
      A_p: 0.02
      V0: 0.007
      beta_e: 800000000.0
      k_e: 0.1
      omega_v: 75.0
      zeta_v: 0.8
      P_s: 16000000.0
      b: 20000.0
      k_q: 9.449e-07
      deadzone_pos: 0.06
      deadzone_neg: 0.05
