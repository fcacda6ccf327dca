# Copyright 2026 The eha_control authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The hot path compiled by mypyc is the same implementation as its source.

Compiled where mypyc is installed (this venv), interpreted elsewhere; the two
must give the same commands to the last bit, and a compiled module older than
its source must refuse to load.
"""

import importlib.util
import json
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

from eha_control.control import compiled

ROOT = Path(__file__).resolve().parents[1]

CLOSED_LOOP = '''
import json, sys
from eha_control.control import compiled
from eha_control.control.controllers import make_controller
from eha_sim.rig import Rig
from eha_sim.scenarios import load_scenario

out = {'status': compiled.status(), 'runs': {}}
for name in ('paper_tracking', 'realistic_tracking'):
    sc = load_scenario(name, {'duration': 0.5})
    ctrl = make_controller(sc.controller_params)
    rig = Rig(sc.rig, seed=sc.seed, noise=sc.noise, nominal=ctrl.model)
    us = []
    for k in range(501):
        meas = rig.measure(full_state=False)
        us.append(ctrl.step(meas).hex())
        rig.advance(float.fromhex(us[-1]), 1e-3)
    out['runs'][name] = us
print(json.dumps(out))
'''


def _closed_loop(pythonpath: Path) -> dict:
    env = {'PYTHONPATH': str(pythonpath), 'PATH': '/usr/bin:/bin', 'EHA_CONFIG_DIR': str(
        ROOT / 'config')}
    done = subprocess.run([sys.executable, '-c', CLOSED_LOOP], env=env, cwd=pythonpath,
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
