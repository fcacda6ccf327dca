# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The supervisor: timing and health around a controller, ROS-free (ros2_control's manager).

A loop (the ROS node, the offline simulator) hands it the newest sample of each
measured output and the clocks; it decides, once per period, *step or hold*:

    samples, now ──► checks: complete set? finite? plausible? stale? stamp sane?
                         │ fault                        │ sound
                         ▼                              ▼
                   0 V, fault named,            reset/resume rules ──► Controller.step
                   latch after N entries              │
                                                      ▼
                                          output finite? ──► u, stamp

Faults are a ``Fault`` kind plus a detail text; the loop logs the ``events``
and reports ``status``.  Recovery: when the gap since the last set the observer
stepped is at most ``reset_after`` (the rig's time: a lockstep rig that waited
has none), the observer resumes and integrates it, told by ``Controller.held``
what the valve held; a longer or backward gap, an activation, or a fault that
left the observer unusable (non-finite output, a failed step) restarts it from
the next sound set.  ``latch_faults`` entries into a fault within
``latch_window`` latch: 0 V until ``activate`` (the explicit reset).  The clocks
are arguments, so every rule runs offline in microseconds and is unit-tested.
"""

import collections
from dataclasses import dataclass
import enum
import math
from typing import Deque, Dict, Final, List, Mapping, NamedTuple, Optional, Tuple

from eha_control.control.controllers import Controller
from eha_control.control.model import NominalModel
from eha_control.control.signals import finite, Measurement
from eha_control.control.spec import Limits, Watchdog

INPUTS = ('piston', 'p_load', 'spool')     # the measured outputs y, P_L, v_e


class Fault(enum.Enum):
    """Why the supervisor is not stepping the controller (NONE: it is)."""

    NONE = 'controlling'
    INACTIVE = 'not active'
    WAITING = 'waiting for measurements'
    NON_FINITE = 'non-finite measurement'
    IMPLAUSIBLE = 'implausible measurement'
    STALE = 'stale measurements'
    STAMP = 'stamp glitch'
    CONTROLLER = 'non-finite controller output'
    STEP_FAILED = 'control step failed'
    COMMANDER = 'second commander'
    CHATTER = 'chattering command'
    LATCHED = 'latched'

    @property
    def is_error(self) -> bool:
        """Return True for a fault (ERROR on /diagnostics), False for OK/WARN states."""
        return self not in (Fault.NONE, Fault.INACTIVE, Fault.WAITING)


# The members the per-period path compares with, as module constants: a lookup
# of an enum member costs about 0.1 us in CPython 3.11, compiled or not, and
# tick() made about eight per period (a tenth of a 10 s study run's wall time).
NONE: Final = Fault.NONE
INACTIVE: Final = Fault.INACTIVE
WAITING: Final = Fault.WAITING
LATCHED: Final = Fault.LATCHED


# a piston reading may jump this much beyond what its speed allows (noise, quantisation)
JUMP_FLOOR: Final = 1e-3          # m
# stamps this far from the wall clock are another clock's (a lockstep rig's time)
CLOCK_MISMATCH: Final = 3600.0    # s
WALL_CLOCK_NS: Final = 10 ** 18   # stamps beyond 2001 are the wall clock's, not a simulation's


# A command that changes sign this often while mostly at the limit is a
# chattering valve (a gain far too high, a diverging observer), not control:
# measured, gains.a1 = 2100 put 71 % of the commands at +-10 V with ~190 sign
# changes/s under an OK status.  Normal runs stay far below both.
CHATTER_WINDOW: Final = 0.5       # s of steps looked at
CHATTER_SIGN_RATE: Final = 100.0  # sign changes per second, at least
CHATTER_SATURATED: Final = 0.5    # share of the window at +-u_max, at least
CHATTER_DEADBAND: Final = 0.05    # |u| below this share of u_max keeps the previous sign


class Chatter:
    """Sign changes and saturated commands over the last CHATTER_WINDOW of steps."""

    def __init__(self, u_max: float, dt: float):
        self.u_max = u_max
        self.n = max(2, int(round(CHATTER_WINDOW / dt)))
        self.window: Deque[Tuple[bool, bool]] = collections.deque()
        self.changes = self.saturated = 0
        self.sign = 0

    def clear(self) -> None:
        """Forget the window (a restart)."""
        self.window.clear()
        self.changes = self.saturated = self.sign = 0

    def add(self, u: float) -> str:
        """Take one step's command; return the fault detail once the window chatters."""
        sign = 1 if u > CHATTER_DEADBAND * self.u_max else (
            -1 if u < -CHATTER_DEADBAND * self.u_max else self.sign)
        entry = (sign != self.sign and self.sign != 0, abs(u) >= self.u_max * (1 - 1e-9))
        self.sign = sign
        self.window.append(entry)
        self.changes += entry[0]
        self.saturated += entry[1]
        if len(self.window) > self.n:
            old = self.window.popleft()
            self.changes -= old[0]
            self.saturated -= old[1]
        seconds = CHATTER_WINDOW * len(self.window) / self.n
        if len(self.window) < self.n or self.changes < CHATTER_SIGN_RATE * seconds or \
                self.saturated < CHATTER_SATURATED * len(self.window):
            return ''
        return (f'chattering command: {self.changes / seconds:.0f} sign changes/s with '
                f'{100 * self.saturated / len(self.window):.0f} % of the commands at '
                f'+-{self.u_max:g} V over {CHATTER_WINDOW:g} s (a gain far too high?)')


