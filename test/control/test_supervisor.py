# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The supervisor's rules, offline: step or hold, named faults, restart, resume, latch.

The clocks are arguments, so each rule is checked by constructing the samples
and times that trigger it; the closed-loop cases run the offline simulator
with ``inject`` (what the loop receives) in place of a faulty driver.
"""

import dataclasses
import math

import pytest

from eha_control.control.controllers import make_controller
from eha_control.control.params import DEFAULT_PARAMS, settings_of
from eha_control.control.supervisor import Envelope, Fault, Sample, Supervisor
from eha_sim.scenarios import load_scenario
from eha_sim.simulate import run

PERIOD_NS = 1_000_000


def sets(k, y=0.0, p=0.0, v=0.0, received=None):
    t_ns = k * PERIOD_NS
    now = t_ns * 1e-9 if received is None else received
    return {'piston': Sample(t_ns, y, now), 'p_load': Sample(t_ns, p, now),
            'spool': Sample(t_ns, v, now)}


def build(params=None, lockstep=True, **watchdog):
    """Return the supervisor of the controller of ``params``, ``watchdog.*`` as given."""
    settings = settings_of(params)
    return Supervisor(make_controller(settings),
                      dataclasses.replace(settings.watchdog, **watchdog), settings.limits,
                      lockstep=lockstep)


def supervisor(**watchdog):
    sup = build(dict(DEFAULT_PARAMS, u_max=10.0), **watchdog)
    sup.activate()
    return sup


def tick(sup, k, told=True, **kw):
    """One period of set k; ``told``: tell the controller a safe value, as the loops do."""
    s = sets(k, **kw)
    out = sup.tick(s, s['piston'].received, s['piston'].stamp_ns)
    if told and out.u is not None and not out.stepped and sup.controller.t0 is not None:
        sup.controller.held(out.u, s['piston'].stamp_ns * 1e-9)
    return out


def test_steps_each_new_set_and_holds_on_a_repeated_stamp():
    sup = supervisor()
    assert not supervisor().tick({}, 0.0, 0).stepped
    first = tick(sup, 0)
    assert first.stepped and sup.fault is Fault.NONE and math.isfinite(first.u)
    again = sup.tick(sets(0), 0.0005, 0)
    assert again.u is None and not again.stepped        # hold: no new sample
    assert tick(sup, 1).stepped and sup.steps == 2


def test_inactive_commands_nothing_and_waiting_names_the_missing_topics():
    sup = build()
    assert sup.tick(sets(0), 0.0, 0).u is None and sup.status() == ('warn', 'not active')
    sup.activate()
    out = sup.tick({'piston': Sample(0, 0.0, 0.0)}, 0.0, 0)
    assert out.u == 0.0 and sup.fault is Fault.WAITING and sup.status()[0] == 'warn'


@pytest.mark.parametrize('values,fault,text', [
    ({'y': math.nan}, Fault.NON_FINITE, 'non-finite measurement: y=nan'),
    ({'p': -math.inf}, Fault.NON_FINITE, 'p_load=-inf'),
    ({'p': 1.3e7}, Fault.IMPLAUSIBLE,
     'pressure trip: load_pressure = 1.3e+07 Pa beyond ±1.2e+07 Pa'),
    ({'y': 2.5}, Fault.IMPLAUSIBLE, 'piston = 2.5 m outside the stroke window [-2, 2]'),
    ({'v': -10.0}, Fault.IMPLAUSIBLE, 'spool = -10 beyond ±9.8'),
])
def test_a_bad_value_is_a_named_fault_with_0_V_logged_once(values, fault, text):
    sup = supervisor()
    for k in range(5):
        tick(sup, k)
    out = tick(sup, 5, **values)
    assert out.u == 0.0 and sup.fault is fault and text in sup.detail
    assert sup.status() == ('error', 'watchdog: ' + sup.detail)
    assert [e.level for e in out.events] == ['warning'] and text in out.events[0].text
    assert tick(sup, 6, **values).events == ()           # once per kind, not every period


def test_limits_come_from_the_configuration():
    params = dict(DEFAULT_PARAMS, **{'model.P_s': 2.1e7, 'u_max': 5.0, 'limits.pressure_trip':
                                     1.1, 'limits.position_min': -0.1,
                                     'limits.position_max': 0.3})
    settings = settings_of(params)
    limits = Envelope.of(settings.limits, settings.model, settings.control.u_max)
    assert limits.position == (-0.1, 0.3)
    assert limits.pressure == pytest.approx(1.1 * 2.1e7)
    assert limits.spool == pytest.approx(2.0 * params['model.k_e'] * 5.0)
    assert limits.check(0.2, 2.0e7, 1.0) is None
    assert 'stroke window' in limits.check(0.31, 0.0, 0.0)


def test_a_short_fault_resumes_a_long_one_restarts_the_observer():
    sup = supervisor(reset_after=0.1)
    for k in range(10):
        tick(sup, k)
    tick(sup, 10, y=math.nan)
    out = tick(sup, 11)                                   # 1 ms later
    assert out.stepped and 'resuming' in out.events[0].text and sup.fault is Fault.NONE
    tick(sup, 12, y=math.nan)
    for k in range(13, 300):                              # 0.29 s of NaN
        tick(sup, k, y=math.nan)
    out = tick(sup, 300)
    assert out.stepped and 'restarting the observer' in out.events[0].text


def test_stale_by_the_steady_clock_even_in_lockstep():
    sup = supervisor(stale_timeout=0.05)
    tick(sup, 0)
    out = sup.tick(sets(0), 0.2, 0, step=False)          # the rig stopped answering
    assert out.u == 0.0 and sup.fault is Fault.STALE and 'stale measurements' in sup.detail
    assert '200.0 ms old' in sup.detail


def test_realtime_staleness_counts_the_stamp_age():
    params = dict(DEFAULT_PARAMS)
    sup = build(params, lockstep=False, stale_timeout=0.05)
    sup.activate()
    s = sets(1000, received=10.0)                         # received now, sampled 80 ms ago
    out = sup.tick(s, 10.0, s['piston'].stamp_ns + 80_000_000)
    assert out.u == 0.0 and sup.fault is Fault.STALE


def test_a_lockstep_rig_under_a_realtime_controller_is_named_in_one_line():
    sup = build(lockstep=False, stale_timeout=0.05)
    sup.activate()
    s = sets(1000, received=10.0)          # rig time 1 s, arriving fresh, wall clock 2026
    out = sup.tick(s, 10.0, 1_797_600_000 * 10 ** 9)
    assert out.u == 0.0 and sup.fault is Fault.STALE
    assert 'a lockstep rig (its own time) under a realtime controller?' in sup.detail


def test_a_piston_that_jumps_faster_than_the_valve_can_move_it_is_implausible():
    sup = supervisor()
    assert tick(sup, 0).stepped and tick(sup, 1, y=0.001).stepped     # 1 m/s: plausible
    out = tick(sup, 2, y=-1.9)                          # -1.9 m in one sample (red team)
    assert out.u == 0.0 and sup.fault is Fault.IMPLAUSIBLE
    assert 'piston jumped -1901 mm in 1 ms' in sup.detail, sup.detail
    again = sup.tick(sets(2, y=-1.9), 0.0025, 2 * PERIOD_NS)   # the same set, a deadline later
    assert not again.stepped and sup.fault is Fault.IMPLAUSIBLE
    assert tick(sup, 3, y=-1.9).stepped          # it stays there: sound from the next set


@pytest.mark.parametrize('key', ['p_load', 'spool'])
def test_a_pressure_or_spool_stamp_ahead_of_the_clock_is_a_stamp_glitch(key):
    sup = build(lockstep=False)
    sup.activate()
    s = sets(1000, received=10.0)
    wall = s['piston'].stamp_ns
    assert sup.tick(s, 10.0, wall).stepped
    s = sets(1001, received=10.001)
    s[key] = s[key]._replace(stamp_ns=s[key].stamp_ns + 3600 * 10 ** 9)     # an hour ahead
    out = sup.tick(s, 10.001, wall + PERIOD_NS)
    assert out.u == 0.0 and sup.fault is Fault.STAMP, sup.detail
    assert f'the {key} stamp is 3600000.000 ms ahead of the clock' in sup.detail


def test_a_realtime_rig_under_a_lockstep_controller_is_named_once():
    sup = supervisor()
    wall = 1_797_600_000 * 10 ** 9
    texts = []
    for k in range(3):                     # a driver's wall-clock stamps
        s = sets(k, received=k * 1e-3)
        s = {key: Sample(wall + k * PERIOD_NS, x.value, x.received) for key, x in s.items()}
        out = sup.tick(s, k * 1e-3, wall + k * PERIOD_NS)
        texts += [e.text for e in out.events]
    assert out.stepped
    assert sum('lockstep loop on stamps of the wall clock' in t for t in texts) == 1
    assert not any('wall clock' in e.text for e in tick(supervisor(), 0).events)


@pytest.mark.parametrize('stamps,text,recovery', [
    # the set that went back never reached the observer: 1 ms since the last it stepped
    ((0, 1, 2, 1), 'went back by 1.000 ms', 'resuming'),
    # lockstep, 20 sets lost: a gap the observer integrates
    ((0, 1, 2, 22), 'ahead of the previous set', 'resuming'),
    ((0, 1, 2, 200), 'ahead of the previous set', 'restarting the observer'),   # 198 ms
])
def test_stamp_glitches_are_faults_and_the_gap_decides_the_recovery(stamps, text, recovery):
    sup = supervisor(reset_after=0.1)
    for k in stamps:
        out = tick(sup, k)
    assert out.u == 0.0 and sup.fault is Fault.STAMP and text in sup.detail
    out = tick(sup, max(stamps) + 1)
    assert out.stepped and recovery in out.events[0].text


def test_a_stamp_that_went_back_for_good_restarts_the_observer():
    # the driver's clock stepped back 1 s and goes on from there: no gap to integrate
    sup = supervisor()
    for k in range(2000, 2010):
        tick(sup, k)
    tick(sup, 1000)
    out = tick(sup, 1001)
    assert out.stepped and 'restarting the observer' in out.events[0].text


def test_the_latch_holds_0_V_until_activate():
    sup = supervisor(latch_faults=3, latch_window=10.0)
    k = 0
    for _ in range(3):
        tick(sup, k)
        tick(sup, k + 1, y=math.nan)
        k += 2
    assert sup.fault is Fault.LATCHED and 'latched after 3 faults' in sup.detail
    out = tick(sup, k)
    assert out.u == 0.0 and not out.stepped               # sound, but latched
    sup.deactivate()
    assert sup.status() == ('warn', 'not active')
    events = sup.activate()
    assert 'latch reset by activate' in events[0].text
    before = sup.restarts
    out = tick(sup, k + 1)
    assert out.stepped and sup.restarts == before + 1      # the observer restarts


def test_an_activation_restarts_the_observer_however_short_the_gap():
    sup = supervisor(reset_after=0.1)
    for k in range(10):
        tick(sup, k)
    tick(sup, 10, y=math.nan)                   # deactivated during a fault
    sup.deactivate()
    sup.activate()
    before = sup.restarts
    assert tick(sup, 11).stepped and sup.restarts == before + 1


def test_a_gap_nobody_said_what_the_valve_held_over_restarts():
    # a lockstep node answers a fault with 0 V that answers no set: no held()
    sup = supervisor(reset_after=0.1)
    for k in range(10):
        tick(sup, k)
    tick(sup, 10, told=False, y=math.nan)
    out = tick(sup, 11)                          # two periods since the last step
    assert out.stepped and 'restarting the observer' in out.events[0].text
    tick(sup, 12, y=math.nan)                    # told, as the offline loop does
    out = tick(sup, 13)
    assert out.stepped and 'resuming' in out.events[0].text


def test_a_long_gap_without_a_fault_restarts_the_observer():
    # realtime: the loop itself paused 0.3 s; the newest set is fresh, no fault
    sup = build(dict(DEFAULT_PARAMS, u_max=10.0), lockstep=False, reset_after=0.1)
    sup.activate()
    for k in list(range(10)) + [310]:
        s = sets(k)
        out = sup.tick(s, s['piston'].received, s['piston'].stamp_ns)
    assert out.stepped and sup.fault is Fault.NONE
    assert '301.0 ms since the last step' in out.events[0].text
    assert 'restarting the observer' in out.events[0].text


def test_a_pausing_lockstep_rig_never_latches():
    sup = supervisor(latch_faults=2, stale_timeout=0.05)
    for k in range(10):
        s = sets(k, received=float(k))
        sup.tick(s, 0.0 + k, s['piston'].stamp_ns)              # each set answered at once
        sup.tick(s, 0.5 + k, s['piston'].stamp_ns, step=False)  # then 0.5 s of nothing
    assert sup.fault is Fault.STALE and sup.fault_entries == 10
    s = sets(10, received=10.0)
    assert sup.tick(s, 10.0, s['piston'].stamp_ns).stepped      # resumes, no latch


def test_faults_outside_the_window_do_not_latch():
    sup = supervisor(latch_faults=2, latch_window=0.01)
    for k in range(200):                                  # a NaN every 20 ms
        tick(sup, k, y=math.nan if k % 20 == 1 else 0.0)
    assert sup.fault is not Fault.LATCHED and sup.fault_entries == 10


def test_a_second_commander_latches_at_once():
    sup = supervisor()
    tick(sup, 0)
    events = sup.commanders(1, '/other_node')
    assert sup.fault is Fault.LATCHED and 'second commander' in events[0].text
    assert '/other_node' in sup.detail
    assert tick(sup, 1).u == 0.0


def test_a_non_finite_controller_output_is_a_fault_not_a_silent_0_V():
    params = dict(DEFAULT_PARAMS, **{'model.P_s': 1.0e300})   # overflows the law
    sup = build(params)
    sup.activate()
    out = None
    for k in range(50):
        out = tick(sup, k, y=0.01 * k, p=1e5)
        if sup.fault is Fault.CONTROLLER:
            break
    assert out.u == 0.0 and 'non-finite controller output' in sup.detail
    assert out.events[0].level == 'error'


# -- the same rules in the offline closed loop ------------------------------------
def scenario(duration=3.0):
    return load_scenario('paper_tracking', overrides={'duration': duration, 'noise': False})


def frozen_for(ms, at=3000):
    """Freeze the driver's sets for ``ms`` periods from set ``at`` on."""
    def inject(k, samples, now):
        if at <= k < at + ms:
            return {key: s._replace(stamp_ns=(at - 1) * PERIOD_NS, received=(at - 1) * 1e-3)
                    for key, s in samples.items()}, now
        return samples, now
    return inject


