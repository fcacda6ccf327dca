# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The parameters of sim_node, replay_node and recorder_node, declared as ftdotc_node's are.

Each field is one ROS parameter with its unit, description and rules;
nodes/parameters.py turns them into descriptors with ranges and refuses a bad
value with the rule it breaks before the node starts.
"""

from dataclasses import dataclass, replace
import json
import math
from typing import ClassVar, Dict

from eha_control.bag.writer import CHUNK_BYTES, CHUNK_SECONDS
from eha_control.control import spec
from eha_control.control.fields import at_least, one_of, param, Rule, START
from eha_control.control.params import ALL_SPEC, entries, Entry


def _json_object(what: str) -> Rule:
    def check(value, params) -> bool:
        try:
            return isinstance(json.loads(value or '{}'), dict)
        except ValueError:
            return False
    return Rule(check, f'must be a JSON object of {what} (e.g. {{"plant.m": 500.0}})')


def _required(what: str) -> Rule:
    return Rule(lambda v, p: bool(v.strip()), f'is required: {what}')


def _finite_positive() -> Rule:
    return Rule(lambda v, p: math.isfinite(v) and v > 0, 'must be a finite number > 0', low=0.0)


@dataclass(frozen=True)
class SimNode:
    """sim_node: the simulated rig as a valve driver (nodes/sim_node.py)."""

    PREFIX: ClassVar[str] = ''

    rig: str = param('paper', '', 'the rig: a name in config/rigs or a YAML path', change=START)
    rig_overrides: str = param('{}', '', 'JSON of dotted rig keys that override the rig file',
                               _json_object('rig keys'), change=START)
    seed: int = param(1, '', 'seed of the measurement noise',
                      at_least(0, 'must be an integer >= 0'), change=START)
    noise: bool = param(True, '', 'add the rig file\'s measurement noise', change=START)
    rate_hz: float = param(1000.0, 'Hz', 'sampling rate: one measurement set per period',
                           _finite_positive(), change=START)
    loop: str = param('realtime', '', 'realtime: sample on the wall clock, as a driver does; '
                      'lockstep: one period per answered set (eha demo, the tests)',
                      one_of(spec.LOOPS, "must be 'realtime' or 'lockstep'"), change=START)
    duration: float = param(0.0, 's', 'simulated time after which the rig stops (0: run until '
                            'stopped)', at_least(0.0, 'must be >= 0 (0: until stopped)'),
                            change=START)
    command_timeout: float = param(
        0.03, 's', 'the driver rule (docs/topic-contract.md): the valve is nulled when the '
        'newest command is older than this, or answers a set older than this',
        _finite_positive(), change=START)
    resend_period: float = param(0.5, 's', 'lockstep: an unanswered set is re-sent after this',
                                 _finite_positive(), change=START)
    wait_for_subscribers: int = param(1, '', 'subscribers to the piston topic awaited before '
                                      'the rig starts', at_least(0, 'must be an integer >= 0'),
                                      change=START)
    wait_timeout: float = param(20.0, 's', 'the longest wait for them',
                                at_least(0.0, 'must be >= 0'), change=START)
    delay_samples: int = param(
        0, 'periods', 'lockstep: the rig applies each answer this many sets later (the '
        'valve-side latency of the rig; the controller assumes its own latency_samples)',
        at_least(0, 'must be an integer >= 0'),
        Rule(lambda v, p: v == 0 or p['loop'] == 'lockstep',
             "needs loop 'lockstep' (a realtime loop has its own latency)", uses=('loop',)),
        change=START)
    nominal_model: str = param('{}', '', 'JSON of model.* keys: the nominal model the truth\'s '
                               'Delta is defined against (eha simulate\'s)',
                               _json_object('model keys'), change=START)
    initial_position: float = param(0.0, 'm', 'the piston at rest there at t = 0', change=START)


@dataclass(frozen=True)
class ReplayNode:
    """replay_node: a bag republished on its topics (nodes/replay_node.py)."""

    PREFIX: ClassVar[str] = ''

    bag: str = param('', '', 'the bag directory to replay (required)',
                     _required('the bag directory'), change=START)
    speed: float = param(1.0, '', 'pace: 2 replays twice as fast as recorded',
                         _finite_positive(), change=START)
    timing: str = param('receive', '', "the recorded times that pace it: 'receive' (when the "
                        "recorder got each message) or 'stamp' (header stamps)",
                        one_of(('receive', 'stamp'), "must be 'receive' or 'stamp'"),
                        change=START)
    clock: bool = param(False, '', 'also publish /clock from the piston stamps', change=START)
    wait_for_subscribers: float = param(0.0, 's', 'wait up to this long for a subscriber on '
                                        'every published topic', at_least(0.0, 'must be >= 0'),
                                        change=START)
    publish_commands: bool = param(False, '', 'publish recorded valve commands too (never by '
                                   'default: a driver may listen wherever they land)',
                                   change=START)


REPLAY_SPEC: Dict[str, Entry] = entries('', ReplayNode)

KEEP_FREE_BYTES = 256 * 1024      # recorder_node: the disk reserve it stops before


@dataclass(frozen=True)
class RecorderNode:
    """recorder_node: every contract topic into a crash-safe MCAP bag (nodes/recorder_node.py)."""

    PREFIX: ClassVar[str] = ''

    bag: str = param('', '', 'the output bag directory (required; must not exist)',
                     _required('the output bag directory'), change=START)
    metadata_json: str = param('{}', '', "the run's parameters (gains, rig, scenario), stored "
                               "in the bag's metadata", _json_object('run parameters'),
                               change=START)
    record_clock: bool = param(True, '', 'also record /clock', change=START)
    queue_depth: int = param(1000, 'messages', 'KEEP_LAST depth of every subscription',
                             at_least(1, 'must be an integer >= 1'), change=START)
    chunk_bytes: int = param(CHUNK_BYTES, 'bytes', 'a chunk is closed at this size (a crash '
                             'loses at most the open one)', at_least(1, 'must be an integer >= 1'),
                             change=START)
    chunk_seconds: float = param(CHUNK_SECONDS, 's', 'or after this long',
                                 _finite_positive(), change=START)
    flush_period: float = param(0.05, 's', 'how often a chunk older than chunk_seconds is '
                                'looked for', _finite_positive(), change=START)
    keep_free_bytes: int = param(KEEP_FREE_BYTES, 'bytes', 'the disk space kept free: the '
                                 'recorder closes the bag before the disk is full',
                                 at_least(0, 'must be an integer >= 0'), change=START)
    graph_period: float = param(0.1, 's', 'how often the graph is looked at (extra topics, '
                                'publishers\' QoS)', _finite_positive(), change=START)


RECORDER_SPEC: Dict[str, Entry] = entries('', RecorderNode)


# A simulator runs at normal priority unless asked (eha demo --realtime asks): its
# 10 kHz RK4 at SCHED_FIFO met the kernel's realtime throttling on a loaded
# machine (50 ms stalls every second).  Same options as ftdotc_node's, other defaults.
SIM_REALTIME = {'realtime.policy': 'other', 'realtime.lock_memory': False,
                'realtime.gc': 'default'}
SIM_SPEC: Dict[str, Entry] = {
    **entries('', SimNode),
    **{name: replace(e, default=SIM_REALTIME.get(name, e.default))
       for name, e in ALL_SPEC.items() if name.startswith('realtime.')}}