class Sample(NamedTuple):
    """The newest sample of one measured output."""

    stamp_ns: int       # the driver's stamp (sampling time)
    value: float        # SI units (v_e units for the spool)
    received: float     # s, the loop's steady clock when it arrived


def sample(stamp_ns: int, value: float, received: float) -> Sample:
    """Return ``Sample(stamp_ns, value, received)``, without the NamedTuple's slow __new__."""
    return _new_tuple(Sample, (stamp_ns, value, received))


_new_tuple: Final = tuple.__new__


class Event(NamedTuple):
    """A line for the log: 'info', 'warning' or 'error'."""

    level: str
    text: str


class Output(NamedTuple):
    """
    What the loop publishes this period: ``u`` at ``stamp_ns``, or nothing (hold).

    A safe command (``u`` set, not ``stepped``) that really reaches the valve
    (realtime, the simulator) is the loop's to tell the controller
    (``Controller.held``); a lockstep rig never takes it for an answer.
    """

    u: Optional[float]          # None: hold (no new sample, the valve keeps the last command)
    stamp_ns: int
    stepped: bool               # the controller stepped (publish its internals)
    events: Tuple[Event, ...]   # log lines; non-empty when the status changed


@dataclass(frozen=True)
class Envelope:
    """
    Plausible ranges of the measured outputs: ``limits.*`` on the nominal model.

    |P_L| <= P_s physically (the relief valve) and |v_e| <= k_e u_max (the
    valve's full opening for the full command, plus its small overshoot):
    ``limits.pressure_trip`` and ``limits.spool_margin`` are the factors
    beyond which a reading is a sensor fault rather than noise.
    """

    position: Tuple[float, float]   # m, the stroke window
    pressure: float                 # Pa, |P_L| above it is implausible
    spool: float                    # v_e units, |v_e| above it
    speed: float                    # m/s, a piston never moves faster

    @classmethod
    def of(cls, limits: Limits, model: NominalModel, u_max: float) -> 'Envelope':
        """Return the envelope of ``limits`` for the rig of ``model`` and the command range."""
        # twice the no-load speed at full opening, K u_max (K = k_q k_e sqrt(P_s) / A_p)
        speed = 2.0 * (model.k_q * model.k_e * math.sqrt(max(model.P_s, 0.0))
                       / model.A_p * u_max)
        return cls((limits.position_min, limits.position_max),
                   limits.pressure_trip * model.P_s,
                   limits.spool_margin * model.k_e * u_max, speed)

    def jump(self, dy: float, dt: float) -> Optional[str]:
        """Return a fault detail if the piston moved ``dy`` in ``dt`` faster than it can."""
        allowed = self.speed * dt + JUMP_FLOOR
        if abs(dy) <= allowed:
            return None
        return (f'piston jumped {1e3 * dy:.4g} mm in {1e3 * dt:.4g} ms (at most '
                f'{1e3 * allowed:.4g} mm: twice the full-opening speed K u_max, '
                f'{self.speed:.3g} m/s, plus {1e3 * JUMP_FLOOR:g} mm)')

    def check(self, y: float, p_load: float, spool: float) -> Optional[str]:
        """Return the first value outside its range, as a fault detail, or None."""
        lo, hi = self.position
        if not lo <= y <= hi:
            return (f'piston = {y:.6g} m outside the stroke window [{lo:g}, {hi:g}] '
                    '(limits.position_min, position_max)')
        if abs(p_load) > self.pressure:
            return (f'pressure trip: load_pressure = {p_load:.6g} Pa beyond ±{self.pressure:.6g} '
                    'Pa (limits.pressure_trip x model.P_s)')
        if abs(spool) > self.spool:
            return (f'spool = {spool:.6g} beyond ±{self.spool:g} (limits.spool_margin x k_e '
                    'u_max)')
        return None


