# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Parameter files offline give what rcl gives the node for the same file.

Each file is read three ways: ``load_params_file``, rcl itself (a node in a
child process started with ``--params-file``: its parameter overrides), and
rclpy's ``parameter_dict_from_yaml_file`` where that function answers the
same question (it puts ``/**`` first whatever the file order, rcl applies
sections in file order: a later one overrides an earlier one).
"""

import json
import math
import subprocess
import sys

import pytest
from rclpy.parameter import parameter_dict_from_yaml_file, parameter_value_to_python

from eha_control.control.param_files import load_params_file

FILES = {
    # the usual layout: shared values first, the node's own section wins
    'wildcard_first': '/**:\n  ros__parameters:\n    a: 1\n    b: 1\n    gains: {a1: 30.0}\n'
                      'ftdotc_node:\n  ros__parameters:\n    a: 2\n',
    # the other order: rcl lets the later /** win (the old loader dropped it)
    'node_first': 'ftdotc_node:\n  ros__parameters:\n    a: 2\n'
                  '/**:\n  ros__parameters:\n    a: 1\n    c: 3\n',
    # wildcards (the old loader refused /**/ftdotc_node), other nodes' sections
    'wildcards': '/**:\n  ros__parameters: {x: 1}\n'
                 '/**/ftdotc_node:\n  ros__parameters: {x: 2, y: 2}\n'
                 '/*:\n  ros__parameters: {z: 3}\n'
                 '/sim_node:\n  ros__parameters: {q: 9}\n'
                 '/eha/ftdotc_node:\n  ros__parameters: {w: 1}\n'
                 'eha:\n  ftdotc_node:\n    ros__parameters: {v: 1}\n',
    # scalars as rcl types them (PyYAML alone reads 1e5 as a string, 1_000 as 1000)
    'scalars': '/ftdotc_node:\n  ros__parameters:\n    a: 1e5\n    b: 0x10\n    c: yes\n'
               '    d: ~\n    e: "1.0"\n    f: .inf\n    g: [1e3, 2.0]\n    h: 010\n'
               '    i: 1_000\n    j: Off\n    k: 1e400\n    l: -.5\n    "m.n": 3\n'
               '    o: {p: {q: true}}\n    r: 50\n    s: -12\n',
}
RCL_PROBE = """
import json, sys
import rclpy
from rclpy.node import Node
out = {}
for path in sys.argv[1:]:
    context = rclpy.Context()
    rclpy.init(args=['--ros-args', '--params-file', path], context=context)
    node = Node('ftdotc_node', context=context,
                automatically_declare_parameters_from_overrides=True)
    values = {}
    for name in node.list_parameters([], 0).names:
        if name in ('use_sim_time', 'start_type_description_service'):
            continue
        v = node.get_parameter(name).value
        values[name] = list(v) if hasattr(v, '__len__') and not isinstance(v, str) else v
    out[path] = values
    node.destroy_node()
    rclpy.shutdown(context=context)
print(json.dumps(out))
"""


ROOT_NODE = '/ftdotc_node'    # rcl's rules at the root; the node runs in /eha (below)


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp('params')
    paths = {}
    for name, text in FILES.items():
        paths[name] = root / f'{name}.yaml'
        paths[name].write_text(text)
    return paths


