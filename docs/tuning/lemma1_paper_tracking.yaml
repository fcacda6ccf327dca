# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
# Gains tuned by: eha tune --controller lemma1 --scenario paper_tracking (72 simulations, 56 s)
# cost = RMS e1 (t > 1 s) / 1 mm + 10 J, subject to max|u| <= 15 V and TV(u) <= 300 V (penalty 100 per unit of relative excess); rules (36) hard
# Load: ros2 run eha_control ftdotc_node --ros-args --params-file THIS_FILE
#       eha compare-controllers --gains THIS_FILE
# metric                  before -> after
#   cost                        4.426 -> 0.9393
#   J                         0.05092 -> 0.03918
#   rms_e1_after_1s             3.916 -> 0.5475     mm
#   max_abs_e1_after_1s         9.112 -> 1.463      mm
#   rms_e1                      4.147 -> 0.987      mm
#   rms_e2                    0.05075 -> 0.03917    m/s
#   t_conv_e1                    7.91 -> 0.062      s
#   t_conv_e2                   7.946 -> 0.096      s
#   u_max                       14.26 -> 13.17      V
#   u_tv                        197.2 -> 172.1      V
#   u_rms                       5.314 -> 5.305      V
#   gains.a1                       25 -> 56.51
#   gains.a2                       40 -> 39.94
#   gains.a3                      150 -> 314.8
#   gains.a4                      250 -> 400.2
#   gains.a5                      350 -> 271.2
#   bounds.omega_pos              800 -> 928.8
/**/ftdotc_node:
  ros__parameters:
    controller: lemma1
    gains:
      a1: 56.51
      a2: 39.94
      a3: 314.8
      a4: 400.2
      a5: 271.2
    bounds:
      omega_pos: 928.8
