# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
# Gains tuned by: eha tune --controller pid --scenario paper_tracking (73 simulations, 31 s)
# cost = RMS e1 (t > 1 s) / 1 mm + 10 J, subject to max|u| <= 15 V and TV(u) <= 300 V (penalty 100 per unit of relative excess); rules (36) hard
# Load: ros2 run eha_control ftdotc_node --ros-args --params-file THIS_FILE
#       eha compare-controllers --gains THIS_FILE
# metric                  before -> after
#   cost                         1.97 -> 0.8965
#   J                         0.03872 -> 0.04986
#   rms_e1_after_1s             1.583 -> 0.3979     mm
#   max_abs_e1_after_1s          6.52 -> 3.221      mm
#   rms_e1                      1.721 -> 0.8091     mm
#   rms_e2                    0.03868 -> 0.04985    m/s
#   t_conv_e1                   8.076 -> 0.087      s
#   t_conv_e2                   7.962 -> 7.997      s
#   u_max                       8.735 -> 11.42      V
#   u_tv                        47.99 -> 58.89      V
#   u_rms                       5.304 -> 5.315      V
#   pid.kp                         25 -> 40.98
#   pid.ki                        100 -> 1213
#   pid.kd                          0 -> 0.005983
/**/ftdotc_node:
  ros__parameters:
    controller: pid
    pid:
      kp: 40.98
      ki: 1213.0
      kd: 0.005983
