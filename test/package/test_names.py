# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
One word per concept: the loop, the replay's pace, the launch arguments.

``loop`` (lockstep/realtime) in ``eha demo``, sim_node and the launch file;
``speed`` for replay_node's pacing.  The former ``--mode``, ``mode:=``,
``rate:=`` and ``namespace:=`` are gone (no release used them).
"""

import importlib.util
from pathlib import Path
import subprocess
import sys
import types

import pytest

from eha_control.cli import build_parser

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize('argv, loop', [([], 'lockstep'), (['--loop', 'realtime'], 'realtime')])
def test_demo_loop_option(argv, loop):
    assert build_parser().parse_args(['demo', *argv]).loop == loop


def test_the_former_names_are_gone():
    """One name per concept: no release used --mode, mode:=, rate:= or namespace:=."""
    out = subprocess.run([sys.executable, '-m', 'eha_control', 'demo', '--mode', 'realtime'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and 'unrecognized arguments: --mode' in out.stderr, out.stderr
    assert not (ROOT / 'eha_control' / 'deprecation.py').exists()
    launch = (ROOT / 'launch' / 'eha.launch.py').read_text()
    assert "'mode'" not in launch and 'deprecated' not in launch


def _node(module, env, *params, timeout=60):
    args = [sys.executable, '-m', f'eha_control.nodes.{module}', '--ros-args']
    for p in params:
        args += ['-p', p]
    out = subprocess.run(args, env=env, capture_output=True, text=True, timeout=timeout)
    return out.returncode, out.stdout + out.stderr


@pytest.mark.ros
def test_sim_node_loop_parameter_is_checked_and_the_former_name_is_gone(ros_env):
    rc, log = _node('sim_node', ros_env, 'loop:=sometimes')
    assert rc == 2, log
    assert "parameter loop = 'sometimes' violates the rule: must be 'realtime' or " \
        "'lockstep'" in log
    rc, log = _node('sim_node', ros_env, 'mode:=sometimes', 'duration:=0.01',
                    'wait_timeout:=0.0')
    assert rc == 0 and 'parameter mode is not a parameter of sim_node: ignored' in log, log


@pytest.mark.ros
def test_replay_node_speed_parameter_and_the_former_names_ignored(ros_env, tmp_path):
    from eha_control.bag.synth import synthetic_trajectory, write_trajectory_bag
    write_trajectory_bag(synthetic_trajectory(0.2, seed=4), tmp_path / 'bag')
    rc, log = _node('replay_node', ros_env, f'bag:={tmp_path / "bag"}', 'speed:=4.0',
                    'rate:=2.0', 'namespace:=/old')
    assert rc == 0, log
    assert 'at 4.0x' in log and 'schedule 0.04' in log, log
    for former in ('rate', 'namespace'):
        assert f'parameter {former} is not a parameter of replay_node: ignored' in log, log
    rc, log = _node('replay_node', ros_env, f'bag:={tmp_path / "bag"}', 'speed:=0.0')
    assert rc == 2 and 'parameter speed = 0.0 violates the rule: must be a finite number > 0' \
        in log, log


# -- the launch file, with launch and launch_ros stood in for (not on PyPI) ---------

class _Sub:
    def __init__(self, *parts):
        self.parts = parts


class _Config(_Sub):
    """LaunchConfiguration: the value of a launch argument."""


class _Expression(_Sub):
    """PythonExpression: its parts performed, joined and evaluated, as launch does."""


class _Action:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _perform(sub, values):
    if isinstance(sub, _Config):
        return values[sub.parts[0]]
    if isinstance(sub, _Expression):
        return str(eval(''.join(_perform(p, values) for p in sub.parts[0])))
    return sub


def _launch(monkeypatch, **given):
    """Return {action name: its parameters performed} for launch arguments ``given``."""
    fake = {'launch': types.ModuleType('launch'),
            'launch.actions': types.ModuleType('launch.actions'),
            'launch.conditions': types.ModuleType('launch.conditions'),
            'launch.substitutions': types.ModuleType('launch.substitutions'),
            'launch_ros': types.ModuleType('launch_ros'),
            'launch_ros.actions': types.ModuleType('launch_ros.actions'),
            'ament_index_python': types.ModuleType('ament_index_python'),
            'ament_index_python.packages': types.ModuleType('ament_index_python.packages')}
    fake['launch'].LaunchDescription = list
    for name in ('DeclareLaunchArgument', 'LogInfo'):
        setattr(fake['launch.actions'], name, type(name, (_Action,), {}))
    fake['launch.conditions'].IfCondition = _Sub
    fake['launch.substitutions'].LaunchConfiguration = _Config
    fake['launch.substitutions'].PythonExpression = _Expression
    fake['launch_ros.actions'].Node = type('Node', (_Action,), {})
    fake['launch_ros.actions'].LifecycleNode = type('LifecycleNode', (_Action,), {})
    fake['ament_index_python.packages'].get_package_share_directory = lambda _: '/share'
    for name, module in fake.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('eha_launch', ROOT / 'launch' / 'eha.launch.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    actions = module.generate_launch_description()
    values = {a.args[0]: a.kwargs.get('default_value', '') for a in actions
              if type(a).__name__ == 'DeclareLaunchArgument'}
    values.update(given)
    out = {}
    for a in actions:
        name = a.kwargs.get('name') or type(a).__name__
        cond = a.kwargs.get('condition')
        if cond is not None and _perform(cond.parts[0], values).lower() != 'true':
            continue
        params = {}
        for p in a.kwargs.get('parameters', ()):
            if isinstance(p, dict):
                params.update({k: _perform(v, values) for k, v in p.items()})
        out[name] = params if name != 'LogInfo' else a.kwargs['msg']
    return out


@pytest.mark.parametrize('given, loop', [({}, 'realtime'), ({'loop': 'lockstep'}, 'lockstep')])
def test_launch_loop_argument(given, loop, monkeypatch):
    started = _launch(monkeypatch, **given)
    assert started['sim_node']['loop'] == started['ftdotc_node']['loop'] == loop
    assert started['ftdotc_node']['use_sim_time'] == str(loop == 'lockstep')