class Supervisor:
    """Decide step or hold each period, name faults, restart and latch by the rules."""

    def __init__(self, controller: Controller, watchdog: Watchdog, limits: Limits,
                 lockstep: bool = False) -> None:
        self.controller = controller
        self.watchdog = watchdog
        self.envelope = Envelope.of(limits, controller.model, controller.u_max)
        self.lockstep = lockstep
        self._clock_named = False       # lockstep: a wall-clock rig named once
        self._chatter = Chatter(controller.u_max, controller.dt_nominal)
        self._last_y: Optional[Tuple[int, float]] = None   # (stamp, y) of the newest set
        self._jump_fault: Optional[str] = None      # why that set's move was implausible
        self.fault, self.detail = Fault.INACTIVE, ''
        self.last_stepped_ns: Optional[int] = None
        self.last_u = 0.0
        self.steps = 0
        self.fault_entries = 0          # entries into a fault from controlling, all time
        self.restarts = 0               # observer (re)starts, the first one included
        self._entries: collections.deque = collections.deque()
        self._fault_since: Optional[float] = None
        self._needs_reset = True
        self._force_reset = False
        self._prev_stamp: Optional[int] = None
        self._stamp_fault: Optional[str] = None
        self._events: List[Event] = []
        self._was_latched = False

    # -- lifecycle ------------------------------------------------------------
    def activate(self) -> List[Event]:
        """Start supervising; clears a latch (the explicit reset)."""
        events = []
        if self.fault is Fault.LATCHED or self._was_latched:
            events.append(Event('info', 'watchdog: latch reset by activate'))
        self._force_reset = True         # the observer restarts from the current set
        self._chatter.clear()
        self._entries.clear()
        self._needs_reset = True
        self._was_latched = False
        self._set(Fault.WAITING, '')
        return events

    def deactivate(self) -> None:
        """Stop supervising: the loop commands the safe value (a latch is remembered)."""
        self._was_latched = self._was_latched or self.fault is Fault.LATCHED
        self._set(Fault.INACTIVE, '')

    @property
    def active(self) -> bool:
        """Return True between activate and deactivate."""
        return self.fault is not INACTIVE

    def status(self) -> Tuple[str, str]:
        """Return (level, message) for /diagnostics: 'ok', 'warn' or 'error'."""
        if self.fault is NONE:
            return 'ok', 'controlling'
        if not self.fault.is_error:
            return 'warn', self.fault.value
        return 'error', 'watchdog: ' + self.detail

    def commanders(self, others: int, detail: str = '') -> List[Event]:
        """
        Tell how many other publishers the command topic has (the graph).

        One is a fault that latches at once: two commanders fight over the valve,
        which is a configuration error to fix, not a glitch to ride through.
        """
        self._events = []
        if others <= 0 or not self.active or self.fault is LATCHED:
            return []
        return self._latch(f'second commander: {others} other publisher(s) on the '
                           f'command topic{": " + detail if detail else ""}')

    # -- one period -------------------------------------------------------------
    def tick(self, samples: Mapping[str, Optional[Sample]], now: float, wall_ns: int,
             step: bool = True, meas: Optional[Measurement] = None) -> Output:
        """
        Decide this period's command from the newest samples.

        ``now``: the steady clock (s); ``wall_ns``: the clock stamps share in
        realtime (ignored in lockstep, where stamps are the rig's time).  With
        ``step`` False only the watchdog runs (a lockstep loop between sets).
        ``meas``: a full-state Measurement of the same sample (simulator only).
        """
        self._events = []
        if not self.active:
            return self._out(None, wall_ns)
        if self.fault is LATCHED:
            return self._out(0.0, self._safe_stamp(samples, wall_ns))
        fault, detail, m = self._check(samples, now, wall_ns, meas)
        piston = samples.get('piston')
        if step and piston is not None and fault is not WAITING:
            # every new set's stamp, sound or not: a gap after a fault is no glitch
            stamp_fault, stamp_detail = self._check_stamp(piston.stamp_ns, wall_ns)
            if fault is NONE:
                fault, detail = stamp_fault, stamp_detail
        elif fault is NONE:
            return self._out(None, wall_ns)     # the watchdog between lockstep sets
        if fault is not NONE:
            return self._enter(fault, detail, now, self._safe_stamp(samples, wall_ns))
        assert piston is not None and m is not None      # a sound set has all three
        t_ns = piston.stamp_ns
        if t_ns == self.last_stepped_ns:
            return self._out(None, t_ns)        # no new sample: the valve holds
        c = self.controller
        recovered = None
        # the observer integrates the gap since the last set it stepped (in
        # sub-steps): over one that is short and whose command it knows (one
        # period, or what Controller.held told) it resumes, whatever the fault;
        # a long or backward gap (with or without a fault: past a driver's
        # command timeout the valve held something else), an unknown command,
        # an activation or a state a fault left unusable restart it.  The gap
        # is the rig's time: a lockstep rig that only waited has none.
        gap = None if self.last_stepped_ns is None else (t_ns - self.last_stepped_ns) * 1e-9
        short = gap is not None and 0.0 < gap <= self.watchdog.reset_after
        if self._needs_reset or not short:
            known = short and gap is not None and (gap <= 1.5 * c.dt_nominal
                                                   or c.held_known)
            restart = self._fault_since is None or self._force_reset or not known
            if restart or c.t0 is None:
                c.reset(m, keep_time_origin=c.t0 is not None)
                self.restarts += 1
            if not self._needs_reset and gap is not None:
                self._log('info', f'watchdog: {1e3 * gap:.1f} ms since the last step '
                          f'(watchdog.reset_after {1e3 * self.watchdog.reset_after:g} ms), '
                          'restarting the observer')
            else:
                recovered = 'restarting the observer' if restart else 'resuming'
            self._needs_reset = self._force_reset = False
        try:
            u = c.step(m)
        except Exception as exc:  # noqa: BLE001 - never leave the valve at a stale value
            self._force_reset = True
            return self._enter(Fault.STEP_FAILED, f'control step failed: {exc!r}', now, t_ns)
        self.last_stepped_ns = t_ns
        self.steps += 1
        bad = {k: v for k, v in c.latest().items()
               if isinstance(v, float) and not finite(v)}
        if bad or not finite(u):
            # Controller.step returns 0 V for a non-finite command: a fault with a
            # name, not a silent 0 V under an OK status; restart from the next set
            names = ', '.join(f'{k}={v}' for k, v in sorted(bad.items())) or f'u={u}'
            self._force_reset = True
            self.last_u = 0.0
            return self._enter(Fault.CONTROLLER, f'non-finite controller output: {names}',
                               now, t_ns)
        chatter = self._chatter.add(u)
        if chatter:
            self._force_reset = True
            self._chatter.clear()
            self.last_u = 0.0
            return self._enter(Fault.CHATTER, chatter, now, t_ns)
        self.last_u = u
        if recovered:                           # only once a step has succeeded again
            if self.fault is not WAITING:
                self._log('info', f'watchdog: measurements sound again, {recovered}')
            self._fault_since = None
            self._set(NONE, '')
        return self._out(u, t_ns, stepped=True)

    # -- checks -----------------------------------------------------------------
    def _check(self, samples: Mapping[str, Optional[Sample]], now: float, wall_ns: int,
               meas: Optional[Measurement]) -> Tuple[Fault, str, Optional[Measurement]]:
        s_y, s_p, s_v = samples.get('piston'), samples.get('p_load'), samples.get('spool')
        if s_y is None or s_p is None or s_v is None:
            missing = [k for k in INPUTS if samples.get(k) is None]
            return WAITING, f'no measurement yet on {missing}', None
        y, p, v = s_y.value, s_p.value, s_v.value
        if not (finite(y) and finite(p) and finite(v)):
            return Fault.NON_FINITE, f'non-finite measurement: y={y}, p_load={p}, spool={v}', None
        implausible = self.envelope.check(y, p, v) or self._jumped(s_y.stamp_ns, y)
        if implausible:
            return Fault.IMPLAUSIBLE, f'implausible measurement: {implausible}', None
        # age: since the set was received (steady clock); in realtime also since
        # it was sampled (stamps share the controller's clock, by the contract),
        # so a backlog delivered late never counts as fresh.  In lockstep stamps
        # are the rig's time: the receive age alone.
        age = now - min(min(s_y.received, s_p.received), s_v.received)
        stamp_age = (wall_ns - min(min(s_y.stamp_ns, s_p.stamp_ns), s_v.stamp_ns)) * 1e-9
        if not self.lockstep:
            if stamp_age > CLOCK_MISMATCH and age <= self.watchdog.stale_timeout:
                return Fault.STALE, (
                    f'stale measurements: they arrive fresh but their stamps are '
                    f'{stamp_age:.0f} s behind this clock: a lockstep rig (its own time) under '
                    'a realtime controller? Run both loop:=realtime (a driver) or both '
                    'loop:=lockstep (eha demo)'), None
            age = max(age, stamp_age)
            # the piston's stamp is _check_stamp's; the others may not run ahead either
            limit = self.watchdog.max_stamp_jump * self.controller.dt_nominal
            for key, s in (('p_load', s_p), ('spool', s_v)):
                ahead = (s.stamp_ns - wall_ns) * 1e-9
                if ahead > limit:
                    text = (f'stamp glitch: the {key} stamp is {1e3 * ahead:.3f} ms ahead of '
                            f'the clock (limit {1e3 * limit:.3f} ms)')
                    return Fault.STAMP, text, None
        elif not self._clock_named and s_y.stamp_ns > WALL_CLOCK_NS:
            self._clock_named = True       # once: it may be meant (sim time on the wall clock)
            self._log('warning', 'lockstep loop on stamps of the wall clock: a realtime rig or '
                      'driver? Run both loop:=realtime unless its stamps are simulated time')
        if age > self.watchdog.stale_timeout:
            return Fault.STALE, (f'stale measurements: newest set is {1e3 * age:.1f} ms old '
                                 f'(limit {1e3 * self.watchdog.stale_timeout:.1f} ms)'), None
        if meas is None:
            meas = Measurement(t=s_y.stamp_ns / 1e9, y=y, p_load=p, spool=v)
        return NONE, '', meas

    def _jumped(self, t_ns: int, y: float) -> Optional[str]:
        """Return why the piston's move since the previous set is implausible (None: it is not)."""
        last = self._last_y
        if last is not None and t_ns == last[0]:
            return self._jump_fault          # the same set again: the same answer
        self._last_y = (t_ns, y)
        self._jump_fault = None
        if last is not None and t_ns > last[0]:
            self._jump_fault = self.envelope.jump(y - last[1], (t_ns - last[0]) * 1e-9)
        return self._jump_fault

    def _check_stamp(self, t_ns: int, wall_ns: int) -> Tuple[Fault, str]:
        """
        Check that a new set's stamp neither goes back nor jumps ahead (max_stamp_jump).

        Ahead of the wall clock in realtime (a driver that paused is not ahead),
        of the previous set in lockstep (the rig's time is its own).  The fault
        lasts until a set follows soundly; the gap since the last stepped set
        then decides resume or restart (``tick``).
        """
        prev = self._prev_stamp
        if prev is not None and t_ns == prev:
            return (Fault.STAMP, self._stamp_fault) if self._stamp_fault else (NONE, '')
        self._prev_stamp = t_ns
        limit = self.watchdog.max_stamp_jump * self.controller.dt_nominal
        ahead = (t_ns - (prev if self.lockstep and prev is not None else wall_ns)) * 1e-9
        if prev is not None and t_ns < prev:
            self._stamp_fault = (f'stamp glitch: measurement stamp went back by '
                                 f'{1e-6 * (prev - t_ns):.3f} ms')
        elif (prev is not None or not self.lockstep) and ahead > limit:
            self._stamp_fault = (f'stamp glitch: measurement stamp is {1e3 * ahead:.3f} ms '
                                 f'ahead of the {"previous set" if self.lockstep else "clock"} '
                                 f'(limit {1e3 * limit:.3f} ms)')
        else:
            self._stamp_fault = None
        if self._stamp_fault:
            return Fault.STAMP, self._stamp_fault
        return NONE, ''

    # -- faults -----------------------------------------------------------------
    def _enter(self, fault: Fault, detail: str, now: float, stamp_ns: int) -> Output:
        """Command 0 V; log once per kind; count entries from controlling and latch."""
        if self.fault is Fault.NONE and fault.is_error:
            self.fault_entries += 1
            # a lockstep rig that pauses (a loaded machine: sim time waits) loses
            # no sample and resumes where it was: stale entries do not latch there
            counts = not (self.lockstep and fault is Fault.STALE)
            if self.watchdog.latch_faults > 0 and counts:
                entries = self._entries
                entries.append(now)
                while entries and now - entries[0] > self.watchdog.latch_window:
                    entries.popleft()
                if len(entries) >= self.watchdog.latch_faults:
                    self._latch(detail)
                    return self._out(0.0, stamp_ns)
        if fault is not self.fault:
            if fault.is_error:
                level = 'error' if fault in (Fault.CONTROLLER, Fault.STEP_FAILED) else 'warning'
                self._log(level, f'watchdog: {detail}; commanding 0 V')
            self._fault_since = now
        self._set(fault, detail)
        self._needs_reset = True
        return self._out(0.0, stamp_ns)

    def _latch(self, last: str) -> List[Event]:
        n = len(self._entries)
        why = (f'latched after {n} faults within {self.watchdog.latch_window:g} s '
               f'(last: {last})' if n else f'latched: {last}')
        self.last_u = 0.0                # a re-sent lockstep set is answered with 0 V
        self._needs_reset = True
        self._set(Fault.LATCHED, f'{why}; deactivate + activate to reset')
        self._log('error', f'watchdog: {self.detail}; commanding 0 V')
        return list(self._events)

    def _set(self, fault: Fault, detail: str) -> None:
        self.fault, self.detail = fault, detail

    def _log(self, level: str, text: str) -> None:
        self._events.append(Event(level, text))

    def _out(self, u: Optional[float], stamp_ns: int, stepped: bool = False) -> Output:
        # Output(...) without its Python-level __new__ (about 0.3 us a period)
        return _new_tuple(Output, (u, stamp_ns, stepped, tuple(self._events)))

    def _safe_stamp(self, samples: Mapping[str, Optional[Sample]], wall_ns: int) -> int:
        latest = max((s.stamp_ns for s in samples.values() if s is not None), default=0)
        return safe_stamp(latest, wall_ns, self.lockstep)


def safe_stamp(latest_ns: int, now_ns: int, lockstep: bool) -> int:
    """
    Stamp a safe command with the newest measurement stamp (the loop's time base).

    In lockstep that stamp + 1 ns: still rig time, but it answers no set, so the
    rig does not take it for one's answer and a bag keeps the command that did
    answer the last set.  Before any measurement: ``now_ns``.
    """
    if not latest_ns:
        return now_ns
    return latest_ns + 1 if lockstep else latest_ns


def samples_of(latest: Dict[str, Tuple[int, float, float]]) -> Dict[str, Sample]:
    """Turn a loop's ``{key: (stamp_ns, value, received)}`` into Samples."""
    return {k: Sample(*v) for k, v in latest.items()}