@pytest.mark.ros
def test_offline_loading_gives_rcl_s_result(files, ros_env):
    out = subprocess.run([sys.executable, '-c', RCL_PROBE, *map(str, files.values())],
                         env=ros_env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    rcl = json.loads(out.stdout)
    for name, path in files.items():
        assert load_params_file(path, ROOT_NODE) == rcl[str(path)], name
    assert rcl[str(files['node_first'])] == {'a': 1, 'c': 3}
    assert rcl[str(files['wildcards'])] == {'x': 2, 'y': 2, 'z': 3}


def _rclpy_function(path, sections):
    params = parameter_dict_from_yaml_file(str(path), use_wildcard=True, target_nodes=sections)
    return {k: parameter_value_to_python(v.value) for k, v in params.items()}


def test_offline_loading_agrees_with_rclpy_s_function(files):
    assert load_params_file(files['wildcard_first'], ROOT_NODE) == _rclpy_function(
        files['wildcard_first'], ['ftdotc_node']) == {'a': 2, 'b': 1, 'gains.a1': 30.0}
    assert load_params_file(files['wildcards'], ROOT_NODE) == _rclpy_function(
        files['wildcards'], ['/**/ftdotc_node', '/*'])
    # the one difference: rclpy's function applies /** first, rcl in file order
    assert _rclpy_function(files['node_first'], ['ftdotc_node'])['a'] == 2
    assert load_params_file(files['node_first'], ROOT_NODE)['a'] == 1


def test_scalars_are_typed_as_rcl_types_them(files):
    flat = load_params_file(files['scalars'], ROOT_NODE)
    assert flat == {'a': 100000.0, 'b': 16, 'c': True, 'd': '~', 'e': '1.0', 'f': math.inf,
                    'g': [1000.0, 2.0], 'h': 8, 'i': '1_000', 'j': False, 'k': '1e400',
                    'l': -0.5, 'm.n': 3, 'o.p.q': True, 'r': 50, 's': -12}   # 50 is not octal
    assert load_params_file(files['wildcards'], node='/eha/ftdotc_node') == {
        'x': 2, 'y': 2, 'w': 1, 'v': 1}


@pytest.mark.parametrize('text, error', [
    ('ftdotc_node:\n  ros__parameters:\n    a: [1.0, 2]\n', 'elements of one type'),
    ('ftdotc_node:\n  a: 1\n', "section 'ftdotc_node/a' holds no ros__parameters"),
    ('sim_node:\n  ros__parameters: {a: 1}\n', 'no section for /ftdotc_node'),
    ('ftdotc_node:\n  ros__parameters:\n    a:\n', 'no value at line 3'),
    ('- 1\n', 'a mapping of node names'),
    ('a: [1\n', 'while parsing'),
])
def test_a_file_rcl_refuses_is_refused(tmp_path, text, error):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ValueError, match=error):
        load_params_file(path, ROOT_NODE)


@pytest.mark.parametrize('section', ['ftdotc_node', '/ftdotc_node'])
def test_a_section_rcl_would_skip_for_the_node_in_its_namespace_is_refused(tmp_path, section):
    path = tmp_path / 'gains.yaml'
    path.write_text(f'{section}:\n  ros__parameters:\n    gains: {{a1: 31.0}}\n')
    with pytest.raises(ValueError, match=f"section '{section}' is for /ftdotc_node, not "
                       "this node /eha/ftdotc_node"):
        load_params_file(path)
    assert load_params_file(path, '/' + section.strip('/')) == {'gains.a1': 31.0}


@pytest.mark.parametrize('section', ['/**/ftdotc_node', '/eha/ftdotc_node', '/**',
                                     '/*/ftdotc_node'])
def test_sections_that_reach_the_node_in_eha(tmp_path, section):
    path = tmp_path / 'gains.yaml'
    path.write_text(f'{section}:\n  ros__parameters:\n    gains: {{a1: 31.0}}\n'
                    '/rig3/ftdotc_node:\n  ros__parameters:\n    gains: {a1: 9.0}\n')
    assert load_params_file(path) == {'gains.a1': 31.0}   # another rig's section: not ours


@pytest.mark.ros
def test_ftdotc_node_refuses_a_file_rcl_would_skip(tmp_path, ros_env):
    path = tmp_path / 'gains.yaml'
    path.write_text('ftdotc_node:\n  ros__parameters:\n    gains: {a1: 31.0}\n')
    p = subprocess.run([sys.executable, '-m', 'eha_control.nodes.ftdotc_node', '--ros-args',
                        '--params-file', str(path)], env=ros_env, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2, p.stderr
    assert "section 'ftdotc_node' is for /ftdotc_node, not this node /eha/ftdotc_node" \
        in p.stderr + p.stdout
