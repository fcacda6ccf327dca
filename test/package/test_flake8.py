# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
ament_flake8 over the package, as colcon test runs it.

It runs in a fresh interpreter: flake8 forks worker processes, and a fork of
this pytest process (which has run rclpy nodes and their DDS threads) can
crash or hang in the child.
"""

from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[2]
RUN = ('import sys\n'
       'from ament_flake8.main import main_with_errors\n'
       'rc, errors = main_with_errors(argv=[])\n'
       'print("\\n".join(errors))\n'
       'sys.exit(rc)\n')


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    done = subprocess.run([sys.executable, '-c', RUN], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, 'code style errors / warnings:\n' + done.stdout + done.stderr
