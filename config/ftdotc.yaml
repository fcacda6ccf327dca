# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (see LICENSE for the full text).
#
# Parameters of ftdotc_node:
#   ros2 run eha_control ftdotc_node --ros-args --params-file config/ftdotc.yaml
# The offline simulator reads the same file.  Generated from
# eha_control/control/params.py by tools/write_ftdotc_yaml.py; docs/derivation.md
# explains every gain and docs/parameters.md the model values.
ftdotc_node:
  ros__parameters:
    controller: ftdotc
    mode: output_feedback
    robust_form: compensation
    rate_hz: 1000.0
    u_max: 10.0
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
      antiwindup: 0.0
      dz_width: 0.0094
      dz_filter_omega: 300.0
      kv_cancel: 0.0
    bounds:
      k2: 2.0
      k3: 2000000.0
      k5: 1500.0
      phi2: 0.05
      phi3: 100000.0
      phi5: 20.0
      omega_pos: 800.0
    observer:
      p: 5
      q: 3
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
    ofcdr:
      L_pos: 1000.0
      L_pressure: 10000000000.0
      L_spool: 10000.0
    eso:
      omega_pos: 150.0
      omega_pressure: 500.0
      omega_spool: 600.0
    pid:
      kp: 25.0
      ki: 100.0
      kd: 0.0
      tf: 0.005
      kff: 1.0
      kaw: 1.0
    reference:
      type: sine
      amplitude: 1.0
      omega: 1.0
      phase: 0.0
      offset: 0.0
      amplitudes:
      - 0.5
      - 0.25
      omegas:
      - 1.0
      - 3.0
      phases:
      - 0.0
      - 0.0
      levels:
      - 0.0
      - 0.05
      - -0.05
      - 0.0
      period: 2.0
      transition: 0.5
    latency_samples: 3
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
      k_q: 1.0e-06
      deadzone_pos: 0.3
      deadzone_neg: 0.3
