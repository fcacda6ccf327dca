# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Fixtures of the ROS tests.

Every test that starts nodes gets its own ROS_DOMAIN_ID (so parallel runs and
leftover processes never cross-talk) and a list of processes that is emptied
by SIGKILL after the test, whatever happened in it.
"""

import os
from pathlib import Path
import random
import signal
import sys
import time

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

# UDP only for this process's participants: the tests SIGKILL nodes, and a
# participant deleted after a peer died this way can segfault in Fast DDS's
# shared-memory transport (SharedMemChannelResource::release locks a mutex the
# dead process shared; gdb backtrace of rclpy destroy_node, docs/reliability.md).
# Set before any rclpy.init here.  The nodes keep the transports they choose
# (ros_env): the controller's own UDP default is what the fault suite guards.
USER_TRANSPORTS = os.environ.get('FASTDDS_BUILTIN_TRANSPORTS')
os.environ.setdefault('FASTDDS_BUILTIN_TRANSPORTS', 'UDPv4')


@pytest.fixture
def ros_env():
    env = dict(os.environ)
    if USER_TRANSPORTS is None:
        del env['FASTDDS_BUILTIN_TRANSPORTS']       # this process's choice, not the nodes'
    env['ROS_DOMAIN_ID'] = str(random.Random(os.getpid() + time.time_ns()).randint(40, 101))
    env['PYTHONPATH'] = str(ROOT) + os.pathsep + env.get('PYTHONPATH', '')
    env.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
    return env


@pytest.fixture
def procs():
    started = []
    yield started
    for p in started:
        p.stop(signal.SIGKILL)


# The suite's own rclpy participants end with the interpreter: once in three
# full runs here (and never in a test) the process then aborted in native
# teardown ("terminate called without an active exception", exit 134) after
# every test had passed and the summary was out.  The result is decided by
# then; end with it, skipping the native destructors.  A test that crashes
# still fails, in its own process.
_EXIT = {}


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session, exitstatus):
    _EXIT['status'] = int(exitstatus)


def pytest_unconfigure(config):
    if 'status' in _EXIT:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT['status'])
