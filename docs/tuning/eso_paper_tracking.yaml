# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
# Gains tuned by: eha tune --controller eso --scenario paper_tracking (72 simulations, 56 s)
# cost = RMS e1 (t > 1 s) / 1 mm + 10 J, subject to max|u| <= 15 V and TV(u) <= 300 V (penalty 100 per unit of relative excess); rules (36) hard
# Load: ros2 run eha_control ftdotc_node --ros-args --params-file THIS_FILE
#       eha compare-controllers --gains THIS_FILE
# metric                  before -> after
#   cost                       0.6636 -> 0.37
#   J                         0.04836 -> 0.0356
#   rms_e1_after_1s              0.18 -> 0.01404    mm
#   max_abs_e1_after_1s         1.566 -> 0.1883     mm
#   rms_e1                      1.752 -> 0.5822     mm
#   rms_e2                    0.04833 -> 0.03559    m/s
#   t_conv_e1                   0.126 -> 0.043      s
#   t_conv_e2                   0.165 -> 0.072      s
#   u_max                       8.863 -> 12.71      V
#   u_tv                        68.93 -> 88.99      V
#   u_rms                       5.303 -> 5.302      V
#   gains.a1                       25 -> 127.7
#   gains.a2                       40 -> 263.2
#   gains.a3                      150 -> 144.5
#   gains.a4                      250 -> 73.87
#   gains.a5                      350 -> 324.6
#   eso.omega_pos                 150 -> 420.9
#   eso.omega_pressure            500 -> 598.2
#   eso.omega_spool               600 -> 447.7
/**/ftdotc_node:
  ros__parameters:
    controller: eso
    gains:
      a1: 127.7
      a2: 263.2
      a3: 144.5
      a4: 73.87
      a5: 324.6
    eso:
      omega_pos: 420.9
      omega_pressure: 598.2
      omega_spool: 447.7
