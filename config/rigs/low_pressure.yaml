# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
#
# A light positioning axis at low pressure: a 40/28 mm double-rod industrial
# cylinder class (+-150 mm stroke, 50 kg carriage) on an NG6 proportional
# valve with integrated electronics of the Parker D1FB / Bosch 4WREE 6 class
# (zero-lapped, 24 L/min rated at 70 bar valve drop, about 40 Hz at -90 deg),
# 70 bar supply.  Tags as in paper.yaml.
name: low_pressure
description: >
  Low-pressure axis (A_p = 6.5 cm^2, 50 kg), NG6-class proportional valve (24 L/min at 70 bar, omega_v = 250 rad/s), 70 bar, +-150 mm stroke.
plant:
  m: 50          # kg                    [data-sheet class]
  A_p: 0.00065       # m^2                   [data-sheet class]
  V0: 0.00015        # m^3, V0 = A_p x 150 mm + 50 cm^3 of manifold
  beta_e: 1e+09    # Pa, oil with hoses    [estimate]
  k_e: 0.1         # v_e per V: full opening at 10 V
  omega_v: 250    # rad/s, the valve's -90 deg frequency [data-sheet class]
  zeta_v: 0.7       # -                     [data-sheet class]
  P_s: 7e+06       # Pa                    [data-sheet class]
  b: 400         # N s/m viscous         [estimate]
  k_q: 1.512e-07     # m^3/(s sqrt(Pa)) per v_e: 24 L/min at 70 bar, full opening
friction:           # smooth Coulomb + Stribeck [estimate, seal class]
  coulomb: 100
  breakaway: 140
  v_stribeck: 0.01
  v_smooth: 0.001
valve:
  deadzone_pos: 0.02   # v_e units (spool lap)  [data-sheet class]
  deadzone_neg: 0.02
  bias: 0.005           # v_e0                  [estimate]
  u_max: 10.0           # V, the valve amplifier's input range
disturbance:        # smooth, bounded                 [estimate]
  eta_y: {amplitude: 0.5, omega: 2}        # m/s^2
  eta_p_load: {amplitude: 50000, omega: 3}  # Pa/s
  eta_spool: {amplitude: 10, omega: 5}    # 1/s^2 (v_e units)
noise:              # band-limited white noise: variance = power / sample_time
  sample_time: 0.001
  power:
    y: 2.5e-14              # m^2 s  -> sigma 5e-06 m
    p_load: 4.9e+04         # Pa^2 s -> sigma 7000 Pa
    spool: 4e-11          # s      -> sigma 0.0002
stroke:
  y_min: -0.15
  y_max: 0.15
  stiffness: 1.0e8
  damping: 2.0e5
integrator:
  rate_hz: 10000.0
