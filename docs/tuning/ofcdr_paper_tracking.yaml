# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
# Gains tuned by: eha tune --controller ofcdr --scenario paper_tracking (72 simulations, 130 s)
# cost = RMS e1 (t > 1 s) / 1 mm + 10 J, subject to max|u| <= 15 V and TV(u) <= 300 V (penalty 100 per unit of relative excess); rules (36) hard
# Load: ros2 run eha_control ftdotc_node --ros-args --params-file THIS_FILE
#       eha compare-controllers --gains THIS_FILE
# metric                  before -> after
#   cost                        1.237 -> 0.4191
#   J                         0.04819 -> 0.03901
#   rms_e1_after_1s             0.755 -> 0.02898    mm
#   max_abs_e1_after_1s         1.938 -> 0.2243     mm
#   rms_e1                      1.809 -> 0.7964     mm
#   rms_e2                    0.04815 -> 0.039      m/s
#   t_conv_e1                   0.116 -> 0.058      s
#   t_conv_e2                   0.155 -> 0.09       s
#   u_max                       8.982 -> 10.69      V
#   u_tv                        154.8 -> 84.02      V
#   u_rms                       5.307 -> 5.301      V
#   gains.a1                       25 -> 190.9
#   gains.a2                       40 -> 123.4
#   gains.a3                      150 -> 100.9
#   gains.a4                      250 -> 444.1
#   gains.a5                      350 -> 52.5
#   ofcdr.L_pos                  1000 -> 154.6
#   ofcdr.L_pressure            1e+10 -> 1.878e+09
#   ofcdr.L_spool               1e+04 -> 1.501e+05
/**/ftdotc_node:
  ros__parameters:
    controller: ofcdr
    gains:
      a1: 190.9
      a2: 123.4
      a3: 100.9
      a4: 444.1
      a5: 52.5
    ofcdr:
      L_pos: 154.6
      L_pressure: 1878000000.0
      L_spool: 150100.0
