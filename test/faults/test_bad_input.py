# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Bad input a careless user gives: parameter files, node parameters, command lines.

Each with the exit code and the one line it must print: never a traceback,
never a run on defaults.
"""

import random
import subprocess
import sys
import time

import pytest

from rosproc import node_args

pytestmark = pytest.mark.ros


BAD_NODE_PARAMS = [
    # (node module, parameters, the line it must log)
    ('ftdotc_node', ('gains.a3:=.inf',), 'gains.a3 = inf violates the rule: must be finite'),
    ('ftdotc_node', ('observer.beta2:=.nan',), 'observer.beta2 = nan violates the rule'),
    ('ftdotc_node', ('reference.amplitude:=.nan',),
     'reference.amplitude = nan violates the rule: must be finite'),
    ('ftdotc_node', ('watchdog.max_stamp_jump:=0.5',), 'watchdog.max_stamp_jump = 0.5'),
    # used before configure (tracebacks from rclpy's timer and topic-name checks)
    ('ftdotc_node', ('diagnostics_rate:=-1',),
     'parameter diagnostics_rate = -1 violates the rule: must be a finite number > 0'),
    ('ftdotc_node', ('watchdog.latch_faults:=-1',),
     'parameter watchdog.latch_faults = -1 violates the rule: must be an integer >= 0'),
    ('ftdotc_node', ('watchdog.latch_window:=0.0',),
     'parameter watchdog.latch_window = 0.0 violates the rule: must be a finite number > 0'),
    # red team: no watchdog, an absurd command range, the command on a measurement topic
    ('ftdotc_node', ('watchdog.stale_timeout:=1e9',),
     'watchdog.stale_timeout = 1000000000.0 violates the rule: must be in (0, 10] s'),
    ('ftdotc_node', ('u_max:=1e300',), 'u_max = 1e+300 violates the rule: must be in (0, 1000]'),
    ('ftdotc_node', ('io.command.topic:=/eha/piston',),
     "io.command.topic = '/eha/piston' violates the rule: must not be a measurement topic"),
    ('sim_node', ('command_timeout:=.nan',), 'command_timeout = nan violates the rule'),
    ('sim_node', ('command_timeout:=-1.0',),
     'command_timeout = -1.0 violates the rule: must be a finite number > 0'),
    ('sim_node', ('rate_hz:=.inf',), 'rate_hz = inf violates the rule: must be finite'),
    ('sim_node', ('resend_period:=.nan',), 'resend_period = nan violates the rule'),
    ('sim_node', ('duration:=-5.0',), 'duration = -5.0 violates the rule: must be >= 0'),
    ('sim_node', ('rig_overrides:=[1]',), 'rig_overrides = [1] violates the rule'),
]


# (file content, the line ftdotc_node must log): a file that sets nothing for
# the node would start it on the default gains without a word
BAD_PARAMS_FILES = [
    (b'', 'no section for /eha/ftdotc_node'),
    (b'5\n', 'a parameter file is a mapping of node names'),
    (bytes(range(128, 256)), 'not a YAML parameter file'),
    (b'/eha/ftdotc_nod:\n  ros__parameters:\n    u_max: 5.0\n', 'no section for /eha/ftdotc_node'),
    (None, 'cannot be read (No such file or directory)'),
]


@pytest.mark.parametrize('content,text', BAD_PARAMS_FILES,
                         ids=['empty', 'scalar', 'binary', 'misnamed', 'missing'])
def test_a_params_file_that_sets_nothing_for_the_node_refuses_to_start(
        content, text, tmp_path, ros_env):
    path = tmp_path / 'params.yaml'
    if content is not None:
        path.write_bytes(content)
    out = subprocess.run([*node_args('ftdotc_node'), '--params-file', str(path)], env=ros_env,
                         capture_output=True, text=True, timeout=60)
    log = out.stdout + out.stderr
    assert out.returncode == 2 and text in log and str(path) in log, log[-2000:]
    assert 'Traceback' not in log and len(log.strip().splitlines()) == 1, log


@pytest.mark.parametrize('module,params,text', BAD_NODE_PARAMS,
                         ids=[' '.join(c[1]) for c in BAD_NODE_PARAMS])
def test_bad_node_parameters_refuse_to_start(module, params, text, ros_env):
    out = subprocess.run(node_args(module, *params), env=ros_env, capture_output=True,
                         text=True, timeout=60)
    log = out.stdout + out.stderr
    assert out.returncode == 2, log[-2000:]
    assert text in log and 'Traceback' not in log, log[-2000:]


# recorder_node parameters (bag:= is added, in the test's directory): the line it must log
BAD_RECORDER_PARAMS = [
    (('queue_depth:=-5',),
     'parameter queue_depth = -5 violates the rule: must be an integer >= 1'),
    (('chunk_bytes:=0',), 'parameter chunk_bytes = 0 violates the rule'),
    (('flush_period:=-1.0',), 'parameter flush_period = -1.0 violates the rule'),
]


@pytest.mark.parametrize('params,text', BAD_RECORDER_PARAMS,
                         ids=[' '.join(c[0]) for c in BAD_RECORDER_PARAMS])
def test_bad_recorder_parameters_refuse_to_start_and_leave_no_bag(
        params, text, ros_env, tmp_path):
    bag = tmp_path / 'bag'
    out = subprocess.run(node_args('recorder_node', f'bag:={bag}', *params), env=ros_env,
                         capture_output=True, text=True, timeout=60)
    log = out.stdout + out.stderr
    assert out.returncode == 2, log[-2000:]
    assert text in log and 'Traceback' not in log, log[-2000:]
    assert len([ln for ln in log.splitlines() if ln.strip()]) == 1, log
    assert not bag.exists(), list(bag.iterdir())


# (file name, YAML text, text of the one-line error): a scenario file a user wrote
BAD_SCENARIO_FILES = [
    ('syntax', 'duration: [1\nrig: paper\n', 'syntax.yaml: not valid YAML'),
    ('alist', '- duration: 1\n', 'alist.yaml: must be a mapping of scenario keys, not a list'),
    ('ctrl5', 'controller: 5\n', 'ctrl5.yaml: controller must be a mapping'),
    ('norig', 'rig: nosuch\n', "norig.yaml: rig 'nosuch' not found"),
    ('badol', 'open_loop: {type: sine}\n', 'badol.yaml: open_loop lacks the key'),
    ('typo', 'duraton: 1\n', "typo.yaml: unknown scenario key 'duraton'"),
    ('rigtypo', 'rig_overrides: {friction: {columb: 1}}\n',
     "rigtypo.yaml: unknown rig key 'rig.friction.columb'"),
    ('dur0', 'duration: 0\n', 'dur0.yaml: duration = 0 must be finite'),
    # red team: a scenario at 1e9 Hz ran for minutes; YAML 1.1 reads 1.0e9 as a string
    ('rate1e9', 'control_rate: 1.0e9\n',
     "rate1e9.yaml: control_rate = 1e+09 must be a number in (0, 10000] Hz (the rig's"),
]


BAD_INPUT = [
    # (eha arguments, exit code, text of the one-line error on stderr)
    (('simulate', '--set', 'controller.gains.a3=.inf', '--set', 'duration=0.1'), 2,
     'gains.a3 = inf violates the rule: must be finite'),
    (('simulate', '--set', 'controller.gains.a1=.nan', '--set', 'duration=0.1'), 2,
     'gains.a1 = nan violates the rule'),
    # --set keys that match nothing (they used to run the default scenario, exit 0)
    (('simulate', '--set', 'durration=0.5'), 2, "unknown scenario key 'durration'"),
    (('simulate', '--set', 'controler.gains.a1=1e6'), 2, "unknown scenario key 'controler'"),
    (('simulate', '--set', 'rig.friction.columb=800'), 2,
     "unknown rig key 'rig.friction.columb'"),
    (('simulate', '--set', 'foo=1'), 2, "unknown scenario key 'foo'"),
    (('simulate', '--set', 'open_loop.omeg=1'), 2, "unknown scenario key 'open_loop.omeg'"),
    # values outside their rule (ZeroDivisionError, MemoryError, OverflowError, ...)
    *[(('simulate', '--set', f'duration={v}'), 2, f'duration = {shown} must be finite')
      for v, shown in (('0', '0'), ('0.0005', '0.0005'), ('1e9', '1e+09'), ('.inf', 'inf'),
                       ('-1', '-1'), ('.nan', 'nan'))],
    (('simulate', '--set', 'control_rate=0'), 2, 'control_rate = 0 must be a number in (0, '),
    (('simulate', '--set', 'noise="false"'), 2, "noise = 'false' must be a boolean"),
    (('simulate', '--set', 'seed=x'), 2, "seed = 'x' must be an integer"),
    (('simulate', '--set', 'rig.noise.power.y=-1', '--set', 'noise=true'), 2,
     'rig.noise.power.y = -1'),
    # found by fuzzing --set (test_fuzz.py): YAML errors, non-names and rig values of the
    # wrong type were tracebacks; a rig that diverges was a RigDiverged traceback
    (('simulate', '--set', 'duration=[1'), 2,
     "--set 'duration=[1': the value is not valid YAML (expected ',' or ']'"),
    (('simulate', '--set', 'x=!!python/object 1'), 2, 'the value is not valid YAML'),
    (('simulate', '--set', '=5'), 2, "--set '=5': the key '' must be a dotted name"),
    (('simulate', '--set', 'rig.friction=5'), 2,
     "rig key 'rig.friction' is a section (breakaway, coulomb, v_smooth, v_stribeck), "
     'not a value: 5'),
    (('simulate', '--set', 'rig.plant.m=null'), 2, 'rig.plant.m = None must be a finite number'),
    (('simulate', '--set', 'rig.friction.coulomb=1e400'), 2,
     'rig.friction.coulomb = inf must be a finite number'),
    (('simulate', '--set', 'controller.observer.kappa2=-2'), 2,
     'parameter observer.kappa2 = -2 violates the rule: alpha_2(r) must be class K'),
    (('simulate', '--set', 'rig.plant.m=0.001', '--set', 'duration=0.05'), 1,
     'eha simulate: error: rig state became non-finite at t = '),
    (('check-driver', '--rate', '0'), 2, '--rate 0 must be finite and > 0'),
    (('demo', '--duration', '0'), 2, 'duration = 0 must be finite'),
    (('demo', '--duration', '-1'), 2, 'duration = -1 must be finite'),
    (('demo', '--duration', '1e9'), 2, 'duration = 1e+09 must be finite'),
    # a bad choice, a value of the wrong type, an unknown argument: argparse's own
    # errors, one line naming the argument, the value and the choices or the type
    *[(argv, 2, f"eha {argv[0]}: error: argument {argv[-2]}: invalid choice: 'nosuch' "
                "(choose from 'ftdotc', 'lemma1', 'ofcdr', 'eso', 'pid'" + more)
      for argv, more in ((('simulate', '--controller', 'nosuch'), ", 'identification')"),
                         (('demo', '--controller', 'nosuch'), ", 'identification')"),
                         (('tune', '--controller', 'nosuch'), ')'),       # trackers only
                         (('compare-controllers', '--controllers', 'nosuch'), ')'))],
    (('demo', '--loop', 'nosuch'), 2,
     "eha demo: error: argument --loop: invalid choice: 'nosuch' (choose from 'lockstep', "
     "'realtime')"),
    (('robustness', '--controllers', 'ftdotc,nosuch'), 2,
     "eha robustness: error: unknown controller 'nosuch'; allowed: ftdotc, lemma1, ofcdr"),
    (('robustness', '--rig', 'nosuch'), 2, "--rig nosuch: not a rig of the box, nor a rig"),
    (('check-driver', '--rate', 'fast'), 2,
     "eha check-driver: error: argument --rate: invalid float value: 'fast'"),
    (('simulate', '--durration', '3'), 2,
     'eha simulate: error: unrecognized arguments: --durration 3'),
    (('simulate', '--set'), 2, 'eha simulate: error: argument --set: expected one argument'),
    (('tune',), 2, 'eha tune: error: the following arguments are required: --controller'),
    (('nosuch',), 2, "eha: error: argument COMMAND: invalid choice: 'nosuch' (choose from"),
    # --out that cannot be written: one line (simulate prints its result first)
    (('simulate', '--set', 'duration=0.05', '--out', 'afile'), 2, 'afile'),
    (('simulate', '--set', 'duration=0.05', '--out', '/proc/eha_out'), 2, '/proc/eha_out'),
    (('demo', '--duration', '0.05', '--out', 'afile'), 2, 'afile'),
    # bad scenario files (written by the test from BAD_SCENARIO_FILES)
    *[(('simulate', '--scenario', f'{name}.yaml'), 2, text)
      for name, _, text in BAD_SCENARIO_FILES],
    # the error blames where the key came from: the file, not an unrelated --set
    (('simulate', '--scenario', 'rigtypo.yaml', '--set', 'rig.friction.coulomb=1'), 2,
     "rigtypo.yaml: unknown rig key 'rig.friction.columb'"),
    (('simulate', '--scenario', 'dur0.yaml', '--set', 'duration=0.001'), 2,
     '--set: duration = 0.001 must be finite'),
    # red team: the option named; no absurd "did you mean" for a key of another kind
    (('robustness', '--seed', '-5'), 2, "argument --seed: '-5' must be an integer >= 0"),
    # red team: a parameter file with ros__parameters: 5 was a traceback
    (('simulate', '--params', 'params5.yaml'), 2,
     "ros__parameters must be a mapping of names to values, not 5"),
    (('identify', '--plan', 'params5.yaml'), 2, '--plan params5.yaml exists'),
]


@pytest.mark.parametrize('argv,rc,text', BAD_INPUT, ids=[' '.join(c[0]) for c in BAD_INPUT])
def test_bad_input_is_one_line(argv, rc, text, ros_env, tmp_path):
    (tmp_path / 'afile').write_text('a file where a directory is expected\n')
    for name, content, _ in BAD_SCENARIO_FILES:
        (tmp_path / f'{name}.yaml').write_text(content)
    (tmp_path / 'params5.yaml').write_text('/**/ftdotc_node:\n  ros__parameters: 5\n')
    out = subprocess.run([sys.executable, '-m', 'eha_control', *argv], env=ros_env,
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == rc, (out.stdout[-1000:], out.stderr[-2000:])
    assert text in out.stderr and 'Traceback' not in out.stderr, out.stderr[-2000:]
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_a_live_set_of_an_unknown_name_names_it_and_the_nearest():
    """The nodes name the typo (rclpy's own refusal reads "undeclared parameter(s): []")."""
    import rclpy
    from rclpy.parameter import Parameter

    from eha_control.nodes.sim_node import SimNode

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=random.Random(time.time_ns()).randint(20, 39))
    try:
        node = rclpy.create_node('sim_node', namespace='/unknown', context=context,
                                 automatically_declare_parameters_from_overrides=True,
                                 allow_undeclared_parameters=True)
        SimNode(node)
        typo, = node.set_parameters([Parameter('command_timeot', value=0.1)])
        assert not typo.successful
        assert typo.reason == ('command_timeot: not a parameter of sim_node '
                               '(did you mean command_timeout?)')
        assert not node.has_parameter('command_timeot')
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_recorder_node_names_an_unknown_name_of_a_live_set_too(tmp_path):
    """recorder_node calls refuse_unknown after its last declaration (extra_topics)."""
    import rclpy
    from rclpy.parameter import Parameter

    from eha_control.nodes.recorder_node import Recorder

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=random.Random(time.time_ns()).randint(20, 39))
    try:
        node = rclpy.create_node('recorder_node', namespace='/unknown', context=context,
                                 parameter_overrides=[Parameter('bag',
                                                                value=str(tmp_path / 'bag'))],
                                 automatically_declare_parameters_from_overrides=True,
                                 allow_undeclared_parameters=True)
        rec = Recorder(node)
        typo, = node.set_parameters([Parameter('extra_topic', value=['/x'])])
        assert not typo.successful
        assert typo.reason == ('extra_topic: not a parameter of recorder_node '
                               '(did you mean extra_topics?)')
        assert not node.has_parameter('extra_topic')
        rec.close()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
