# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The hot path compiled by mypyc is the same implementation as its source.

Compiled where mypyc is installed (this venv), interpreted elsewhere; the two
must give the same commands to the last bit, the whole offline loop (rig,
supervisor, logging) the same arrays and metrics, and a compiled module older
than its source must refuse to load.
"""

import importlib.util
import json
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

from eha_control.control import compiled

ROOT = Path(__file__).resolve().parents[2]

CLOSED_LOOP = '''
import json, sys
from eha_control.control import compiled
from eha_control.control.controllers import make_controller
from eha_control.control.params import settings_of
from eha_sim.rig import Rig
from eha_sim.scenarios import load_scenario

out = {'status': compiled.status(), 'runs': {}, 'studies': {}}
for name in ('paper_tracking', 'realistic_tracking'):
    sc = load_scenario(name, {'duration': 0.5})
    ctrl = make_controller(settings_of(sc.controller_params))
    rig = Rig(sc.rig, seed=sc.seed, noise=sc.noise, nominal=ctrl.model)
    us = []
    for k in range(501):
        meas = rig.measure(full_state=False)
        us.append(ctrl.step(meas).hex())
        rig.advance(float.fromhex(us[-1]), 1e-3)
    out['runs'][name] = us
# the whole offline loop: every logged array (compute_time is a clock) and the metrics
from eha_sim.simulate import run
for name, overrides in STUDIES:
    traj, metrics = run(load_scenario(name, dict(overrides, duration=0.5)))
    out['studies'][f'{name} {sorted(overrides)}'] = {
        'arrays': {k: [v.hex() for v in traj[k].tolist()] for k in traj.names
                   if k != 'compute_time'},
        'metrics': metrics, 'metrics_json': json.dumps(metrics, sort_keys=True)}
print(json.dumps(out))
'''

# scenarios that take each branch of the loop and the rig: noise, the relief's
# fine sub-steps (a stroke end and a stiff gain), jitter, delay, stalls (events)
STUDIES = [
    ('paper_tracking', {}),
    ('realistic_tracking', {'jitter': {'typical': 5e-4, 'spread': 3e-4, 'spike': 4e-3,
                                       'spike_every': 0.2}}),
    ('realistic_tracking', {'delay_samples': 2, 'controller.controller': 'pid'}),
    ('paper_tracking', {'stalls': {'every': 0.2, 'hold': 0.02}}),
    ('paper_tracking', {'controller.gains.a1': 200, 'rig.stroke': {
        'y_min': -0.05, 'y_max': 0.05, 'stiffness': 1e7, 'damping': 1e4}}),
]


def _closed_loop(pythonpath: Path) -> dict:
    env = {'PYTHONPATH': str(pythonpath), 'PATH': '/usr/bin:/bin', 'EHA_CONFIG_DIR': str(
        ROOT / 'config')}
    done = subprocess.run([sys.executable, '-c', f'STUDIES = {STUDIES!r}\n{CLOSED_LOOP}'],
                          env=env, cwd=pythonpath,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout)


@pytest.mark.skipif(importlib.util.find_spec('mypyc') is None,
                    reason='mypyc not installed: the hot path runs interpreted')
def test_the_hot_path_is_compiled_where_mypyc_is_installed():
    assert compiled.status().startswith('compiled'), compiled.status()
    assert set(compiled.extensions()) == set(compiled.HOT_PATH)
    assert compiled.stale() == []


@pytest.mark.skipif(not compiled.extensions(), reason='the hot path is not compiled here')
def test_compiled_and_interpreted_give_the_same_commands_to_the_bit(tmp_path):
    # the same sources without their extensions run interpreted
    for package in ('eha_control', 'eha_sim'):
        shutil.copytree(ROOT / package, tmp_path / package,
                        ignore=shutil.ignore_patterns('*.so', '__pycache__'))
    interpreted = _closed_loop(tmp_path)
    native = _closed_loop(ROOT)
    assert interpreted['status'].startswith('interpreted')
    assert native['status'].startswith('compiled')
    for name, us in native['runs'].items():
        assert len(us) == 501 and len(set(us)) > 100     # the loop moved the valve
        assert us == interpreted['runs'][name], name
    assert len(native['studies']) == len(STUDIES)
    for name, study in native['studies'].items():
        arrays = study['arrays']
        assert len(arrays['y']) == 501 and len(set(arrays['y'])) > 100, name   # it moved
        for column, values in arrays.items():
            assert values == interpreted['studies'][name]['arrays'][column], (name, column)
        assert study['metrics_json'] == interpreted['studies'][name]['metrics_json'], name
    # the branches were taken: events (stalls) and domain events (the relief)
    assert any(s['metrics']['events'] for s in native['studies'].values())
    assert any(s['metrics']['domain_events'] for s in native['studies'].values())


def test_a_compiled_module_older_than_its_source_is_refused(monkeypatch):
    law = 'eha_control.control.law'
    monkeypatch.setattr(compiled, 'extensions', lambda root=compiled.TOP: {
        law: compiled.HERE / 'law.so'})
    monkeypatch.setattr(compiled, 'built_digests', lambda: {law: '0' * 64})
    with pytest.raises(ImportError, match=r'compiled eha_control\.control\.law no longer '
                       r'match.*scripts/setup\.sh'):
        compiled.check()
    monkeypatch.setattr(compiled, 'built_digests', lambda: {
        law: compiled.digest(compiled.source(law))})
    compiled.check()            # the source it was built from: accepted
