# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""The robustness box (config/robustness.yaml), its expansion and ``eha robustness``."""

import json
import math
from pathlib import Path
import subprocess
import sys

import pytest

from eha_control.control.params import ParameterError
from eha_control.control.reference import make_reference
from eha_control.studies.robustness import (Box, BoxError, builtin_rigs, corner_count,
                                            derived_rig, expand, load_box, peak_velocity,
                                            select_axes, stats, with_rigs)
from eha_sim.scenarios import load_scenario

TINY_BOX = """\
axes:
  k_q: {keys: [k_q], range: [0.7, 1.3]}
monte_carlo: {samples: 2, seed: 0, duration: 1.5}
rigs:
  paper:
    scenario: paper_noise
    target_rms_e1_after_1s: 1.0e-3
    v_max: 1.0
    references:
      sine: {}
"""


@pytest.fixture(scope='module')
def box():
    return load_box()


def test_the_box_has_the_axes_rigs_and_references_of_issue_8(box):
    assert [a.name for a in box.axes] == ['m', 'beta_e', 'k_q', 'omega_v', 'b', 'friction',
                                          'deadzone', 'bias', 'noise', 'latency']
    assert box.axis('friction').keys == ('coulomb', 'breakaway')
    assert (box.axis('b').low, box.axis('b').high) == (0.5, 3.0)
    assert box.axis('latency').corners() == [1, 2, 3, 4]
    assert box.axis('noise').corners() == [3.0]          # x1 is the nominal run
    assert (box.samples, box.seed, box.duration) == (200, 0, 10.0)
    assert set(box.rigs) == {'paper', 'realistic'}
    for rig in box.rigs.values():
        assert list(rig.references) == ['sine', 'multisine', 'trapezoid', 'stick_slip']


def test_every_reference_is_feasible_for_its_valve(box):
    for rig in box.rigs.values():
        for name, ref in rig.references.items():
            assert peak_velocity(rig.scenario, ref, box.duration) <= rig.v_max, (rig.name, name)


def test_expansion_counts_and_reproducible_sample(box):
    # per reference: nominal + 8 two-ended axes + noise x3 + latency 1..4
    per_ref = 1 + 8 * 2 + 1 + 4
    for rig in box.rigs:
        variants = expand(box, rig)
        assert corner_count(box, rig) == 4 * per_ref
        kinds = [v['kind'] for v in variants]
        assert kinds.count('nominal') == 4 and kinds.count('corner') == 4 * (per_ref - 1)
        assert kinds.count('mc') == 200
        assert len({v['name'] for v in variants}) == len(variants)
    mc = [v for v in expand(box, 'paper') if v['kind'] == 'mc']
    again = [v for v in expand(box, 'paper') if v['kind'] == 'mc']
    other = [v for v in expand(box, 'paper', seed=1) if v['kind'] == 'mc']
    assert [v['point'] for v in mc] == [v['point'] for v in again]
    assert [v['point'] for v in mc] != [v['point'] for v in other]
    for v in mc:
        for a in box.axes:
            assert a.low <= v['point'][a.name] <= a.high
        assert isinstance(v['point']['latency'], int)
    assert [v['reference'] for v in mc[:5]] == ['sine', 'multisine', 'trapezoid',
                                                'stick_slip', 'sine']
    assert len(expand(box, 'paper', samples=7)) == corner_count(box, 'paper') + 7


def test_a_perturbation_reaches_only_the_rig(box):
    base = load_scenario('paper_noise')
    model = {k: v for k, v in base.controller_params.items() if k.startswith('model.')}
    variants = {v['name']: v for v in expand(box, 'paper', samples=0)}
    for name in ('m x1.3/sine', 'deadzone x1.5/multisine', 'k_q x0.7/trapezoid'):
        sc = load_scenario('paper_noise', variants[name]['overrides'])
        assert {k: sc.controller_params[k] for k in model} == model, name
    sc = load_scenario('paper_noise', variants['m x1.3/sine']['overrides'])
    assert sc.rig.plant.m == pytest.approx(1.3 * base.rig.plant.m)
    assert sc.rig.nominal.m == base.rig.nominal.m
    sc = load_scenario('paper_noise', variants['latency 3/sine']['overrides'])
    assert sc.delay_samples == 3
    sc = load_scenario('paper_noise', variants['nominal/stick_slip']['overrides'])
    assert sc.controller_params['reference.amplitude'] == 0.005
    assert sc.rig.plant == base.rig.plant and sc.delay_samples == 0


def test_a_rig_the_box_does_not_list_gets_references_scaled_to_its_stroke_and_valve(box):
    rig_file = str(Path(load_scenario('press_heavy_tracking').rig_file))
    wider, keys = with_rigs(box, builtin_rigs() + [rig_file])
    assert keys[:len(builtin_rigs())] == builtin_rigs() and set(box.rigs) < set(wider.rigs)
    for key in keys:
        rig = wider.rigs[key]
        assert list(rig.references) == ['sine', 'multisine', 'trapezoid', 'stick_slip']
        sc = load_scenario(rig.scenario, rig.base)
        stroke = sc.rig.stroke
        for name, ref in rig.references.items():
            assert peak_velocity(rig.scenario, ref, box.duration, rig.base) <= rig.v_max, \
                (key, name)
            params = load_scenario(rig.scenario, {**rig.base, **{
                'controller.reference.' + k: v for k, v in ref.items()}}).controller_params
            reach = abs(params['reference.amplitude']) if params['reference.type'] == 'sine' \
                else 0.0
            if stroke and reach:
                assert stroke.y_min < params['reference.offset'] - reach
                assert params['reference.offset'] + reach < stroke.y_max
    # the file rig (its name already taken): the generic base with the rig set, the
    # target 1 % of its sine
    entry = wider.rigs[keys[-1]]
    assert keys[-1] == rig_file and entry == derived_rig(rig_file)
    assert entry.scenario == 'rig_tracking' and entry.base == {'rig': rig_file}
    assert entry.target == pytest.approx(0.01 * entry.references['sine']['amplitude'])
    variant = expand(Box(box.axes, {'f': entry}, 0, 0, 10.0), 'f', samples=1,
                     corners=False)[0]
    sc = load_scenario(entry.scenario, variant['overrides'])
    assert sc.rig.name == 'press_heavy'
    assert sc.controller_params['model.m'] == 8000.0           # pinned to its data sheet
    with pytest.raises(BoxError, match="--rig nosuch: not a rig of the box"):
        derived_rig('nosuch')


