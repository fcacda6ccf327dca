# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
#
# A small, fast servo cylinder: a 32/22 mm double-rod servo cylinder class
# (low-friction seals, magnetostrictive position sensor, +-50 mm stroke) on a
# two-stage nozzle-flapper servo valve of the Moog G761 class (19 L/min rated
# at 70 bar valve drop, about 150 Hz at -90 deg), 210 bar supply.
# Data-sheet-class values; the valve's spool is normalised (v_e = 1 at full
# opening, k_e = 0.1 per V over +-10 V).  Tags as in paper.yaml.
name: servo_small
description: >
  Small servo cylinder (A_p = 5 cm^2, 20 kg), G761-class servo valve (19 L/min at 70 bar, omega_v = 950 rad/s), 210 bar, +-50 mm stroke.
plant:
  m: 20          # kg                    [data-sheet class]
  A_p: 0.0005       # m^2                   [data-sheet class]
  V0: 4.5e-05        # m^3, V0 = A_p x 50 mm + 20 cm^3 of manifold
  beta_e: 1.2e+09    # Pa, oil with hoses    [estimate]
  k_e: 0.1         # v_e per V: full opening at 10 V
  omega_v: 950    # rad/s, the valve's -90 deg frequency [data-sheet class]
  zeta_v: 0.7       # -                     [data-sheet class]
  P_s: 2.1e+07       # Pa                    [data-sheet class]
  b: 300         # N s/m viscous         [estimate]
  k_q: 1.197e-07     # m^3/(s sqrt(Pa)) per v_e: 19 L/min at 70 bar, full opening
friction:           # smooth Coulomb + Stribeck [estimate, seal class]
  coulomb: 60
  breakaway: 80
  v_stribeck: 0.005
  v_smooth: 0.001
valve:
  deadzone_pos: 0.005   # v_e units (spool lap)  [data-sheet class]
  deadzone_neg: 0.005
  bias: 0.005           # v_e0                  [estimate]
  u_max: 10.0           # V, the valve amplifier's input range
disturbance:        # smooth, bounded                 [estimate]
  eta_y: {amplitude: 0.5, omega: 2}        # m/s^2
  eta_p_load: {amplitude: 200000, omega: 3}  # Pa/s
  eta_spool: {amplitude: 10, omega: 5}    # 1/s^2 (v_e units)
noise:              # band-limited white noise: variance = power / sample_time
  sample_time: 0.001
  power:
    y: 1e-15              # m^2 s  -> sigma 1e-06 m
    p_load: 4e+05         # Pa^2 s -> sigma 20000 Pa
    spool: 4e-11          # s      -> sigma 0.0002
stroke:
  y_min: -0.05
  y_max: 0.05
  stiffness: 1.0e8
  damping: 2.0e5
integrator:
  rate_hz: 10000.0
