# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""Child processes for the ROS tests: always ended, by their PID."""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time


def node_args(module: str, *params: str) -> list:
    """Command line of ``eha_control.nodes.<module>`` with ``-p name:=value`` parameters."""
    args = [sys.executable, '-m', f'eha_control.nodes.{module}', '--ros-args']
    for p in params:
        args += ['-p', p]
    return args


class Proc:
    """A child process with its log file."""

    def __init__(self, args, env, log: Path):
        self.log = log
        self.fh = open(log, 'wb')
        self.p = subprocess.Popen(args, env=env, stdout=self.fh, stderr=subprocess.STDOUT)

    def wait_for(self, text: str, timeout: float) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if text in self.log.read_text(errors='replace'):
                return
            if self.p.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f'{text!r} not seen; log:\n{self.log.read_text()}')

    def stop(self, sig=signal.SIGINT, timeout: float = 10.0) -> int:
        if self.p.poll() is None:
            self.p.send_signal(sig)
            try:
                self.p.wait(timeout)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait(5)
        self.fh.close()
        return self.p.returncode


def node(module, env, log, *params):
    """Start an eha_control node module as a process with ``-p`` parameters."""
    return Proc(node_args(module, *params), env, log)


def processes_of_domain(domain: str):
    """Return the (pid, command line) of processes with this ROS_DOMAIN_ID (not ours)."""
    found = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            environ = (entry / 'environ').read_bytes().split(b'\0')
            cmdline = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
        except OSError:
            continue
        if f'ROS_DOMAIN_ID={domain}'.encode() in environ and 'eha_control' in cmdline:
            found.append((int(entry.name), cmdline))
    return found