def test_offline_nan_burst_is_a_fault_then_the_loop_recovers():
    def nan_burst(k, samples, now):
        if 2000 <= k < 2010:
            samples = dict(samples, piston=samples['piston']._replace(value=math.nan))
        return samples, now

    traj, m = run(scenario(), inject=nan_burst)
    assert m['faults'] == 1 and not m['latched']
    assert 'non-finite measurement' in m['events'][0] and m['events'][0].startswith('2.0000 s')
    assert 'resuming' in m['events'][1]
    assert all(traj['u'][2000:2010] == 0.0)
    # 10 ms at 0 V under a 440 kg load moving at up to 1 m/s: a transient of a few
    # cm (measured 51 mm), tracking again within the second (measured 65 um)
    e1 = abs(traj['y'] - traj['y_ref'])
    assert e1[2000:].max() < 0.1 and e1[2500:].max() < 5e-4


def test_offline_stale_driver_restarts_the_observer_after_reset_after():
    traj, m = run(scenario(), inject=frozen_for(200, at=1500))   # the driver stops 0.2 s
    assert any('stale measurements' in e for e in m['events'])
    assert any('restarting the observer' in e for e in m['events'])
    assert math.isfinite(m['rms_e1_after_1s']) and not m['diverged']


def test_offline_repeated_faults_latch_and_the_run_is_failed():
    def bursts(k, samples, now):
        if k >= 1000 and k % 100 < 3:
            samples = dict(samples, p_load=samples['p_load']._replace(value=5e8))
        return samples, now

    traj, m = run(scenario(), inject=bursts)
    assert m['latched'] and m['diverged'] and m['faults'] == 5
    assert 'latched after 5 faults' in m['events'][-1]
    assert all(traj['u'][1500:] == 0.0)


