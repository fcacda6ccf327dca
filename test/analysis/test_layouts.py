# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The PlotJuggler and Foxglove layouts in config/ name only what the contract has.

Every series they plot is derived here from eha_control/contract.py (topics,
message types, joint names, the controller state's fields, the diagnostics
values) in the default namespace, in each tool's own naming: PlotJuggler's ROS 2
parsers (``<topic>/<joint>/position``, ``<topic>/fluid_pressure``,
``/diagnostics/<hardware_id>/<name>/<key>``) and Foxglove message paths
(``<topic>.position[i]``, the state's field i in CONTROLLER_STATE_FIELDS order).
Both must show the signals a lab looks at first.
"""

import json
from pathlib import Path
import xml.etree.ElementTree as ET

import pytest

from eha_control import contract

CONFIG = Path(__file__).resolve().parents[2] / 'config'
NS = contract.DEFAULT_NAMESPACE
STATE = contract.topic(NS, contract.CONTROLLER_STATE)
STATUS_NAME = 'eha_control: ' + contract.topic(NS, contract.CONTROLLER_NODE)
# what a lab looks at first: position and reference, e1, P_L, spool, u and every state field
REQUIRED = ({'piston', 'y_ref', 'e1', 'load_pressure', 'spool', 'valve_command'}
            | set(contract.CONTROLLER_STATE_FIELDS))


def _joint_topics():
    """Return {absolute topic: (joint names, JointState array)} of the contract."""
    out = {contract.topic(NS, t): ((joint,), 'position')
           for t, typ, joint in contract.MEASUREMENT_TOPICS if typ == contract.JOINT_STATE}
    joint, array = contract.COMMAND_JOINT
    out[contract.topic(NS, contract.VALVE_COMMAND)] = ((joint,), array)
    out[STATE] = (contract.CONTROLLER_STATE_FIELDS, 'position')
    out[contract.topic(NS, contract.SIM_TRUTH)] = (contract.SIM_TRUTH_FIELDS, 'position')
    return out


def _pressure_topics():
    names = [t for t, typ, _ in contract.MEASUREMENT_TOPICS if typ == contract.FLUID_PRESSURE]
    names += [t for t, _ in contract.OPTIONAL_PRESSURES]
    return {contract.topic(NS, t): t for t in names}


def plotjuggler_series():
    """Return {PlotJuggler series name: signal} of everything the contract publishes."""
    out = {}
    for topic, (joints, array) in _joint_topics().items():
        for j in joints:
            out[f'{topic}/{j}/{array}'] = j if topic == STATE else topic.rsplit('/', 1)[1]
    for topic, name in _pressure_topics().items():
        out[f'{topic}/fluid_pressure'] = name
    for key in contract.DIAGNOSTIC_KEYS:
        out[f'{contract.DIAGNOSTICS}/{contract.DIAGNOSTICS_HARDWARE_ID}/{STATUS_NAME}/'
            f'{key}'] = 'diagnostics'
    return out


def foxglove_paths():
    """Return {Foxglove message path: signal} of everything the contract publishes."""
    out = {}
    for topic, (joints, array) in _joint_topics().items():
        for i, j in enumerate(joints):
            out[f'{topic}.{array}[{i}]'] = j if topic == STATE else topic.rsplit('/', 1)[1]
    for topic, name in _pressure_topics().items():
        out[f'{topic}.fluid_pressure'] = name
    out[f'{contract.DIAGNOSTICS}.status[:]{{name=="{STATUS_NAME}"}}.level'] = 'diagnostics'
    return out


def test_plotjuggler_layout_names_only_contract_series():
    root = ET.parse(CONFIG / 'plotjuggler.xml').getroot()
    curves = [c.get('name') for c in root.iter('curve')]
    known = plotjuggler_series()
    unknown = [c for c in curves if c not in known]
    assert curves and not unknown, unknown
    shown = {known[c] for c in curves}
    assert REQUIRED | {'diagnostics'} <= shown, REQUIRED - shown
    for splitter in root.iter('DockSplitter'):     # PlotJuggler needs count = its children
        assert int(splitter.get('count')) == len(list(splitter))
        assert len(splitter.get('sizes').split(';')) == len(list(splitter))


def test_foxglove_layout_names_only_contract_paths():
    layout = json.loads((CONFIG / 'foxglove.json').read_text())
    config = layout['configById']
    paths = [(p['value'], p.get('label')) for panel in config.values()
             for p in panel.get('paths', ())]
    known = foxglove_paths()
    unknown = [v for v, _ in paths if v not in known]
    assert paths and not unknown, unknown
    for value, label in paths:          # a state index is the field its label says
        if value.startswith(STATE + '.'):
            assert known[value] == label, (value, label)
    shown = {known[v] for v, _ in paths}
    assert REQUIRED | {'diagnostics'} <= shown, REQUIRED - shown
    for panel_id, panel in config.items():
        if 'topicToRender' in panel:
            assert panel['topicToRender'] == contract.DIAGNOSTICS, panel_id
        if panel.get('selectedName'):
            assert panel['selectedName'] == STATUS_NAME
            assert panel['selectedHardwareId'] == contract.DIAGNOSTICS_HARDWARE_ID


def _panel_ids(node):
    if isinstance(node, str):
        return [node]
    return _panel_ids(node['first']) + _panel_ids(node['second'])


def test_foxglove_layout_tree_refers_to_its_panels():
    layout = json.loads((CONFIG / 'foxglove.json').read_text())
    config = layout['configById']
    ids = _panel_ids(layout['layout'])
    for tab_id in [i for i in ids if i.startswith('Tab!')]:
        for tab in config[tab_id]['tabs']:
            ids += _panel_ids(tab['layout'])
    assert set(ids) == set(config), set(config) ^ set(ids)   # every panel placed, none missing


@pytest.mark.parametrize('bad', ['/eha/piston/piston/velocity',
                                 '/eha/ftdotc_node/state/e3/position'])
def test_a_series_outside_the_contract_is_caught(bad):
    assert bad not in plotjuggler_series()