@pytest.mark.parametrize('text, match', [
    ('axes: [oops', 'not valid YAML'),
    (TINY_BOX.replace('keys: [k_q]', 'keys: [wobble]'), "axis 'k_q'.*'wobble'"),
    (TINY_BOX.replace('k_q: {keys', 'k_q: {gain: 2, keys'), "axis 'k_q'.*gain"),
    (TINY_BOX.replace('[0.7, 1.3]', '[1.3, 0.7]'), "axis 'k_q'.*range"),
    (TINY_BOX.replace('    v_max: 1.0\n', ''), "rig 'paper'.*v_max"),
    (TINY_BOX + 'extra: 1\n', 'extra'),
])
def test_a_bad_box_is_refused_naming_the_entry(tmp_path, text, match):
    path = tmp_path / 'box.yaml'
    path.write_text(text)
    with pytest.raises(BoxError, match=match):
        load_box(path)


def test_an_unknown_axis_is_refused_naming_it(box):
    with pytest.raises(BoxError, match="unknown axis 'mass'.*k_q"):
        select_axes(box, ['mass'])
    assert [a.name for a in select_axes(box, ['k_q', 'latency']).axes] == ['k_q', 'latency']


def test_stats_count_a_diverged_run_as_inf():
    recs = [{'diverged': False, 'rms_e1_after_1s': 1e-4},
            {'diverged': True, 'rms_e1_after_1s': 2e-4},
            {'diverged': False, 'rms_e1_after_1s': 3e-4}]
    s = stats(recs, target=2.5e-4)
    assert s['variants'] == 3 and s['diverged'] == 1 and s['over_target'] == 2
    assert math.isinf(s['worst_rms_e1_after_1s'])
    assert s['median_rms_e1_after_1s'] == 3e-4
    assert s['worst_finite_rms_e1_after_1s'] == 3e-4


def test_reference_phases():
    overrides = {'controller.reference.type': 'multisine',
                 'controller.reference.amplitudes': [0.2],
                 'controller.reference.omegas': [2.0],
                 'controller.reference.phases': [math.pi / 2]}
    jet = make_reference(load_scenario('paper_noise', overrides).controller_params).jet(0.0)
    assert jet[0] == pytest.approx(0.2) and jet[1] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ParameterError, match='reference.phases'):
        load_scenario('paper_noise', dict(overrides, **{
            'controller.reference.phases': [0.0, 1.0]}))
    with pytest.raises(ParameterError, match='reference.phases'):
        load_scenario('paper_noise', dict(overrides, **{
            'controller.reference.phases': [float('nan')]}))


def eha(*args, timeout=120):
    return subprocess.run([sys.executable, '-m', 'eha_control', 'robustness', *args],
                          capture_output=True, text=True, timeout=timeout)


def test_cli_end_to_end_on_a_tiny_box(tmp_path):
    box = tmp_path / 'box.yaml'
    box.write_text(TINY_BOX)
    out = tmp_path / 'out'
    res = eha('--box', str(box), '--rig', 'paper', '--controllers', 'pid', '--samples', '2',
              '--duration', '1.5', '--workers', '2', '--out', str(out), '--json')
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    s = doc['summary']['paper']['pid']
    for key in ('variants', 'diverged', 'worst_rms_e1_after_1s', 'median_rms_e1_after_1s'):
        assert key in s
    assert s['variants'] == 3 + 2 and s['diverged'] == 0
    assert len(doc['records']) == 5 and doc['wall_time'] > 0
    assert {r['name'] for r in doc['records']} >= {'nominal/sine', 'k_q x0.7/sine',
                                                   'k_q x1.3/sine', 'mc000/sine'}
    assert all(r['finite'] and r['rms_e1_after_1s'] > 0 for r in doc['records'])

    def strict(name):
        raise ValueError(f'not JSON: {name}')

    on_disk = json.loads((out / 'results.json').read_text(), parse_constant=strict)
    assert on_disk['summary'] == doc['summary']
    assert (out / 'robustness.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'robustness' in res.stderr          # the progress bar


@pytest.mark.parametrize('args, match', [
    (['--controllers', 'ftdotc,lqr'], "unknown controller 'lqr'; allowed: ftdotc"),
    (['--rig', 'moon'], "--rig moon: not a rig of the box, nor a rig name or file"),
    (['--axes', 'mass'], "unknown axis 'mass'"),
    (['--samples', '-1'], '--samples'),
    (['--duration', '0.5'], '--duration'),
])
def test_cli_bad_arguments_give_one_line(args, match):
    res = eha(*args)
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and match in res.stderr, res.stderr


def test_cli_refuses_an_out_it_cannot_write_before_any_run(tmp_path):
    (tmp_path / 'file').write_text('x')
    res = eha('--rig', 'paper', '--controllers', 'pid', '--samples', '2',
              '--out', str(tmp_path / 'file' / 'out'))
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert 'cannot create' in res.stderr and 'nothing was run' in res.stderr
