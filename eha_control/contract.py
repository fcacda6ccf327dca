# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The topic contract between a valve driver (simulated or real) and the controller.

This module is ROS-free on purpose: topic names, message types and the meaning of
each field are constants that the nodes, the recorder, the bag reader and
``eha check-driver`` share.  The README's "Topic contract" section documents the
same table for people writing a driver.

Every name is relative: a node resolves it in its own namespace (``/eha``
unless ``-r __ns:=/rig3``, launch ``namespace=`` or ``PushRosNamespace`` moves
it), and each one remaps on its own (``-r piston:=/rig3/y``).
"""

DEFAULT_NAMESPACE = '/eha'   # the namespace every node of the package starts in

# Measurements, published by the driver.  Every message carries header.stamp =
# the sample time of the value.
PISTON = 'piston'                  # sensor_msgs/JointState, name ['piston'], position [y] m
LOAD_PRESSURE = 'load_pressure'    # sensor_msgs/FluidPressure, fluid_pressure = P_A - P_B, Pa
SPOOL = 'spool'                    # sensor_msgs/JointState, name ['spool'], position [v_e]

# Optional chamber pressures (a lab rig's extra transducers): absolute, Pa.  When
# they are recorded they are analysed and plotted; a driver that publishes only
# P_A and P_B (no load_pressure) gets P_L = P_A - AREA_RATIO * P_B computed.
PRESSURE_A = 'pressure_a'          # sensor_msgs/FluidPressure, P_A (cap side) Pa absolute
PRESSURE_B = 'pressure_b'          # sensor_msgs/FluidPressure, P_B (rod side) Pa absolute
SUPPLY_PRESSURE = 'supply_pressure'  # sensor_msgs/FluidPressure, P_s Pa absolute
# (relative topic, trajectory column)
OPTIONAL_PRESSURES = ((PRESSURE_A, 'p_a'), (PRESSURE_B, 'p_b'), (SUPPLY_PRESSURE, 'p_s'))
# A_B / A_A of a single-rod cylinder (1: the symmetric cylinder of the paper's
# model, P_L = P_A - P_B); P_L = P_A - AREA_RATIO * P_B is the force per A_A.
AREA_RATIO = 1.0

# Command, published by the controller.  header.stamp = the stamp of the
# measurement set it was computed from (so latency is measurable end to end).
VALVE_COMMAND = 'valve_command'    # sensor_msgs/JointState, name ['valve'], effort [u] V

# Controller internals: a named, stamped vector (JointState.name / .position),
# published private (``~/state``), so in the namespace under the node's name.
CONTROLLER_NODE = 'ftdotc_node'
CONTROLLER_STATE = CONTROLLER_NODE + '/state'
CONTROLLER_STATE_FIELDS = (
    'y_ref', 'v_ref', 'e1', 'e2', 'mu', 'd2_hat', 'd3_hat', 'd5_hat',
    'v_hat', 'spool_rate_hat', 'u_unsat', 'period', 'compute_time', 'latency',
    'p_a', 'p_b',       # the chamber pressures, where io.chambers.combine measures them
)

# Ground truth that only the simulated rig has (a real driver does not publish it).
SIM_TRUTH = 'sim/truth'
SIM_TRUTH_FIELDS = ('velocity', 'spool_rate', 'd2', 'd3', 'd5')

DIAGNOSTICS = '/diagnostics'       # diagnostic_msgs/DiagnosticArray (absolute name)
# The controller's status there: name 'eha_control: <node's full name>', this
# hardware_id, and these values (strings of numbers but 'fault', the Fault
# name, and 'controller')
DIAGNOSTICS_HARDWARE_ID = 'eha'
DIAGNOSTIC_KEYS = ('steps', 'missed_periods', 'faults', 'restarts', 'fault', 'controller')
CLOCK = '/clock'                   # rosgraph_msgs/Clock, lockstep loop only

# message types, one name each (CLOCK is the topic, CLOCK_TYPE its type; bag/cdr.py uses these)
JOINT_STATE = 'sensor_msgs/msg/JointState'
FLUID_PRESSURE = 'sensor_msgs/msg/FluidPressure'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'

# (relative topic, message type, joint name or None)
MEASUREMENT_TOPICS = (
    (PISTON, JOINT_STATE, 'piston'),
    (LOAD_PRESSURE, FLUID_PRESSURE, None),
    (SPOOL, JOINT_STATE, 'spool'),
)
COMMAND_JOINT = ('valve', 'effort')   # the command's joint and the JointState array of u

# Plausible ranges a driver's values must stay inside (check-driver, watchdog).
PLAUSIBLE = {
    PISTON: (-2.0, 2.0),            # m
    LOAD_PRESSURE: (-1.0e8, 1.0e8),  # Pa
    SPOOL: (-20.0, 20.0),           # v_e units
}


def topic(namespace: str, name: str) -> str:
    """Join a namespace and a relative contract name (absolute names pass through)."""
    if name.startswith('/'):
        return name
    return namespace.rstrip('/') + '/' + name
