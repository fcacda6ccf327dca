# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
#
# A servo-hydraulic test bench actuator: a 63/45 mm double-rod test cylinder
# class (+-100 mm stroke, 100 kg moving mass with fixture) on a direct-drive
# servo-proportional valve of the Moog D633 class (40 L/min rated at 70 bar
# valve drop, about 80 Hz at -90 deg), 210 bar supply.  Tags as in paper.yaml.
name: test_bench
description: >
  Test bench actuator (A_p = 15 cm^2, 100 kg), D633-class direct-drive valve (40 L/min at 70 bar, omega_v = 500 rad/s), 210 bar, +-100 mm stroke.
plant:
  m: 100          # kg                    [data-sheet class]
  A_p: 0.0015       # m^2                   [data-sheet class]
  V0: 0.00025        # m^3, V0 = A_p x 100 mm + 100 cm^3 of manifold and hoses
  beta_e: 1.2e+09    # Pa, oil with hoses    [estimate]
  k_e: 0.1         # v_e per V: full opening at 10 V
  omega_v: 500    # rad/s, the valve's -90 deg frequency [data-sheet class]
  zeta_v: 0.8       # -                     [data-sheet class]
  P_s: 2.1e+07       # Pa                    [data-sheet class]
  b: 800         # N s/m viscous         [estimate]
  k_q: 2.52e-07     # m^3/(s sqrt(Pa)) per v_e: 40 L/min at 70 bar, full opening
friction:           # smooth Coulomb + Stribeck [estimate, seal class]
  coulomb: 150
  breakaway: 200
  v_stribeck: 0.005
  v_smooth: 0.001
valve:
  deadzone_pos: 0.01   # v_e units (spool lap)  [data-sheet class]
  deadzone_neg: 0.01
  bias: 0.005           # v_e0                  [estimate]
  u_max: 10.0           # V, the valve amplifier's input range
disturbance:        # smooth, bounded                 [estimate]
  eta_y: {amplitude: 0.5, omega: 2}        # m/s^2
  eta_p_load: {amplitude: 200000, omega: 3}  # Pa/s
  eta_spool: {amplitude: 10, omega: 5}    # 1/s^2 (v_e units)
noise:              # band-limited white noise: variance = power / sample_time
  sample_time: 0.001
  power:
    y: 4e-15              # m^2 s  -> sigma 2e-06 m
    p_load: 4e+05         # Pa^2 s -> sigma 20000 Pa
    spool: 4e-11          # s      -> sigma 0.0002
stroke:
  y_min: -0.1
  y_max: 0.1
  stiffness: 1.0e8
  damping: 2.0e5
integrator:
  rate_hz: 10000.0
