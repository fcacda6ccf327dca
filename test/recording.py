# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""What the recorder's and the fault suite's tests share: the recorder process, a small tmpfs."""

import contextlib
from pathlib import Path
import subprocess
import sys
import time

import pytest

from rosproc import Proc

PUBLISHER = Path(__file__).resolve().parents[1] / 'bench' / 'contract_publisher.py'


def start_recorder(bag, env, tmp_path, procs, ros_args=(), topics=11, **params):
    args = [sys.executable, '-m', 'eha_control.nodes.recorder_node', '--ros-args',
            '-p', f'bag:={bag}', *ros_args]
    for k, v in params.items():
        args += ['-p', f'{k}:={v}']
    rec = Proc(args, env, tmp_path / 'recorder.log')
    procs.append(rec)
    rec.wait_for(f'recording {topics} topics', 30)
    return rec


@contextlib.contextmanager
def tmpfs(path: Path, size: str):
    """Mount a tmpfs of ``size`` (mount's syntax: 1m) at ``path``; always unmounted."""
    path.mkdir(parents=True, exist_ok=True)
    try:
        done = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs',
                               str(path)], capture_output=True, text=True, timeout=30)
    except FileNotFoundError:
        pytest.skip('no mount command: the disk-full tests need a small tmpfs')
    if done.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here ({done.stderr.strip()}); the disk-full '
                    'tests need root or CAP_SYS_ADMIN')
    try:
        yield path
    finally:
        for _ in range(50):           # a process that was just killed may still hold it
            if subprocess.run(['umount', str(path)], capture_output=True).returncode == 0:
                break
            time.sleep(0.1)
        else:
            subprocess.run(['umount', '-l', str(path)], capture_output=True)
