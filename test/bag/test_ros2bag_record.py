# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
A bag laid out as ``ros2 bag record -s mcap`` writes it analyses as the recorder's does.

docs/realtime.md tells a lab to record with ``ros2 bag record -s mcap --topics
... --custom-data eha_control.run=<json>`` instead of recorder_node.  This test
takes a bag written by recorder_node (a real lockstep run of ``eha demo``) and
rewrites its messages with rosbags' Writer the way rosbag2 Jazzy lays such a
bag out:

* ``custom_data`` in metadata.yaml holds only what ``--custom-data`` gave, parsed
  as ros2bag parses it (``pair.split('=')``: the value ends at the next ``=``),
  and the same map in the MCAP ``rosbag2`` metadata record (serialized_metadata);
  no ``eha_control`` MCAP record and no ``eha_control.recorder`` entry (no drop
  counts: rosbag2 does not count publication sequence gaps);
* ``offered_qos_profiles`` as rosbag2 records a publisher's offered QoS from
  discovery (history unknown, depth 0, the reliability offered, infinite
  durations), messages in receive order with their receive time as log time;
* the data file ``<bag>_0.mcap``, and one topic the analysis does not know
  (``/rosout``, as ``ros2 bag record -a`` adds it).

The run JSON is built as the guide says: the controller parameters read from
the node's own parameter file (the demo's ftdotc_node.yaml).  ``eha analyze``
and ``eha replay-observer`` must give identical figures on both bags, from
the bag directory and from the .mcap file alone (the MCAP record's copy).
"""

import json
import os
from pathlib import Path
import random
import subprocess
import sys
import time

import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import (Qos, QosDurability, QosHistory, QosLiveliness,
                                      QosReliability, QosTime)
import yaml

from eha_control import cli, contract
from eha_control.bag.reader import CUSTOM_DATA_KEY, RECORDER_STATS_KEY, RUN_METADATA_NAME
from eha_control.bag.writer import typestore
from eha_control.control.param_files import load_params_file
from eha_control.control.params import controller_part

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.ros

INFINITE = QosTime(9223372036, 854775807)     # rmw's infinite duration, as rosbag2 writes it
# best effort: what the controller's subscriptions ask; every contract publisher offers reliable
OFFERED = {'reliable': QosReliability.RELIABLE, 'best_effort': QosReliability.BEST_EFFORT}


def offered_qos(reliability: str = 'reliable') -> Qos:
    """Return a publisher's QoS as discovery reports it (no history, no depth)."""
    return Qos(QosHistory.UNKNOWN, 0, OFFERED[reliability], QosDurability.VOLATILE, INFINITE,
               INFINITE, QosLiveliness.AUTOMATIC, INFINITE, False)


def ros2bag_custom_data(args) -> dict:
    """Parse ``--custom-data KEY=VALUE ...`` as ros2bag's record verb (Jazzy) parses it."""
    key_value_pairs = [pair.split('=') for pair in args]
    return {pair[0]: pair[1] for pair in key_value_pairs}


def run_json(params_file: Path) -> str:
    """Return the guide's eha_control.run value: the node's controller parameters, compact."""
    return json.dumps({'controller_params': controller_part(load_params_file(params_file))},
                      separators=(',', ':'))


def rewrite_as_ros2bag(src: Path, dst: Path, custom_data: dict) -> None:
    """Write the messages of bag ``src`` to a new bag ``dst`` laid out as rosbag2 records."""
    ts = typestore()
    with AnyReader([src], default_typestore=ts) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        messages = sorted(((t, c.topic, bytes(raw)) for c, t, raw in reader.messages()),
                          key=lambda m: m[0])
    log_type = 'rcl_interfaces/msg/Log'
    rosout = ts.types[log_type](
        stamp=ts.types['builtin_interfaces/msg/Time'](sec=1, nanosec=0), level=20,
        name='ftdotc_node', msg='active', file='ftdotc_node.py', function='on_activate',
        line=1)
    writer = Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conns = {topic: writer.add_connection(topic, msgtype, typestore=ts,
                                          offered_qos_profiles=[offered_qos()])
             for topic, msgtype in sorted(topics.items())}
    conns['/rosout'] = writer.add_connection('/rosout', log_type, typestore=ts,
                                             offered_qos_profiles=[offered_qos()])
    for key, value in custom_data.items():
        writer.set_custom_data(key, value)
    writer.write(conns['/rosout'], messages[0][0], ts.serialize_cdr(rosout, log_type))
    for t, topic, raw in messages:
        writer.write(conns[topic], t, raw)
    writer.close()
    # rosbag2 names the first file <bag>_0.mcap
    meta_path = dst / 'metadata.yaml'
    meta = yaml.safe_load(meta_path.read_text())
    info = meta['rosbag2_bagfile_information']
    old = info['relative_file_paths'][0]
    new = f'{dst.name}_0.mcap'
    (dst / old).rename(dst / new)
    info['relative_file_paths'] = [new]
    info['files'][0]['path'] = new
    info['ros_distro'] = 'jazzy'
    meta_path.write_text(yaml.safe_dump(meta, sort_keys=False))


def _cli_json(capsys, *argv):
    capsys.readouterr()
    assert cli.main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """Return a recorder_node bag of a real lockstep demo and its ros2-bag-record twin."""
    tmp = tmp_path_factory.mktemp('ros2bag')
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(random.Random(os.getpid() ^ time.time_ns()).randint(1, 101))
    env['PYTHONPATH'] = str(ROOT) + os.pathsep + env.get('PYTHONPATH', '')
    done = subprocess.run([sys.executable, '-m', 'eha_control', 'demo', '--scenario',
                           'paper_tracking', '--duration', '1.5', '--loop', 'lockstep',
                           '--json', '--out', str(tmp / 'run')], env=env, capture_output=True,
                          text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-3000:]
    recorded = Path(json.loads(done.stdout.strip().splitlines()[-1])['bag'])
    value = run_json(tmp / 'run' / 'ftdotc_node.yaml')
    arg = f'{CUSTOM_DATA_KEY}={value}'              # one shell word: --custom-data "$arg"
    custom = ros2bag_custom_data([arg])
    assert custom == {CUSTOM_DATA_KEY: value}, 'the value must hold no "="'
    twin = tmp / 'lab_bag'
    rewrite_as_ros2bag(recorded, twin, custom)
    return recorded, twin


def test_the_twin_is_laid_out_as_rosbag2_writes_it(bags):
    from eha_control.bag import read_run
    recorded, twin = bags
    info = yaml.safe_load((twin / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert set(info['custom_data']) == {CUSTOM_DATA_KEY}
    qos = info['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles'][0]
    assert qos['history'] == 'unknown' and qos['depth'] == 0
    assert qos['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    run = read_run(twin)
    assert RUN_METADATA_NAME not in run.metadata and run.recorder == {}
    assert run.info.counts['/rosout'] == 1
    original = read_run(recorded)
    assert RECORDER_STATS_KEY in original.bag_metadata['rosbag2_bagfile_information'][
        'custom_data']
    for topic in (contract.PISTON, contract.VALVE_COMMAND, contract.CONTROLLER_STATE):
        assert len(run.topic(topic)) == len(original.topic(topic)) > 1000
    # the controller parameters the replay needs, from the node's parameter file
    assert run.metadata['controller_params'] == original.metadata['controller_params']


@pytest.mark.parametrize('form', ['directory', 'mcap file'])
def test_analyze_and_replay_observer_give_identical_figures(bags, form, capsys):
    recorded, twin = bags
    target = twin if form == 'directory' else next(twin.glob('*.mcap'))
    a = _cli_json(capsys, 'analyze', str(recorded), '--json', '--no-plots')
    b = _cli_json(capsys, 'analyze', str(target), '--json', '--no-plots')
    not_metrics = ('timing', 'bag', 'parameters', 'observer', 'supervision', 'report', 'plots')
    metric_keys = [k for k in a if k not in not_metrics]
    assert 'rms_e1_after_1s' in metric_keys and a['samples'] > 1000
    assert {k: b[k] for k in metric_keys} == {k: a[k] for k in metric_keys}
    assert b['controller'] == a['controller'] == 'ftdotc'
    assert b['observer'] == a['observer'] and b['supervision'] == a['supervision']
    # loop timing identical; the drop count is the recorder's own, absent from rosbag2's bag
    assert 'recorder' in a['timing'] and 'recorder' not in b['timing']
    a['timing'].pop('recorder')
    assert b['timing'] == a['timing']

    ra = _cli_json(capsys, 'replay-observer', str(recorded), '--json')
    rb = _cli_json(capsys, 'replay-observer', str(target), '--json')
    assert ra['samples'] == rb['samples'] > 1000
    assert rb['estimates'] == ra['estimates']
    # and the re-run is the node's own observer (the parameters were found)
    assert ra['estimates']['d2_hat']['max_abs_diff_vs_recorded'] <= 1e-9 * max(
        1.0, ra['estimates']['d2_hat']['rms_recorded'])


def test_record_qos_overrides_cover_the_contract_as_ros2bag_reads_them():
    """config/record_qos.yaml: every contract topic, reliable, as deep as recorder_node."""
    from rclpy.qos import (QoSDurabilityPolicy, QoSHistoryPolicy, QoSLivelinessPolicy,
                           QoSProfile, QoSReliabilityPolicy)

    from eha_control.bag.align import REQUIRED
    from eha_control.nodes.recorder_node import TOPICS
    # ros2bag's interpret_dict_as_qos_profile (Jazzy): short names, no other keys
    policies = {'history': QoSHistoryPolicy.get_from_short_key,
                'reliability': QoSReliabilityPolicy.get_from_short_key,
                'durability': QoSDurabilityPolicy.get_from_short_key,
                'liveliness': QoSLivelinessPolicy.get_from_short_key}
    overrides = yaml.safe_load((ROOT / 'config' / 'record_qos.yaml').read_text())
    profiles = {}
    for topic, profile in overrides.items():
        assert set(profile) <= set(policies) | {'depth'}, (topic, profile)
        profiles[topic] = QoSProfile(**{k: policies[k](v) if k in policies else v
                                        for k, v in profile.items()})
    wanted = {contract.topic(contract.DEFAULT_NAMESPACE, name) for name, _ in TOPICS}
    assert set(profiles) == wanted
    for name in REQUIRED:
        p = profiles[contract.topic(contract.DEFAULT_NAMESPACE, name)]
        assert p.depth >= 1000 and p.history == QoSHistoryPolicy.KEEP_LAST
    assert all(p.reliability == QoSReliabilityPolicy.RELIABLE for p in profiles.values())
