# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
#
# A realistic lab rig: Table 1 cylinder with a realistic proportional valve
# (about 90 L/min at full opening), a +-10 V command range, end stops, an
# asymmetric dead zone, and a reference scaled to what the valve can deliver.
# Tags as in paper.yaml.
name: realistic
description: >
  Table 1 cylinder, 60-100 L/min class proportional valve (k_q = 1e-7),
  +-10 V valve command, end stops at +-0.3 m, asymmetric dead zone.
plant:
  m: 440.0          # kg                    [Table 1]
  A_p: 0.01         # m^2                   [Table 1]
  V0: 0.004         # m^3                   [Table 1]
  beta_e: 1.0e9     # Pa                    [Table 1]
  k_e: 0.49         # -                     [Table 1]
  omega_v: 152.0    # rad/s                 [Table 1]
  zeta_v: 0.92      # -                     [Table 1]
  P_s: 1.0e7        # Pa                    [Table 1]
  b: 2000.0         # N s/m                 [estimate]
  k_q: 1.0e-7       # m^3/(s V sqrt(Pa))    [estimate: 40-100 L/min valve]
friction:
  coulomb: 500.0    # N                     [estimate]
  breakaway: 650.0  # N                     [estimate]
  v_stribeck: 0.01  # m/s                   [estimate]
  v_smooth: 0.001   # m/s                   [estimate]
valve:
  deadzone_pos: 0.3   # v_e units           [estimate]
  deadzone_neg: 0.25  # v_e units, asymmetric [estimate]
  bias: 0.05          # v_e0                [estimate]
  u_max: 10.0         # V, the valve amplifier's input range
disturbance:
  eta_y: {amplitude: 0.5, omega: 2.0}        # m/s^2   [estimate]
  eta_p_load: {amplitude: 1.0e5, omega: 3.0}  # Pa/s    [estimate]
  eta_spool: {amplitude: 50.0, omega: 5.0}    # 1/s^2   [estimate]
noise:
  sample_time: 0.001
  power:
    y: 1.0e-13                # sigma 1e-5 m
    p_load: 1.0e5             # sigma 1e4 Pa
    spool: 1.0e-9             # sigma 1e-3
stroke:
  y_min: -0.3       # m  (V0 / A_p = 0.4 m half-chamber; stops inside it)
  y_max: 0.3        # m
  stiffness: 1.0e8  # N/m, steel stop
  damping: 2.0e5    # N s/m
integrator:
  rate_hz: 10000.0
