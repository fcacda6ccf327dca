# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
# Gains tuned by: eha tune --controller ftdotc --scenario paper_tracking (63 simulations, 90 s)
# cost = RMS e1 (t > 1 s) / 1 mm + 10 J, subject to max|u| <= 15 V and TV(u) <= 300 V (penalty 100 per unit of relative excess); rules (36) hard
# Load: ros2 run eha_control ftdotc_node --ros-args --params-file THIS_FILE
#       eha compare-controllers --gains THIS_FILE
# metric                  before -> after
#   cost                       0.5735 -> 0.3764
#   J                         0.04797 -> 0.03489
#   rms_e1_after_1s           0.09387 -> 0.02752    mm
#   max_abs_e1_after_1s        0.7478 -> 0.2753     mm
#   rms_e1                      1.793 -> 0.6252     mm
#   rms_e2                    0.04793 -> 0.03488    m/s
#   t_conv_e1                    0.13 -> 0.046      s
#   t_conv_e2                   0.169 -> 0.111      s
#   u_max                       8.761 -> 12.91      V
#   u_tv                        70.28 -> 100.9      V
#   u_rms                       5.302 -> 5.302      V
#   gains.a1                       25 -> 72.46
#   gains.a2                       40 -> 297.5
#   gains.a3                      150 -> 258
#   gains.a4                      250 -> 79.72
#   gains.a5                      350 -> 251.9
#   observer.lambda2              300 -> 212.6
#   observer.filter_omega         500 -> 1551
/**/ftdotc_node:
  ros__parameters:
    controller: ftdotc
    gains:
      a1: 72.46
      a2: 297.5
      a3: 258.0
      a4: 79.72
      a5: 251.9
    observer:
      lambda2: 212.6
      filter_omega: 1551.0
