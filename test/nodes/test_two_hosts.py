# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The loop across two hosts: the rig in one network namespace, the controller in another.

Two network namespaces joined by a veth pair (test/netns.py) stand for the
rig computer and the controller computer: separate interfaces, addresses and
loopbacks, so DDS finds the other side and carries every sample over the link
exactly as between two machines.  Every participant loads the shipped profile
config/fastdds_udp.xml (UDPv4 only, no shared memory).

* the profile keeps samples off shared memory: on one host they appear on lo;
* lockstep across the link: ``eha demo --rig-prefix 'ip netns exec <rig>'``
  (sim_node on the rig side; recorder and controller on the other) gives the
  metrics of ``eha simulate`` to 1e-6, read back by ``eha analyze``, and the
  link's packet counters grew by at least one packet per command and three per
  measurement set;
* discovery where multicast is dropped: the two sides never meet, unless each
  names the other in ROS_STATIC_PEERS.

The realtime loop across the link is a benchmark (bench/bench_two_hosts.py):
on a loaded 2-core machine its missed periods depend on the load.  Skipped
(with the reason) where the OS refuses namespaces: not root, no ``ip``, no veth.
"""

import json
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest
import yaml

from eha_control.control.params import nest
from eha_sim.scenarios import load_scenario
from netns import ADDRESS, Refused, TwoHosts
from rosproc import Proc

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
PROFILE = ROOT / 'config' / 'fastdds_udp.xml'
PROBE = Path(__file__).resolve().parents[1] / 'ddsprobe.py'
PARITY_KEYS = ('rms_e1', 'rms_e2', 'J', 'u_max', 'u_tv', 'rmse_d2', 'rmse_d3', 'rmse_d5')
# what would steer discovery or transports away from what a test sets
DDS_VARIABLES = ('ROS_STATIC_PEERS', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOCALHOST_ONLY',
                 'ROS_DISCOVERY_SERVER', 'FASTDDS_BUILTIN_TRANSPORTS',
                 'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE',
                 'RMW_IMPLEMENTATION')


@pytest.fixture
def hosts():
    two = TwoHosts()
    try:
        two.up()
    except Refused as exc:
        pytest.skip(str(exc))
    try:
        yield two
    finally:
        two.close()
    assert not two.leftovers(), 'namespaces or links left behind'


@pytest.fixture
def udp_env(ros_env):
    env = {k: v for k, v in ros_env.items() if k not in DDS_VARIABLES}
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
    return env


def eha(prefix, env, *args, timeout=300):
    return subprocess.run([*prefix, sys.executable, '-m', 'eha_control', *args], env=env,
                          capture_output=True, text=True, timeout=timeout)


def probe(hosts, pub, sub, count, timeout, pub_env, sub_env):
    """Run a publisher on side ``pub``, a subscriber on side ``sub``; return what they say."""
    args = [sys.executable, str(PROBE)]
    subscriber = subprocess.Popen(
        [*hosts.prefix(sub), *args, 'sub', '--count', str(count), '--timeout',
         str(timeout + 15)], env=sub_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)
    try:
        published = subprocess.run(
            [*hosts.prefix(pub), *args, 'pub', '--count', str(count), '--timeout',
             str(timeout)], env=pub_env, capture_output=True, text=True, timeout=timeout + 60)
        assert published.returncode == 0, published.stderr[-2000:]
        if not json.loads(published.stdout)['matched']:
            subscriber.kill()           # nothing will come: do not wait for its timeout
        try:
            out, err = subscriber.communicate(timeout=timeout + 60)
        except subprocess.TimeoutExpired:
            subscriber.kill()           # what it said before it hung still counts
            out, err = subscriber.communicate(timeout=10)
    finally:
        if subscriber.poll() is None:
            subscriber.kill()
            subscriber.wait(10)
    answers = [line for line in out.splitlines() if line.startswith('{')]
    received = json.loads(answers[-1])['received'] if answers else 0
    return json.loads(published.stdout), received


def test_the_udp_profile_keeps_the_samples_off_shared_memory(hosts, udp_env):
    """On one host (one namespace) the profile's samples travel over lo, not shared memory."""
    count = 2000
    before = hosts.counters('ctl', 'lo')
    pub, received = probe(hosts, 'ctl', 'ctl', count, 30.0, udp_env, udp_env)
    after = hosts.counters('ctl', 'lo')
    assert pub['matched'] and pub['sent'] == count and received == count, (pub, received)
    # shared memory would leave lo with the discovery traffic only (about a hundred)
    sent_over_lo = after['tx_packets'] - before['tx_packets']
    assert sent_over_lo >= count, sent_over_lo


