# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Write a :class:`Trajectory` as a bag of the topic contract, as the ROS nodes would.

Used by tests and the benchmark, and handy to turn an ``eha simulate`` run into a
bag for the analysis tools.  Each sample k becomes, all stamped t_k:
``piston``, ``load_pressure``, ``spool`` (received at t_k + ``measure_delay``),
``valve_command`` and ``ftdotc_node/state`` (received ``command_delay`` later),
``sim/truth`` (if the trajectory has truth), ``pressure_a``/``pressure_b``/
``supply_pressure`` (if it has ``p_a``/``p_b``/``p_s``) and ``/clock``;
``/diagnostics`` once a second.  Log (receive) times are ``t0_ns`` + the stamp + the delay.
"""

from dataclasses import dataclass
import struct
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from eha_control import __version__, contract
from eha_control.bag.cdr import _HDR, encode_clock, encode_fluid_pressure, encode_joint_state
from eha_control.bag.cdr import layout_of
from eha_control.bag.writer import BagWriter, typestore
from eha_control.trajectory import Trajectory


class JointStateTemplate:
    """Encode JointStates of fixed names fast: patch stamp and values into a template."""

    def __init__(self, names: Sequence[str], kind: str = 'position', frame_id: str = ''):
        self.names = tuple(names)
        zeros = [0.0] * len(self.names)
        args = {kind: zeros}
        self.template = bytearray(encode_joint_state(0, self.names, frame_id=frame_id, **args))
        lay = layout_of(contract.JOINT_STATE, bytes(self.template), 0, len(self.template))
        self.offset = lay.fields[f'{kind}.{self.names[0]}']
        self.fmt = struct.Struct(f'<{len(self.names)}d')

    def encode(self, stamp_ns: int, values: Sequence[float]) -> bytes:
        """Return the CDR bytes for one message."""
        buf = self.template
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        struct.pack_into('<iI', buf, _HDR, sec, nsec)
        self.fmt.pack_into(buf, self.offset, *values)
        return bytes(buf)


def _diagnostic(stamp_ns: int, level: int, message: str) -> bytes:
    ts = typestore()
    arr = ts.types['diagnostic_msgs/msg/DiagnosticArray']
    st = ts.types['diagnostic_msgs/msg/DiagnosticStatus']
    hdr = ts.types['std_msgs/msg/Header']
    tm = ts.types['builtin_interfaces/msg/Time']
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    msg = arr(header=hdr(stamp=tm(sec=sec, nanosec=nsec), frame_id=''),
              status=[st(level=level, name='ftdotc_node: loop', message=message,
                         hardware_id='eha', values=[])])
    return bytes(ts.serialize_cdr(msg, arr.__msgtype__))


def write_trajectory_bag(traj: Trajectory, path, metadata: Optional[Dict] = None,
                         namespace: str = contract.DEFAULT_NAMESPACE, t0_ns: int = 0,
                         measure_delay: float = 50e-6, command_delay: float = 300e-6,
                         truth: bool = True, clock: bool = True, diagnostics: bool = True,
                         load_pressure: bool = True,
                         drop_commands: Sequence[int] = (), progress=None, **writer_kw) -> dict:
    """Write ``traj`` to a new bag at ``path``; return the per-topic message counts."""
    meta = {'package': 'eha_control', 'version': __version__, 'source': 'synthetic'}
    meta.update(metadata or {})
    n = len(traj)
    stamps = np.round(np.asarray(traj['t']) * 1e9).astype(np.int64)
    streams = _streams(traj, stamps, namespace, int(measure_delay * 1e9),
                       int(command_delay * 1e9), command_delay - measure_delay,
                       truth=truth and 'd2' in traj, clock=clock, load_pressure=load_pressure)
    dropped = set(int(i) for i in drop_commands)
    dc = int(command_delay * 1e9)
    with BagWriter(path, metadata=meta, **writer_kw) as w:
        for stream in sorted(streams, key=lambda x: x.rank):     # the topics' order
            w.add_topic(stream.topic, stream.type)
        if diagnostics:
            w.add_topic(contract.DIAGNOSTICS, contract.DIAGNOSTIC_ARRAY)
        next_diag = stamps[0] if n else 0
        for k in range(n):
            st = int(stamps[k])
            r = t0_ns + st
            for stream in streams:                                # the messages' order
                if not (stream.command and k in dropped):
                    w.write(stream.topic, r + stream.delay, stream.encode(k, st))
            if diagnostics and st >= next_diag:
                w.write(contract.DIAGNOSTICS, r + dc, _diagnostic(st, 0, 'ok'))
                next_diag += 1_000_000_000
            if progress and k % 10000 == 0:
                progress(k, n)
        counts = dict(w.counts)
    return counts


@dataclass
class _Stream:
    """One topic of a synthetic bag: where it is registered, its delay, its encoder."""

    rank: int
    topic: str
    type: str
    delay: int
    encode: Callable[[int, int], bytes]    # (sample, stamp) -> CDR
    command: bool = False                   # dropped with drop_commands


def _streams(traj: Trajectory, stamps, namespace: str, dm: int, dc: int, latency: float, *,
             truth: bool, clock: bool, load_pressure: bool) -> List[_Stream]:
    """Return the bag's per-sample topics in the order their messages are written."""
    def tp(name):
        return contract.topic(namespace, name)

    y, p, s, u = (np.asarray(traj[c]) for c in ('y', 'p_load', 'spool', 'u'))
    piston, spool = JointStateTemplate(['piston']), JointStateTemplate(['spool'])
    valve = JointStateTemplate(['valve'], kind='effort')
    state_names, state_cols = _state_columns(traj, stamps, latency)
    state = JointStateTemplate(state_names)
    out = []
    if clock:
        out.append(_Stream(7, contract.CLOCK, contract.CLOCK_TYPE, 0,
                           lambda k, st: encode_clock(st)))
    out.append(_Stream(0, tp(contract.PISTON), contract.JOINT_STATE, dm,
                       lambda k, st: piston.encode(st, (y[k],))))
    if load_pressure:
        out.append(_Stream(1, tp(contract.LOAD_PRESSURE), contract.FLUID_PRESSURE, dm,
                           lambda k, st: encode_fluid_pressure(st, p[k])))
    for name, col in contract.OPTIONAL_PRESSURES:
        if col in traj:
            values = np.asarray(traj[col])
            out.append(_Stream(5, tp(name), contract.FLUID_PRESSURE, dm,
                               lambda k, st, v=values: encode_fluid_pressure(st, v[k])))
    out.append(_Stream(2, tp(contract.SPOOL), contract.JOINT_STATE, dm,
                       lambda k, st: spool.encode(st, (s[k],))))
    if truth:
        truth_names = [f for f in contract.SIM_TRUTH_FIELDS
                       if (f == 'velocity' and 'v' in traj) or f in traj]
        truth_cols = np.column_stack([traj['v'] if f == 'velocity' else traj[f]
                                      for f in truth_names])
        truth_t = JointStateTemplate(truth_names)
        out.append(_Stream(6, tp(contract.SIM_TRUTH), contract.JOINT_STATE, dm,
                           lambda k, st: truth_t.encode(st, truth_cols[k])))
    out.append(_Stream(3, tp(contract.VALVE_COMMAND), contract.JOINT_STATE, dc,
                       lambda k, st: valve.encode(st, (u[k],)), command=True))
    out.append(_Stream(4, tp(contract.CONTROLLER_STATE), contract.JOINT_STATE, dc,
                       lambda k, st: state.encode(st, state_cols[k]), command=True))
    return out


