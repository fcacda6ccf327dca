# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Every runtime import has its own rosdep key, and every key resolves on Ubuntu 24.04.

A lab installs with ``rosdep install --from-paths src``: an import without a
key in package.xml fails at run time on the lab machine only.  Keys that are
neither ROS packages nor keys of rosdep's own database are defined in
rosdep/eha_control.yaml (pip where Ubuntu has no package).
"""

import ast
from pathlib import Path
import sys
import xml.etree.ElementTree as ET

import yaml

ROOT = Path(__file__).resolve().parents[2]

# top-level import -> its rosdep key
KEYS = {
    'rclpy': 'rclpy', 'builtin_interfaces': 'builtin_interfaces',
    'sensor_msgs': 'sensor_msgs', 'std_msgs': 'std_msgs', 'diagnostic_msgs': 'diagnostic_msgs',
    'rosgraph_msgs': 'rosgraph_msgs', 'rcl_interfaces': 'rcl_interfaces',
    'lifecycle_msgs': 'lifecycle_msgs', 'control_msgs': 'control_msgs',
    'trajectory_msgs': 'trajectory_msgs',
    'ament_index_python': 'ament_index_python', 'launch': 'launch', 'launch_ros': 'launch_ros',
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib', 'lz4': 'python3-lz4',
    'zstandard': 'python3-zstandard', 'rosbags': 'python3-rosbags-pip',
    'mcap': 'python3-mcap-pip', 'dask': 'python3-dask', 'distributed': 'python3-distributed',
}
# keys of rosdep's own database (rosdistro base.yaml / python.yaml) and ROS packages
UPSTREAM = {'python3-numpy', 'python3-scipy', 'python3-yaml', 'python3-matplotlib',
            'python3-pytest', 'python3-mypy', 'python3-hypothesis', 'python3-dev'}


def _imports():
    found = {}
    for root in ('eha_control', 'eha_sim', 'launch'):
        for f in (ROOT / root).rglob('*.py'):
            for node in ast.walk(ast.parse(f.read_text())):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    top = name.split('.')[0]
                    if top not in sys.stdlib_module_names and top not in (
                            'eha_control', 'eha_sim'):
                        found.setdefault(top, f.relative_to(ROOT))
    return found


def _package_xml():
    """Return (runtime keys, every key) of package.xml."""
    tags = list(ET.parse(ROOT / 'package.xml').getroot())
    return ({e.text for e in tags if e.tag in ('depend', 'exec_depend')},
            {e.text for e in tags if e.tag.endswith('depend')})


def test_every_runtime_import_has_its_key_in_package_xml():
    runtime, _ = _package_xml()
    for module, where in _imports().items():
        assert module in KEYS, f'{where} imports {module}: give it a rosdep key (KEYS, ' \
                               'package.xml, rosdep/eha_control.yaml)'
        assert KEYS[module] in runtime, f'{where} imports {module}: package.xml lacks ' \
                                        f'<exec_depend>{KEYS[module]}</exec_depend>'


def test_every_key_that_is_not_upstream_is_defined_for_ubuntu():
    _, keys = _package_xml()
    local = yaml.safe_load((ROOT / 'rosdep' / 'eha_control.yaml').read_text())
    ros_packages = {k for k in KEYS.values() if not k.startswith('python3-')}
    for key in keys - ros_packages - UPSTREAM - {'ament_copyright', 'ament_flake8',
                                                 'ament_pep257'}:
        assert key in local, f'package.xml key {key} is neither upstream nor in ' \
                             'rosdep/eha_control.yaml'
        rule = local[key]['ubuntu']
        assert rule == [key] or rule['pip']['packages'], (key, rule)