def params_file(path: Path, node: str, params: dict) -> Path:
    path.write_text(yaml.safe_dump({'/**/' + node: {'ros__parameters': nest(params)}},
                                   sort_keys=False))
    return path


def lockstep_across(hosts, env, out: Path, sets: dict, stale_timeout: float) -> Path:
    """
    Run eha demo's three nodes, parameter files and start order, the rig on the other side.

    The nodes are started here, not by ``eha demo --rig-prefix``, for one
    parameter that is no scenario key: the controller's watchdog.stale_timeout.
    Return the bag.
    """
    scenario = load_scenario('paper_tracking', sets)
    controller = dict(scenario.controller_params)
    bag = out / 'bag'
    metadata = {'scenario': scenario.name, 'mode': 'lockstep', 'seed': scenario.seed,
                'noise': scenario.noise, 'duration': scenario.duration,
                'rig': scenario.rig.source, 'controller_params': controller}
    files = {
        'recorder_node': params_file(out / 'recorder.yaml', 'recorder_node', {
            'bag': str(bag), 'metadata_json': json.dumps(metadata)}),
        'ftdotc_node': params_file(out / 'ftdotc_node.yaml', 'ftdotc_node', {
            **controller, 'loop': 'lockstep', 'autostart': True,
            'watchdog.stale_timeout': stale_timeout}),
        'sim_node': params_file(out / 'sim_node.yaml', 'sim_node', {
            'rig': str(scenario.rig_file), 'rig_overrides': json.dumps(scenario.rig_overrides),
            'seed': scenario.seed, 'noise': scenario.noise, 'loop': 'lockstep',
            'rate_hz': scenario.control_rate, 'duration': scenario.duration,
            'delay_samples': scenario.delay_samples,
            'nominal_model': json.dumps({k: v for k, v in controller.items()
                                         if k.startswith('model.')}),
            'wait_for_subscribers': 2}),
    }

    def start(module, side):
        return Proc([*hosts.prefix(side), sys.executable, '-m', f'eha_control.nodes.{module}',
                     '--ros-args', '--params-file', str(files[module])], env,
                    out / f'{module}.log')

    started = []
    try:
        rec = start('recorder_node', 'ctl')
        started.append(rec)
        rec.wait_for('recording', 60)
        ctl = start('ftdotc_node', 'ctl')
        started.append(ctl)
        ctl.wait_for('active', 60)
        for topic in ('valve_command', 'ftdotc_node/state'):
            rec.wait_for(f'matched /eha/{topic}', 60)     # no unrecorded start
        sim = start('sim_node', 'rig')
        started.append(sim)
        sim.p.wait(60 + 20 * scenario.duration)
        assert sim.stop() == 0, sim.log.read_text()[-2000:]
        time.sleep(0.5)                # the last commands reach the recorder
        ctl.stop()
        time.sleep(0.3)
        assert rec.stop() == 0, rec.log.read_text()[-2000:]
    finally:
        for proc in reversed(started):
            proc.stop(signal.SIGKILL)
    return bag


