# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""The ``eha`` command line, run as a real process."""

import csv
import json
import subprocess
import sys

import pytest


def eha(*args, timeout=120):
    return subprocess.run([sys.executable, '-m', 'eha_control', *args], capture_output=True,
                          text=True, timeout=timeout)


def test_scenarios_lists_the_paper_scenarios():
    out = eha('scenarios')
    assert out.returncode == 0
    names = [line.split()[0] for line in out.stdout.splitlines()]
    for name in ('paper_observer', 'paper_tracking', 'paper_noise', 'realistic_tracking'):
        assert name in names


@pytest.mark.slow
def test_simulate_json_and_out_dir(tmp_path):
    out = eha('simulate', '--scenario', 'paper_tracking', '--set', 'duration=1.5',
              '--out', str(tmp_path), '--json')
    assert out.returncode == 0, out.stderr
    metrics = json.loads(out.stdout)
    for key in ('rms_e1', 'rms_e2', 'J', 'max_abs_e1_after_1s', 't_conv_e1', 't_conv_e2',
                'u_rms', 'u_max', 'u_tv', 'rmse_d2', 'rmse_d3', 'rmse_d5', 'finite'):
        assert key in metrics
    assert metrics['finite'] is True and metrics['duration'] == pytest.approx(1.5)
    with open(tmp_path / 'trajectory.csv') as f:
        rows = list(csv.reader(f))
    header = rows[0]
    for col in ('t', 'y', 'y_ref', 'v', 'v_ref', 'p_load', 'spool', 'u',
                'd2', 'd3', 'd5', 'd2_hat', 'd3_hat', 'd5_hat'):
        assert col in header
    assert len(rows) == 1 + 1501
    assert json.loads((tmp_path / 'metrics.json').read_text()) == metrics


def test_simulate_prints_a_table_by_default():
    out = eha('simulate', '--set', 'duration=0.3', '--controller', 'lemma1',
              '--set', 'mode=full_state')
    assert out.returncode == 0, out.stderr
    assert 'controller lemma1' in out.stdout and 'rms_e1' in out.stdout


@pytest.mark.parametrize('args, message', [
    (('simulate', '--set', 'controller.gains.a1=5'), 'gains.a1 = 5 violates the rule: a1 > 1/tau'),
    (('simulate', '--set', 'controller.observer.p=4'), 'observer.p = 4'),
    (('simulate', '--scenario', 'nope'), "scenario 'nope' not found"),
    (('simulate', '--set', 'duration'), 'expected KEY=VALUE'),
    (('simulate', '--set', 'controller.gains.bogus=1'), 'unknown parameter name'),
])
def test_bad_input_is_refused_with_a_clear_message(args, message):
    out = eha(*args)
    assert out.returncode == 2
    assert message in out.stderr
    assert 'Traceback' not in out.stderr


def test_simulate_prints_its_result_before_failing_on_out(tmp_path):
    """An --out that cannot be written costs one line, not the finished run."""
    out = eha('simulate', '--set', 'duration=0.05', '--out', '/proc/eha_out')
    assert out.returncode == 2
    assert 'rms_e1' in out.stdout and 'Traceback' not in out.stderr
    assert out.stderr.strip().splitlines() == [
        'eha simulate: error: --out /proc/eha_out: cannot write the run (No such file or '
        'directory); the metrics above are complete']
    (tmp_path / 'f').write_text('')
    out = eha('simulate', '--set', 'duration=0.05', '--out', str(tmp_path / 'f'), '--json')
    assert out.returncode == 2 and out.stdout == ''     # refused before it ran
    assert 'exists and is not a directory' in out.stderr