@pytest.mark.parametrize('start', ['blend', 'immediate'])
def test_offline_a_restart_blends_from_where_the_piston_drifted(start):
    """Recovery: after a long fault the blended reference starts again at the piston."""
    sc = load_scenario('realistic_tracking', {'duration': 2.0, 'noise': False,
                                              'controller.reference.start': start})
    traj, m = run(sc, inject=frozen_for(200, at=1500))
    assert any('restarting the observer' in e for e in m['events'])
    # the first step after the restart (during the fault the last internals are held)
    k = next(i for i in range(1700, 1800) if traj['y_ref'][i] != traj['y_ref'][1600])
    # no jump on restart, also for the paper's start: immediate is the first start's
    assert abs(traj['y_ref'][k] - traj['y'][k]) < 1e-9 and abs(traj['v_ref'][k]) < 1e-9


@pytest.mark.parametrize('scenario_name,ms,max_e1', [
    # the valve holds the last command for 40 ms (a stamp glitch, then resuming):
    # 40.6 mm; integrated as if 0 V had been held over the whole gap: diverged
    ('paper_tracking', 40, 0.06),
    # 50 ms at the last command, 30 ms at 0 V, resumed: diverges (held before the
    # gap recovery, 85 mm; docs/robustness.md): the shortfall, until it is fixed
    pytest.param('paper_tracking', 80, 0.1, marks=pytest.mark.xfail(
        strict=True, reason='the paper rig diverges after 30-50 ms of 0 V in a resumed gap')),
    # 50 ms then stale: 0 V for 10 ms, resuming: 59.1 mm (before: diverged)
    ('paper_tracking', 60, 0.08),
    # 0.4 s: restarting, the reference blended from the piston: 60.4 mm (before:
    # the trajectory in absolute time, diverged)
    ('paper_tracking', 400, 0.08),
    ('realistic_tracking', 400, 0.005),     # 3.07 mm (before: 17.4 mm)
])
def test_a_driver_that_stops_is_ridden_through(scenario_name, ms, max_e1):
    traj, m = run(load_scenario(scenario_name, {'duration': 5.0}), inject=frozen_for(ms))
    assert m['faults'] == 1 and not m['diverged'], m['events']
    assert m['max_abs_e1_after_1s'] <= max_e1, m['max_abs_e1_after_1s']


