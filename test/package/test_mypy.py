# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
mypy over the control core and the rig, as ament_mypy runs in a ROS 2 package.

Configuration: setup.cfg ``[mypy]``.  The parts a controller is made of are
``typing.Protocol``s (eha_control/control/interfaces.py), so the second test
plugs an estimator of the wrong shape into a controller and expects mypy to
refuse it: the check is of the design, not only of the spelling.
"""

import os
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[2]
CHECKED = ('eha_control/control', 'eha_sim')


@pytest.fixture(scope='module')
def mypy(tmp_path_factory):
    cache = tmp_path_factory.mktemp('mypy_cache')
    # the package from this tree as source, not from PYTHONPATH: mypy silences
    # errors in modules it finds on the interpreter's path (as third-party)
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONPATH'}

    def run(*args):
        return subprocess.run(
            [sys.executable, '-m', 'mypy', '--config-file', str(ROOT / 'setup.cfg'),
             '--cache-dir', str(cache), *args],
            cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    return run


@pytest.mark.mypy
@pytest.mark.linter
def test_mypy(mypy):
    done = mypy(*CHECKED)
    assert done.returncode == 0, 'type errors:\n' + done.stdout + done.stderr


SLIP = '''
from eha_control.control.controllers import BacksteppingController
from eha_control.control.signals import Measurement


class NoDisturbances:
    """An estimator that forgot Delta_hat."""

    def prepare(self, dt: float) -> None: ...
    def reset(self, meas: Measurement, u: float) -> None: ...
    def update(self, meas: Measurement, u_prev: float, dt: float) -> tuple[float, float]:
        return 0.0, 0.0


def plug(controller: BacksteppingController) -> None:
    controller.estimator = NoDisturbances()
'''


@pytest.mark.mypy
@pytest.mark.linter
def test_mypy_refuses_an_estimator_of_the_wrong_shape(mypy):
    done = mypy('-c', SLIP)
    assert done.returncode == 1, done.stdout + done.stderr
    assert 'Incompatible types in assignment (expression has type "NoDisturbances", ' \
           'variable has type "Estimator")' in done.stdout, done.stdout
