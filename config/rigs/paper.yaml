# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
#
# The paper's simulated EHA (Razmjooei, Palli, Nazari 2022, Table 1), completed
# with documented estimates where the paper is silent (docs/parameters.md says
# why each value was chosen).  Tags: [Table 1] = the paper's number;
# [estimate] = engineering estimate, not a sourced value.
name: paper
description: >
  Table 1 plant with a valve large enough to track y_d = sin t in metres
  (about 600 L/min), as the paper's tracking test implies; no stroke limit and
  no effective command saturation, like the paper's simulation.
plant:
  m: 440.0          # kg                    [Table 1]
  A_p: 0.01         # m^2                   [Table 1] (the table's symbol column says "b")
  V0: 0.004         # m^3                   [Table 1]
  beta_e: 1.0e9     # Pa, bulk modulus rho  [Table 1]
  k_e: 0.49         # -                     [Table 1]
  omega_v: 152.0    # rad/s                 [Table 1]
  zeta_v: 0.92      # -                     [Table 1]
  P_s: 1.0e7        # Pa                    [Table 1]
  b: 2000.0         # N s/m viscous         [estimate, plausible 500-5000]
  k_q: 1.0e-6       # m^3/(s V sqrt(Pa))    [estimate: ~600 L/min needed by y_d = sin t]
friction:           # smooth Coulomb + Stribeck (Simscape Translational Friction form)
  coulomb: 500.0    # N                     [estimate]
  breakaway: 650.0  # N                     [estimate]
  v_stribeck: 0.01  # m/s                   [estimate]
  v_smooth: 0.001   # m/s, tanh width of sign(v) [estimate]
valve:
  deadzone_pos: 0.3   # v_e units           [estimate: overlapped valve, ~5-20 % of stroke]
  deadzone_neg: 0.3   # v_e units           [estimate]
  bias: 0.05          # v_e0                [estimate]
  u_max: 1000.0       # V: no effective saturation, as in the paper's simulation
disturbance:        # smooth, bounded; the paper gives none [estimate]
  eta_y: {amplitude: 0.5, omega: 2.0}        # m/s^2
  eta_p_load: {amplitude: 1.0e5, omega: 3.0}  # Pa/s
  eta_spool: {amplitude: 50.0, omega: 5.0}    # 1/s^2 (v_e units)
noise:              # band-limited white noise (Simulink block): variance = power / sample_time
  sample_time: 0.001          # s            [estimate; the paper gives none]
  power:
    y: 1.0e-13                # m^2 s   -> sigma 1e-5 m   [estimate]
    p_load: 1.0e5             # Pa^2 s  -> sigma 1e4 Pa   [estimate]
    spool: 1.0e-9             # s       -> sigma 1e-3     [estimate]
stroke: null        # no end stops in the paper's simulation
integrator:
  rate_hz: 10000.0  # RK4 plant rate; the controller is held between its samples