def _state_columns(traj: Trajectory, stamps, latency: float):
    """Return the controller-state fields and their columns (errors, period, timing)."""
    n = len(traj)
    names = [f for f in contract.CONTROLLER_STATE_FIELDS
             if f in traj or f in ('e1', 'e2', 'period', 'compute_time', 'latency')]
    period = np.diff(stamps, prepend=stamps[0] - (stamps[1] - stamps[0] if n > 1 else 0)) * 1e-9
    derived = {'e1': traj['y'] - traj['y_ref'], 'e2': traj['v'] - traj['v_ref'],
               'period': period, 'compute_time': np.full(n, 40e-6),
               'latency': np.full(n, latency)}
    return names, np.column_stack([derived[f] if f in derived else traj[f] for f in names])


def synthetic_trajectory(duration: float = 2.0, rate: float = 1000.0, seed: int = 0,
                         t0: float = 0.0, error_scale: float = 1.0) -> Trajectory:
    """
    Return a plausible closed-loop trajectory without running the simulator.

    A 0.5 Hz sine reference tracked with a decaying error (``error_scale``
    scales it, so runs can be ordered by J), disturbances with observer
    estimates converging to them, and a bounded command.
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration * rate))
    t = t0 + np.arange(n) / rate
    w = 2 * np.pi * 0.5
    y_ref = 0.05 * np.sin(w * t)
    v_ref = 0.05 * w * np.cos(w * t)
    decay = np.exp(-(t - t0) / 0.2)
    e1 = error_scale * (4e-3 * decay + 2e-4 * np.sin(7 * t))
    e2 = error_scale * (-2e-2 * decay + 1.4e-3 * np.cos(7 * t))
    d2 = 0.5 * np.sin(1.3 * t) + 0.2
    d3 = 3.0 * np.cos(0.7 * t)
    d5 = 0.1 * np.sin(2.1 * t)
    conv = 1 - decay
    cols = {
        't': t, 'y': y_ref + e1, 'y_ref': y_ref, 'v': v_ref + e2, 'v_ref': v_ref,
        'p_load': 2e6 * np.sin(w * t + 0.3) + 1e4 * rng.standard_normal(n),
        'spool': 0.8 * np.cos(w * t), 'u': np.clip(3 * np.cos(w * t) + 0.1 * e1 * 1e3, -10, 10),
        'spool_rate': -0.8 * w * np.sin(w * t),
        'd2': d2, 'd3': d3, 'd5': d5,
        'd2_hat': d2 * conv, 'd3_hat': d3 * conv, 'd5_hat': d5 * conv,
        'v_hat': v_ref + e2 + 1e-4 * rng.standard_normal(n),
        'spool_rate_hat': -0.8 * w * np.sin(w * t), 'mu': np.full(n, 1.0),
    }
    cols['u_unsat'] = cols['u'].copy()
    return Trajectory(cols)


def write_run_bag(traj: Trajectory, scenario, path) -> dict:
    """
    Write an offline run (eha_sim.simulate.run) as a bag of the topic contract, as ``eha demo``.

    The measurement topics carry what the sensors gave (noise included: the
    trajectory's ``*_meas`` columns), the command what reached the valve,
    ``sim/truth`` the true velocity and Delta; the metadata are those of
    ``eha demo`` (scenario, rig tree, parameters).
    """
    cols = {name: traj[name] for name in traj.names}
    for name in ('y', 'p_load', 'spool'):
        cols[name] = cols[name + '_meas']
    metadata = {'scenario': scenario.name, 'loop': 'offline', 'seed': scenario.seed,
                'noise': scenario.noise, 'duration': scenario.duration,
                'rig': scenario.rig.source, 'controller_params': scenario.controller_params,
                'package': {'name': 'eha_control', 'version': __version__}}
    return write_trajectory_bag(Trajectory(cols), path, metadata=metadata)
