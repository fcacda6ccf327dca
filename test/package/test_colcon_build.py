# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
``colcon build`` in a temporary workspace, then the installed executables run.

As ``ros2 run eha_control <exe>`` does: the package prefix comes from the
ament index (``. install/setup.sh`` sets AMENT_PREFIX_PATH), the executable is
``<prefix>/lib/eha_control/<exe>``.  The installed sim_node and ftdotc_node
then close a one-second lockstep loop: the rig advances only when a command
stamped with its sample time arrives, so 1000 steps prove that both started,
found the installed configuration and published.
"""

import os
from pathlib import Path
import random
import shutil
import signal
import subprocess
import sys
import time

import pytest

from eha_control.control.compiled import HOT_PATH

ROOT = Path(__file__).resolve().parents[2]
COLCON = Path(sys.executable).parent / 'colcon'

# colcon is a dev requirement (requirements-dev.txt): missing, the test fails.
pytestmark = pytest.mark.ros


def _sourced_env(setup_sh: Path, base: dict) -> dict:
    """Return the environment after ``. install/setup.sh`` in a POSIX shell."""
    out = subprocess.run(['sh', '-c', f'. "{setup_sh}" && env -0'], env=base,
                         capture_output=True, check=True, timeout=60)
    env = {}
    for item in out.stdout.split(b'\0'):
        if b'=' in item:
            k, v = item.split(b'=', 1)
            env[k.decode()] = v.decode()
    return env


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    ws = tmp_path_factory.mktemp('colcon_ws')
    colcon = str(COLCON) if COLCON.exists() else shutil.which('colcon')
    assert colcon, 'colcon not found: run scripts/setup.sh'
    out = subprocess.run(
        [colcon, 'build', '--base-paths', str(ROOT), '--build-base', str(ws / 'build'),
         '--install-base', str(ws / 'install'), '--event-handlers', 'console_direct-'],
        cwd=ws, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'Finished <<< eha_control' in out.stdout + out.stderr
    base = {k: v for k, v in os.environ.items()
            if k not in ('AMENT_PREFIX_PATH', 'PYTHONPATH', 'COLCON_PREFIX_PATH')}
    env = _sourced_env(ws / 'install' / 'setup.sh', base)
    env['ROS_DOMAIN_ID'] = str(random.Random(os.getpid() ^ time.time_ns()).randint(1, 101))
    env.pop('EHA_CONFIG_DIR', None)
    return ws / 'install', env


def test_install_tree_has_the_ament_layout(install):
    prefix, _ = install
    pkg = prefix / 'eha_control'
    assert (pkg / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'eha_control'
            ).is_file()
    assert (pkg / 'share' / 'eha_control' / 'package.xml').is_file()
    assert (pkg / 'share' / 'eha_control' / 'config' / 'ftdotc.yaml').is_file()
    assert (pkg / 'share' / 'eha_control' / 'config' / 'fastdds_udp.xml').is_file()
    assert list((pkg / 'share' / 'eha_control' / 'config' / 'rigs').glob('*.yaml'))
    for exe in ('sim_node', 'ftdotc_node', 'recorder_node', 'eha'):
        path = pkg / 'lib' / 'eha_control' / exe
        assert path.is_file() and os.access(path, os.X_OK), path
    assert not (pkg / 'bin' / 'sim_node').exists(), 'console scripts belong in lib/<pkg>'


def test_ament_index_resolves_the_installed_package(install):
    prefix, env = install
    probe = ('from ament_index_python.packages import get_package_prefix\n'
             'import eha_control, eha_control.resources as r\n'
             'print(get_package_prefix("eha_control"))\n'
             'print(eha_control.__file__)\n'
             'print(r.config_dir())\n'
             'from eha_control.control import compiled, law\n'
             'print(law.__file__)\n'
             'print(compiled.stale() == [] and len(compiled.extensions()))\n')
    out = subprocess.run([sys.executable, '-c', probe], env=env, capture_output=True,
                         text=True, timeout=60, cwd=prefix)
    assert out.returncode == 0, out.stderr
    found, module, config, law, compiled = out.stdout.split()
    assert Path(found) == prefix / 'eha_control'
    assert Path(module).is_relative_to(prefix), 'the install tree, not the source tree'
    assert Path(config) == prefix / 'eha_control' / 'share' / 'eha_control' / 'config'
    # colcon built the hot path with mypyc (in this venv) into the install tree
    assert Path(law).is_relative_to(prefix) and law.endswith('.so'), law
    assert compiled == str(len(HOT_PATH)), compiled


def _stop(proc, log_fh):
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(5)
    log_fh.close()


def test_installed_nodes_start_and_close_the_loop(install, tmp_path):
    _, env = install
    out = subprocess.run([sys.executable, '-c',
                          'from ament_index_python.packages import get_package_prefix;'
                          'print(get_package_prefix("eha_control"))'],
                         env=env, capture_output=True, text=True, timeout=60)
    lib = Path(out.stdout.strip()) / 'lib' / 'eha_control'
    ctl_log, sim_log = tmp_path / 'ftdotc_node.log', tmp_path / 'sim_node.log'
    ctl_fh, sim_fh = open(ctl_log, 'w'), open(sim_log, 'w')
    ctl = subprocess.Popen([str(lib / 'ftdotc_node'), '--ros-args', '-p', 'loop:=lockstep'],
                           env=env, stdout=ctl_fh, stderr=subprocess.STDOUT, cwd=tmp_path)
    sim = None
    try:
        end = time.monotonic() + 30
        while 'active' not in ctl_log.read_text():
            assert ctl.poll() is None and time.monotonic() < end, ctl_log.read_text()
            time.sleep(0.1)
        sim = subprocess.Popen([str(lib / 'sim_node'), '--ros-args', '-p', 'loop:=lockstep',
                                '-p', 'duration:=1.0', '-p', 'noise:=false'],
                               env=env, stdout=sim_fh, stderr=subprocess.STDOUT, cwd=tmp_path)
        rc = sim.wait(120)             # lockstep: exits when the duration is reached
        text = sim_log.read_text()
        assert rc == 0, text
        assert 'after 1000 steps' in text, text     # 1000 commands answered the rig
        assert ctl.poll() is None, 'the controller keeps running after the rig stops'
    finally:
        if sim is not None:
            _stop(sim, sim_fh)
        else:
            sim_fh.close()
        _stop(ctl, ctl_fh)
    assert ctl.returncode == 0, ctl_log.read_text()
    assert 'stopped after' in ctl_log.read_text()