def test_the_pressure_trip_is_a_fraction_of_the_supply_pressure():
    params = dict(DEFAULT_PARAMS, **{'limits.pressure_trip': 0.8})
    sup = build(params)
    sup.activate()
    assert tick(sup, 0, p=0.79e7).stepped
    out = tick(sup, 1, p=-0.81e7)
    assert out.u == 0.0 and sup.fault is Fault.IMPLAUSIBLE
    assert 'load_pressure = -8.1e+06 Pa beyond ±8e+06 Pa' in out.events[0].text


def test_chatter_is_named_for_a_bang_bang_command_and_never_for_control():
    from eha_control.control.supervisor import Chatter
    bang = Chatter(10.0, 1e-3)
    details = [bang.add(10.0 if (k // 3) % 2 else -10.0) for k in range(600)]
    first = next(i for i, d in enumerate(details) if d)
    assert first == 499 and '332 sign changes/s with 100 % of the commands at +-10 V' in (
        details[first]), details[first]
    smooth = Chatter(10.0, 1e-3)            # 5 Hz at the limit half the time: no chatter
    assert not any(smooth.add(max(-10.0, min(10.0, 20.0 * math.sin(2 * math.pi * 5 * k * 1e-3))))
                   for k in range(2000))
    noisy = Chatter(10.0, 1e-3)             # sign changes near 0 V: the deadband
    assert not any(noisy.add(0.1 * (-1) ** k) for k in range(2000))


def test_a_gain_far_too_high_chatters_and_the_supervisor_names_it():
    """Red team: gains.a1 = 2100 chattered at +-10 V under an OK status (refused now: a4)."""
    # the scaled command-rate limit (0.2 omega_v u_max/s) keeps a bang-bang command
    # from forming at all: unlimited, as before, the supervisor must name it
    scenario = load_scenario('paper_tracking', {'duration': 1.0, 'controller.gains.a4': 3000.0,
                                                'controller.limits.command_rate': 1000.0})
    _, metrics = run(scenario)
    assert metrics['faults'] >= 1
    assert any('chattering command' in e for e in metrics['events']), metrics['events']
    _, nominal = run(load_scenario('paper_tracking', {'duration': 1.0}))
    assert nominal['faults'] == 0


def test_a_flood_of_watchdog_events_is_logged_at_most_log_burst_a_second(monkeypatch):
    """Red team: a fault that came and went every set logged 300 lines/s."""
    import types

    from eha_control.nodes import ftdotc_node
    lines = []
    logger = types.SimpleNamespace(error=lines.append, warning=lines.append, info=lines.append)
    node = types.SimpleNamespace(get_logger=lambda: logger, _log_window=[0.0, 0, 0])
    clock = iter([10.0 + k * 1e-3 for k in range(300)] + [11.5])
    monkeypatch.setattr(ftdotc_node.time, 'monotonic', lambda: next(clock))
    for k in range(300):
        ftdotc_node.FtdotcNode._log(node, [('warning', f'watchdog: glitch {k}')])
    assert len(lines) == ftdotc_node.LOG_BURST
    ftdotc_node.FtdotcNode._log(node, [('info', 'watchdog: sound again')])
    assert lines[-2:] == ['watchdog: 280 more events in the last second not logged '
                          '(/diagnostics has the state)', 'watchdog: sound again']
