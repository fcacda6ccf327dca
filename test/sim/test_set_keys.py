# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""Every ``--set`` key that matches nothing is refused, naming the nearest valid key."""

import subprocess
import sys

import pytest

from eha_sim.scenarios import load_scenario


@pytest.mark.parametrize('key, value, message', [
    ('durration', 1.0, "--set durration: unknown scenario key 'durration' (did you mean "
                       'duration?'),
    ('open_loop.omeg', 1.0, "unknown scenario key 'open_loop.omeg' (did you mean "
                            'open_loop.omega?'),
    ('controller.gains.a10', 30.0, 'parameter gains.a10 = 30.0 violates the rule: unknown '
                                   'parameter name (did you mean gains.a1?)'),
    ('controller.loop', 'lockstep', 'a setting of the ftdotc_node process'),
    ('rig.friction.colomb', 800, "--set: unknown rig key 'rig.friction.colomb' (did you mean "
                                 'rig.friction.coulomb?'),
    ('rig_overrides.friction.colomb', 800, "--set: unknown rig key 'rig.friction.colomb'"),
    ('rig.noise.power.yy', 1.0, 'did you mean rig.noise.power.y?'),
    ('rig.plant.m.x', 1.0, 'rig.plant.m is a value, not a section'),
    ('rig.friction', 5, "--set: rig key 'rig.friction' is a section (breakaway, coulomb, "),
    ('rig.model_error.mm', 1.2, '--set: model_error.mm: unknown plant parameters or rig '
                                'effects'),
])
def test_a_set_key_that_matches_nothing_is_refused(key, value, message):
    with pytest.raises(ValueError) as err:
        load_scenario('paper_tracking', {key: value, 'duration': 0.1})
    assert message in str(err.value)


def test_a_set_key_that_matches_something_runs():
    sc = load_scenario('realistic_tracking', {'rig.friction.coulomb': 800, 'rig.stroke': None,
                                              'rig.model_error.m': 1.2,
                                              'controller.watchdog.stale_timeout': 0.02})
    assert sc.rig.friction.coulomb == 800 and sc.rig.stroke is None
    assert sc.controller_params['watchdog.stale_timeout'] == 0.02


def test_the_cli_refuses_in_one_line_with_exit_2():
    out = subprocess.run([sys.executable, '-m', 'eha_control', 'simulate', '--set',
                          'rig.friction.colomb=800'], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 2 and out.stdout == ''
    assert out.stderr.strip().splitlines() == [
        "eha simulate: error: --set: unknown rig key 'rig.friction.colomb' (did you mean "
        'rig.friction.coulomb? known keys of rig.friction: breakaway, coulomb, v_smooth, '
        'v_stribeck)']
