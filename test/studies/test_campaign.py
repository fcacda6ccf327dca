# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
``eha analyze DIR``: a directory of bags gives one row per bag, equal to ``eha analyze BAG``.

Three short offline runs written as bags (two scenarios, two controllers,
one nested a level down) and one file that is not a bag, analysed on the
embedded cluster: the CSV has one row per bag with the campaign's columns,
each value the single-bag analysis's, and the broken bag is a row with its
error (exit code 1), not the end of the campaign.
"""

import csv
import json
import math
import subprocess
import sys

import pytest

from eha_control import cli
from eha_control.studies.campaign import COLUMNS, find_bags, METRIC_COLUMNS
from eha_control.analysis.health import supervision
from eha_control.bag.synth import write_run_bag
from eha_control.bag.writer import typestore

RUNS = (('day1/paper_ftdotc', 'paper_tracking', 'ftdotc'),
        ('day1/paper_pid', 'paper_tracking', 'pid'),
        ('realistic_ftdotc', 'realistic_tracking', 'ftdotc'))


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    from eha_sim.scenarios import load_scenario
    from eha_sim.simulate import run

    root = tmp_path_factory.mktemp('campaign') / 'bags'
    for name, scenario, controller in RUNS:
        sc = load_scenario(scenario, {'duration': 1.5, 'controller.controller': controller})
        traj, _ = run(sc)
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        write_run_bag(traj, sc, root / name)
    (root / 'broken').mkdir()
    (root / 'broken' / 'broken.mcap').write_bytes(b'not an mcap file at all')
    return root


@pytest.fixture(scope='module')
def analysed(bags, tmp_path_factory):
    out = tmp_path_factory.mktemp('campaign_out')
    proc = subprocess.run([sys.executable, '-m', 'eha_control', 'analyze', str(bags),
                           '--workers', '2', '--out', str(out), '--json'],
                          capture_output=True, text=True, timeout=300)
    with open(out / 'campaign.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    return proc, out, rows


def _single(capsys, bag, tmp_path):
    assert cli.main(['analyze', str(bag), '--json', '--no-plots',
                     '--out', str(tmp_path / bag.name)]) == 0
    return json.loads(capsys.readouterr().out)


def test_the_bags_are_found_in_order_and_not_inside_one_another(bags):
    found = [p.relative_to(bags).as_posix() for p in find_bags(bags)]
    assert found == ['broken', 'day1/paper_ftdotc', 'day1/paper_pid', 'realistic_ftdotc']


def test_one_row_per_bag_with_the_campaign_columns(analysed):
    proc, out, rows = analysed
    assert proc.returncode == 1, proc.stderr          # one bag is unreadable
    with open(out / 'campaign.csv', newline='') as f:
        assert tuple(next(csv.reader(f))) == COLUMNS
    assert [r['run'] for r in rows] == ['broken'] + [name for name, _, _ in RUNS]
    assert 'not an MCAP file' in rows[0]['error']
    assert all(r['error'] == '' for r in rows[1:])
    doc = json.loads(proc.stdout)
    assert doc['bags'] == 4 and doc['workers'] == 2 and doc['unreadable'] == ['broken']
    assert doc['messages'] == sum(int(r['messages']) for r in rows[1:])
    assert (out / 'campaign.png').stat().st_size > 10_000
    table = (out / 'campaign.md').read_text()
    assert all(f'| {name} |' in table for name, _, _ in RUNS)


def test_every_value_equals_the_single_bag_analysis(analysed, bags, capsys, tmp_path):
    _, _, rows = analysed
    for r, (name, scenario, controller) in zip(rows[1:], RUNS):
        one = _single(capsys, bags / name, tmp_path)
        assert r['scenario'] == scenario and r['controller'] == controller == one['controller']
        for key in METRIC_COLUMNS + ('duration',):
            v = one[key]
            if isinstance(v, bool):
                assert r[key] == str(v), key
            elif v is None:
                assert r[key] == '', key
            elif isinstance(v, float) and not math.isfinite(v):
                assert math.isnan(float(r[key])) or float(r[key]) == v, key
            else:
                assert float(r[key]) == v, (name, key, r[key], v)
        assert int(r['messages']) == one['bag']['messages']
        assert int(r['faults']) == one['supervision']['faults']
        assert r['latched'] == str(one['supervision']['latched'])


def test_the_supervisor_record_reads_the_nodes_restart_count():
    ts = typestore()
    arr = ts.types['diagnostic_msgs/msg/DiagnosticArray']
    st = ts.types['diagnostic_msgs/msg/DiagnosticStatus']
    kv = ts.types['diagnostic_msgs/msg/KeyValue']
    header = ts.types['std_msgs/msg/Header']
    stamp = ts.types['builtin_interfaces/msg/Time']

    def diag(t_ns, level, fault, restarts):
        status = st(level=level, name='eha_control: /eha/ftdotc_node', message=fault.lower(),
                    hardware_id='eha', values=[kv(key='fault', value=fault),
                                               kv(key='restarts', value=str(restarts))])
        msg = arr(header=header(stamp=stamp(sec=0, nanosec=0), frame_id=''), status=[status])
        return t_ns, bytes(ts.serialize_cdr(msg, 'diagnostic_msgs/msg/DiagnosticArray'))

    rec = supervision([diag(0, 0, 'NONE', 1), diag(10, 2, 'STALE', 1), diag(20, 0, 'NONE', 2)])
    # restarts after the first start (the node's count includes it)
    assert rec['faults'] == 1 and rec['restarts'] == 1 and not rec['latched']
    assert supervision([])['restarts'] is None