def test_lockstep_loop_across_two_hosts_equals_the_offline_simulation(hosts, udp_env,
                                                                      tmp_path):
    # The lockstep rig waits for each answer, but the watchdog's stale check runs
    # on the wall clock: a stall of the loaded machine longer than the default
    # 50 ms is a stale fault.  Until 21c405a the observer integrated its 0 V,
    # which the rig, that only waited, never applied (measured here under load:
    # four such faults, rms_e1 off by 6e-4 relative).  Still: the 0 V sent every
    # 12.5 ms can push the answer out of the rig's command queue and starve its
    # re-send (on one host, after a 200 ms SIGSTOP of sim_node, the loop stood
    # 38 s).  It is load, not the link.  5 s keeps the watchdog (a rig gone for
    # 5 s still faults) and the run independent of the load.
    sets = {'duration': 1.5}
    before = hosts.counters('rig')
    bag = lockstep_across(hosts, udp_env, tmp_path, sets, stale_timeout=5.0)
    after = hosts.counters('rig')
    analyzed = eha([], udp_env, 'analyze', str(bag), '--json', '--no-plots')
    assert analyzed.returncode == 0, analyzed.stderr[-3000:]
    report = json.loads(analyzed.stdout)
    offline = eha([], udp_env, 'simulate', '--scenario', 'paper_tracking',
                  '--set', 'duration=1.5', '--json')
    assert offline.returncode == 0, offline.stderr[-3000:]
    offline = json.loads(offline.stdout)
    assert report['samples'] == offline['samples'] == 1501
    for key in PARITY_KEYS:
        assert report[key] == pytest.approx(offline[key], rel=1e-6), key
    assert not report['diverged'] and report['supervision']['faults'] == 0
    assert report['timing']['measurement_period']['missed'] == 0
    # every command came in over the link, every measurement set (three topics,
    # each to the controller and to the recorder) went out over it
    rx = after['rx_packets'] - before['rx_packets']
    tx = after['tx_packets'] - before['tx_packets']
    assert rx >= report['samples'] and tx >= 3 * report['samples'], (rx, tx)
    worst = max(abs(report[k] / offline[k] - 1.0) for k in PARITY_KEYS)
    print(f'\nlockstep across the link: worst relative difference {worst:.1e}; rig side '
          f'{rx} packets in, {tx} out for {report["samples"]} samples; latency median '
          f'{report["timing"]["latency_observed"]["median"] * 1e3:.2f} ms')


def test_demo_runs_the_rig_under_its_prefix(hosts, udp_env, tmp_path):
    """``eha demo --rig-prefix 'ip netns exec <rig>'``: the loop closes across the link."""
    before = hosts.counters('rig')
    demo = eha(hosts.prefix('ctl'), udp_env, 'demo', '--scenario', 'paper_tracking',
               '--duration', '0.5', '--json', '--out', str(tmp_path / 'run'),
               '--rig-prefix', ' '.join(hosts.prefix('rig')))
    after = hosts.counters('rig')
    assert demo.returncode == 0, demo.stderr[-3000:]
    ros = json.loads(demo.stdout)
    assert ros['samples'] == 501 and ros['finite']
    assert after['rx_packets'] - before['rx_packets'] >= ros['samples']


def test_without_multicast_the_hosts_meet_only_through_static_peers(hosts, udp_env):
    hosts.block_multicast()
    wait = 8.0
    pub, received = probe(hosts, 'rig', 'ctl', 50, wait, udp_env, udp_env)
    assert not pub['matched'] and received == 0, (pub, received)   # the block is real
    peers = {side: dict(udp_env, ROS_STATIC_PEERS=ADDRESS[other])
             for side, other in (('rig', 'ctl'), ('ctl', 'rig'))}
    pub, received = probe(hosts, 'rig', 'ctl', 50, 60.0, peers['rig'], peers['ctl'])
    assert pub['matched'] and received == 50, (pub, received)
    print(f'static peers: matched after {pub["discovery_s"]:.2f} s (none within {wait:g} s '
          'without them)')


def test_demo_refuses_a_rig_prefix_it_cannot_run(tmp_path, ros_env):
    for prefix, says in (('no-such-program-eha', "'no-such-program-eha' not found"),
                         ("ip 'netns", 'No closing quotation')):
        out = eha([], ros_env, 'demo', '--duration', '0.2', '--out', str(tmp_path / 'run'),
                  '--rig-prefix', prefix, timeout=60)
        assert out.returncode == 2 and says in out.stderr, out.stderr
        assert len(out.stderr.strip().splitlines()) == 1, out.stderr
        assert not (tmp_path / 'run').exists()
