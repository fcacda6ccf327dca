# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The commissioning path on a rig the package was never tuned for, as a lab walks it.

test_bench (a 100 kg test-bench cylinder, 500 rad/s valve) whose truth is off
its data sheet (k_q x1.15, m x1.2, beta_e x0.85): plan the identification
experiment from the rig file, run it (offline, lockstep, recorded as a bag),
identify the model from the bag, then track on the true rig with the
identified model and the scaled defaults.  Each step is the CLI command the
README gives.  The targets are issue 22's: never diverges, RMS e1 after 1 s
<= 1 % of the reference amplitude, TV(u) <= 1500 V per 10 s, no worse than
PID's defaults on the same rig.
"""

import json
from pathlib import Path
import subprocess
import sys

import pytest
import yaml

TRUTH = {'k_q': 1.15, 'm': 1.2, 'beta_e': 0.85}
TRUE_RIG = [a for k, v in TRUTH.items() for a in ('--set', f'rig.model_error.{k}={v}')]
AMPLITUDE = 0.03        # m, test_bench_tracking's sine


def _eha(cwd: Path, *args) -> str:
    out = subprocess.run([sys.executable, '-m', 'eha_control', *args], cwd=cwd,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, (args, out.stderr[-3000:])
    return out.stdout


def _tracking(cwd: Path, *args) -> dict:
    out = _eha(cwd, 'simulate', '--scenario', 'test_bench_tracking', *TRUE_RIG, *args, '--json')
    return json.loads(out.strip().splitlines()[-1])


@pytest.mark.slow
def test_plan_identify_and_track_a_rig_off_its_data_sheet(tmp_path):
    _eha(tmp_path, 'identify', '--plan', 'ident.yaml', '--set', 'rig=test_bench')
    plan = yaml.safe_load((tmp_path / 'ident.yaml').read_text())
    assert plan, 'the plan is a parameter file for ftdotc_node'
    _eha(tmp_path, 'simulate', '--scenario', 'identification', '--set', 'rig=test_bench',
         *TRUE_RIG, '--params', 'ident.yaml', '--bag', 'ident_bag')
    _eha(tmp_path, 'identify', 'ident_bag', '--out', 'model.yaml', '--rig', 'test_bench')
    model = json.loads((tmp_path / 'model.json').read_text())
    sheet = yaml.safe_load((Path(__file__).resolve().parents[2] / 'config' / 'rigs'
                            / 'test_bench.yaml').read_text())['plant']
    found = {k: float(v) for k, v in _params(tmp_path / 'model.yaml').items()
             if k.startswith('model.')}
    assert found['model.k_q'] == pytest.approx(TRUTH['k_q'] * sheet['k_q'], rel=0.02), model
    assert found['model.m'] == pytest.approx(TRUTH['m'] * sheet['m'], rel=0.1)
    assert found['model.beta_e'] == pytest.approx(TRUTH['beta_e'] * sheet['beta_e'], rel=0.05)

    tuned = _tracking(tmp_path, '--params', 'model.yaml')
    pid = _tracking(tmp_path, '--params', 'model.yaml', '--controller', 'pid')
    print(f"COMMISSIONING test_bench: FT-DOTC {1e3 * tuned['rms_e1_after_1s']:.4f} mm, "
          f"TV {tuned['u_tv']:.0f} V; PID {1e3 * pid['rms_e1_after_1s']:.4f} mm")
    assert not tuned['diverged'] and tuned['finite']
    assert tuned['rms_e1_after_1s'] <= 0.01 * AMPLITUDE
    assert tuned['u_tv'] <= 1500.0 * tuned['duration'] / 10.0
    assert tuned['rms_e1_after_1s'] <= pid['rms_e1_after_1s']


def _params(path: Path) -> dict:
    """Return the flat parameters of ftdotc_node in a parameter file."""
    from eha_control.control.param_files import load_params_file
    return load_params_file(path)
