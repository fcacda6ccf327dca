# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""Parameter validation: the tuning rules (36) and the FTDO's conditions refuse bad sets."""

import importlib.util
from pathlib import Path

import pytest

from eha_control.control.controllers import make_controller
from eha_control.control.param_files import load_params_file
from eha_control.control.params import DEFAULT_PARAMS, NODE_PARAMS, ParameterError, settings_of

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'ftdotc.yaml'


@pytest.mark.parametrize('name, value, rule', [
    ('gains.a1', 20.0, 'a1 > 1/tau = 20'),             # a1 <= 1/tau
    ('gains.a1', 19.0, 'a1 > 1/tau = 20'),
    ('gains.a2', 15.4, 'a2 > 1/tau - b/m = 15.4545'),  # a2 <= 1/tau - b/m
    ('gains.a3', 0.0, 'a3 > 0'),
    ('gains.a5', -2.0, 'a5 > 0'),          # -1 is FROM_MODEL
    ('gains.tau', 0.0, 'tau > 0'),
    ('gains.theta2', 0.0, 'Theta_bar_i'),
    ('observer.p', 4, 'positive odd integers'),
    ('observer.q', 2, 'positive odd integers'),
    ('observer.q', 5, 'q must be < p = 5'),             # p <= q
    ('observer.q', 7, 'q must be < p = 5'),
    ('observer.beta3', -2.0, 'beta > 0'),
    ('observer.lambda2', 0.0, 'class K'),
    ('observer.kappa2', 1000.0, 'kappa * dt < 1'),
    ('observer.filter_omega', 4000.0, 'Nyquist'),
    ('model.m', float('nan'), 'must be finite'),
    ('reference.amplitude', float('nan'), 'must be finite'),
    ('gains.a3', float('inf'), 'must be finite'),
    ('u_max', 0.0, 'must be in (0, 1000] V'),
    ('u_max', 1e300, 'must be in (0, 1000] V'),
    ('controller', 'pid9', 'must be one of'),
])
def test_invalid_parameters_are_refused_with_name_value_and_rule(name, value, rule):
    params = dict(DEFAULT_PARAMS)
    params[name] = value
    if name == 'observer.lambda2':
        params['observer.kappa2'] = 0.0      # both zero: not class K
    with pytest.raises(ParameterError) as info:
        make_controller(settings_of(params))
    err = info.value
    assert err.name == name
    assert rule in str(err)
    assert repr(value) in str(err) or str(value) in str(err)


def test_unknown_parameter_names_are_refused():
    with pytest.raises(ParameterError, match='unknown parameter name'):
        make_controller(settings_of({'gains.a7': 1.0}))


def test_boolean_is_not_a_gain():
    with pytest.raises(ParameterError, match='must be a number'):
        make_controller(settings_of({'gains.a3': True}))


def _generator():
    """tools/write_ftdotc_yaml.py as a module (tools/ is not a package)."""
    path = CONFIG.parent.parent / 'tools' / 'write_ftdotc_yaml.py'
    module_spec = importlib.util.spec_from_file_location('write_ftdotc_yaml', path)
    module = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(module)
    return module


def test_the_default_set_is_valid_and_equals_config_ftdotc_yaml():
    make_controller(settings_of())
    assert load_params_file(CONFIG) == {**DEFAULT_PARAMS, **NODE_PARAMS}


def test_config_and_docs_are_generated_from_the_spec():
    tool = _generator()
    assert CONFIG.read_text() == tool.render_yaml(), (
        'config/ftdotc.yaml is stale: run tools/write_ftdotc_yaml.py')
    docs = tool.DOCS_PATH.read_text()
    assert docs == tool.render_docs(docs), (
        'the table in docs/parameters.md is stale: run tools/write_ftdotc_yaml.py')
    assert '| `gains.a1` | float | `-1.0` | 1/s | live | a1 > 1/tau = 20 (36); must be <= 2 ' \
        'omega_h' in docs
