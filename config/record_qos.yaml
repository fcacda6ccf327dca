# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
#
# QoS overrides for recording the topic contract with rosbag2 instead of
# recorder_node (docs/realtime.md, "Recording with ros2 bag record"):
#   ros2 bag record -s mcap --qos-profile-overrides-path config/record_qos.yaml ...
#
# Without it ros2 bag record subscribes KEEP_LAST 10 (rmw's default depth):
# 10 ms of a 1 kHz topic before a late recorder loses samples.  Depth 1000 is
# recorder_node's queue_depth and the contract publishers' history (1 s).
# Reliable, as every contract publisher offers; KEEP_LAST, so a recorder that
# falls behind never blocks a publisher.  Topics under another namespace than
# /eha: rename the keys.
/eha/piston: {history: keep_last, depth: 1000, reliability: reliable, durability: volatile}
/eha/load_pressure: {history: keep_last, depth: 1000, reliability: reliable, durability: volatile}
/eha/spool: {history: keep_last, depth: 1000, reliability: reliable, durability: volatile}
/eha/valve_command: {history: keep_last, depth: 1000, reliability: reliable, durability: volatile}
/eha/ftdotc_node/state: {history: keep_last, depth: 1000, reliability: reliable,
                         durability: volatile}
/eha/pressure_a: {history: keep_last, depth: 1000, reliability: reliable, durability: volatile}
/eha/pressure_b: {history: keep_last, depth: 1000, reliability: reliable, durability: volatile}
/eha/supply_pressure: {history: keep_last, depth: 1000, reliability: reliable,
                       durability: volatile}
/eha/sim/truth: {history: keep_last, depth: 1000, reliability: reliable, durability: volatile}
/diagnostics: {history: keep_last, depth: 100, reliability: reliable, durability: volatile}
