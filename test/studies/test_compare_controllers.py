# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""``eha compare-controllers`` end to end on a small comparison, and the claim check."""

import json
import math
import subprocess
import sys

import pytest

from eha_control.studies.compare_controllers import claim, variants
from eha_sim.scenarios import load_scenario
from eha_sim.simulate import run


@pytest.fixture(scope='module')
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp('cc')
    proc = subprocess.run(
        [sys.executable, '-m', 'eha_control', 'compare-controllers',
         '--scenarios', 'paper_tracking', '--controllers', 'ofcdr', 'ftdotc',
         '--variants', 'nominal', 'noise', '--seeds', '2', '--duration', '2',
         '--workers', '2', '--out', str(out)],
        capture_output=True, text=True, timeout=180)
    doc = json.loads((out / 'comparison.json').read_text()) if proc.returncode == 0 else None
    return proc, out, doc


def _agg(doc, variant, controller):
    (row,) = [a for a in doc['aggregate'] if a['variant'] == variant
              and a['controller'] == controller]
    return row


def test_writes_table_json_and_plots(small):
    proc, out, doc = small
    assert proc.returncode == 0, proc.stderr
    md = (out / 'comparison.md').read_text()
    assert proc.stdout.strip() == md.strip()
    for head in ('## paper_tracking / nominal', '## paper_tracking / noise',
                 "## The paper's claim", '| J | RMS e1 [mm] |', 'TV(u) [V]'):
        assert head in md
    # one run per controller and noise-free variant, one per seed with noise
    assert len(doc['runs']) == 2 + 2 * 2
    assert {r['seed'] for r in doc['runs'] if r['variant'] == 'noise'} == {1, 2}
    for variant in ('nominal', 'noise'):
        png = out / f'paper_tracking__{variant}.png'
        data = png.read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 20000
    assert 'compare-controllers [' in proc.stderr     # the progress bar


def test_numbers_come_from_real_runs(small):
    _, _, doc = small
    sc = load_scenario('paper_tracking', {'duration': 2.0, 'noise': False, 'seed': 1})
    _, direct = run(sc, controller='ftdotc')
    row = _agg(doc, 'nominal', 'ftdotc')
    assert row['n'] == 1
    for key in ('J', 'rms_e1', 'rms_e2', 'u_tv', 'u_max', 't_conv_e1'):
        assert row[key]['mean'] == pytest.approx(direct[key], rel=1e-12)
    noisy = _agg(doc, 'noise', 'ofcdr')
    assert noisy['n'] == 2 and noisy['u_tv']['sd'] > 0.0
    # noise makes the command rougher than without
    assert noisy['u_tv']['mean'] > _agg(doc, 'nominal', 'ofcdr')['u_tv']['mean']


def test_table_orders_by_tracking_error(small):
    _, out, doc = small
    md = (out / 'comparison.md').read_text()
    section = md.split('## paper_tracking / nominal')[1].split('##')[0]
    rows = [line.split('|')[1].strip() for line in section.splitlines()
            if line.startswith('| ') and not line.startswith('| controller')]
    by_error = sorted(('ftdotc', 'ofcdr'),
                      key=lambda c: _agg(doc, 'nominal', c)['rms_e1_after_1s']['mean'])
    assert rows == by_error
    # measured: ftdotc 0.15 mm against ofcdr 0.95 mm (2 s)
    assert rows == ['ftdotc', 'ofcdr']


def test_claim_is_computed_from_the_table(small):
    _, _, doc = small
    c = doc['claim']
    j_f = _agg(doc, 'nominal', 'ftdotc')['J']['mean']
    j_o = _agg(doc, 'nominal', 'ofcdr')['J']['mean']
    assert c['J_reduction'] == pytest.approx(1.0 - j_f / j_o)
    assert c['holds'] == (c['J_reduction'] >= 0.3 and c['faster_convergence'])
    assert ('DOES NOT HOLD' in c['text']) == (not c['holds'])


def _stats(j, t1, t2, after=1e-4):
    one = {'mean': 0.0, 'sd': 0.0, 'min': 0.0, 'max': 0.0}
    return {'J': dict(one, mean=j), 't_conv_e1': dict(one, mean=t1),
            't_conv_e2': dict(one, mean=t2), 'rms_e1_after_1s': dict(one, mean=after),
            'max_abs_e1_after_1s': dict(one, mean=after)}


def test_claim_logic_can_hold_and_fail():
    key = ('paper_tracking', 'nominal')
    ok = {key + ('ftdotc',): _stats(0.02, 0.1, 0.2), key + ('ofcdr',): _stats(0.05, 0.3, 0.4)}
    assert claim(ok)['holds'] is True
    slow = dict(ok)
    slow[key + ('ftdotc',)] = _stats(0.02, 0.5, 0.2)
    assert claim(slow)['holds'] is False
    close = dict(ok)
    close[key + ('ftdotc',)] = _stats(0.04, 0.1, 0.2)   # only 20 % lower
    assert claim(close)['holds'] is False
    never = dict(ok)
    never[key + ('ftdotc',)] = _stats(0.02, math.inf, 0.2)
    assert claim(never)['holds'] is False
    assert claim({key + ('ftdotc',): _stats(0.02, 0.1, 0.2)}) is None


def test_variants_change_the_plant_not_the_controller():
    names = dict(variants('paper_tracking'))
    assert len(names) == 11
    nominal = load_scenario('paper_tracking', names['nominal'])
    heavy = load_scenario('paper_tracking', names['m+20%'])
    assert heavy.rig.plant.m == pytest.approx(1.2 * nominal.rig.plant.m)
    assert heavy.controller_params['model.m'] == nominal.controller_params['model.m']
    wide = load_scenario('paper_tracking', names['deadzone+50%'])
    assert wide.rig.valve.deadzone_pos == pytest.approx(1.5 * nominal.rig.valve.deadzone_pos)
    assert (wide.controller_params['model.deadzone_pos']
            == nominal.controller_params['model.deadzone_pos'])
    rough = load_scenario('paper_tracking', names['friction-20%'])
    assert rough.rig.friction.coulomb == pytest.approx(0.8 * nominal.rig.friction.coulomb)
    assert load_scenario('paper_tracking', names['noise']).noise is True
