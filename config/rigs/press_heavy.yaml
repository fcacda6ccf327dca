# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
#
# A heavy press-type cylinder: a 200/140 mm class cylinder modelled as its
# mean area (0.02 m^2), 8 t of ram and tool, +-250 mm stroke, long hoses
# (low effective bulk modulus), on a slow NG10 proportional valve of the
# Bosch Rexroth 4WRPEH 10 class (overlapped spool, 150 L/min rated at 70 bar
# valve drop, about 12 Hz at -90 deg), 160 bar supply.  Tags as in paper.yaml.
name: press_heavy
description: >
  Heavy press cylinder (A_p = 0.02 m^2, 8000 kg), NG10-class proportional valve (150 L/min at 70 bar, omega_v = 75 rad/s, 6 % overlap), 160 bar, +-250 mm stroke.
plant:
  m: 8000          # kg                    [data-sheet class]
  A_p: 0.02       # m^2                   [data-sheet class]
  V0: 0.007        # m^3, V0 = A_p x 250 mm + 2 l of hoses
  beta_e: 8e+08    # Pa, oil with hoses    [estimate]
  k_e: 0.1         # v_e per V: full opening at 10 V
  omega_v: 75    # rad/s, the valve's -90 deg frequency [data-sheet class]
  zeta_v: 0.8       # -                     [data-sheet class]
  P_s: 1.6e+07       # Pa                    [data-sheet class]
  b: 20000         # N s/m viscous         [estimate]
  k_q: 9.449e-07     # m^3/(s sqrt(Pa)) per v_e: 150 L/min at 70 bar, full opening
friction:           # smooth Coulomb + Stribeck [estimate, seal class]
  coulomb: 3000
  breakaway: 4000
  v_stribeck: 0.01
  v_smooth: 0.001
valve:
  deadzone_pos: 0.06   # v_e units (spool lap)  [data-sheet class]
  deadzone_neg: 0.05
  bias: 0.01           # v_e0                  [estimate]
  u_max: 10.0           # V, the valve amplifier's input range
disturbance:        # smooth, bounded                 [estimate]
  eta_y: {amplitude: 0.05, omega: 2}        # m/s^2
  eta_p_load: {amplitude: 100000, omega: 3}  # Pa/s
  eta_spool: {amplitude: 5, omega: 5}    # 1/s^2 (v_e units)
noise:              # band-limited white noise: variance = power / sample_time
  sample_time: 0.001
  power:
    y: 1e-13              # m^2 s  -> sigma 1e-05 m
    p_load: 4e+05         # Pa^2 s -> sigma 20000 Pa
    spool: 4e-11          # s      -> sigma 0.0002
stroke:
  y_min: -0.25
  y_max: 0.25
  stiffness: 1.0e8
  damping: 2.0e5
integrator:
  rate_hz: 10000.0
