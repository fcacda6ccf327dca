# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Two "hosts" on one machine: two network namespaces joined by a veth pair.

``rig`` and ``ctl`` each have ``lo`` and one end of the pair, addressed
10.231.0.1/30 and 10.231.0.2/30 (a private range that exists only inside the
namespaces made here).  Every name starts with ``eha-<pid>-<n>``, so nothing
that this process did not create is ever touched.  ``close`` kills the
processes still inside the namespaces (by PID: they can only be ours), deletes
the namespaces, which destroys the veth pair, and checks that nothing is left.
"""

import itertools
import json
import os
import shutil
import signal
import subprocess
import time

SIDES = ('rig', 'ctl')
ADDRESS = {'rig': '10.231.0.1', 'ctl': '10.231.0.2'}
PREFIX_LEN = 30
_serial = itertools.count()


class Refused(Exception):
    """The OS refuses to make the namespaces (not root, no ip, no veth): skip, not fail."""


def _ip(*args, check=True):
    out = subprocess.run(['ip', *args], capture_output=True, text=True, timeout=30)
    if check and out.returncode != 0:
        raise subprocess.CalledProcessError(out.returncode, ['ip', *args], out.stdout,
                                            out.stderr)
    return out


class TwoHosts:
    """Two network namespaces joined by a veth pair (see the module docstring)."""

    def __init__(self):
        tag = f'eha-{os.getpid()}-{next(_serial)}'
        self.netns = {side: f'{tag}-{side}' for side in SIDES}
        self.veth = {'rig': f'{tag}r', 'ctl': f'{tag}c'}    # <= 15 characters
        self._made = []

    def __enter__(self):
        self.up()
        return self

    def __exit__(self, *exc):
        self.close()

    def up(self) -> None:
        """Make the namespaces and the link; raise Refused where the OS says no."""
        if not hasattr(os, 'geteuid') or os.geteuid() != 0:
            raise Refused('network namespaces need root (ip netns add); running as uid '
                          f'{os.geteuid() if hasattr(os, "geteuid") else "?"}')
        if shutil.which('ip') is None:
            raise Refused("no 'ip' command (iproute2)")
        try:
            for side in SIDES:
                _ip('netns', 'add', self.netns[side])
                self._made.append(self.netns[side])
            _ip('link', 'add', self.veth['rig'], 'type', 'veth', 'peer', 'name',
                self.veth['ctl'])
        except subprocess.CalledProcessError as exc:
            self.close()
            raise Refused(f"the OS refused '{' '.join(exc.cmd)}': {exc.stderr.strip()}")
        try:
            for side in SIDES:
                ns, dev = self.netns[side], self.veth[side]
                _ip('link', 'set', dev, 'netns', ns)
                _ip('-n', ns, 'addr', 'add', f'{ADDRESS[side]}/{PREFIX_LEN}', 'dev', dev)
                _ip('-n', ns, 'link', 'set', 'lo', 'up')
                _ip('-n', ns, 'link', 'set', dev, 'up')
        except BaseException:
            self.close()
            raise

    def prefix(self, side: str) -> list:
        """Return the command prefix that runs a program on that side."""
        return ['ip', 'netns', 'exec', self.netns[side]]

    def counters(self, side: str, dev: str = None) -> dict:
        """Return rx/tx packets and bytes of that side's veth end (or of ``dev``, e.g. lo)."""
        out = _ip('-n', self.netns[side], '-s', '-j', 'link', 'show', 'dev',
                  dev or self.veth[side])
        stats = json.loads(out.stdout)[0]['stats64']
        return {'rx_packets': stats['rx']['packets'], 'tx_packets': stats['tx']['packets'],
                'rx_bytes': stats['rx']['bytes'], 'tx_bytes': stats['tx']['bytes']}

    def block_multicast(self) -> None:
        """
        Make both sides drop multicast, as a network without multicast routing does.

        net.ipv4.igmp_max_memberships = 0 (a per-namespace sysctl): no socket can
        join a group, so SPDP announcements to 239.255.0.1 reach nobody.
        (tc drop actions and netem are not available everywhere; this is.)
        """
        for side in SIDES:
            subprocess.run(self.prefix(side) + [
                'sh', '-c', 'echo 0 > /proc/sys/net/ipv4/igmp_max_memberships'],
                check=True, capture_output=True, timeout=30)

    def pids(self, side: str) -> list:
        """Return the PIDs of the processes inside that side's namespace."""
        out = _ip('netns', 'pids', self.netns[side], check=False)
        return [int(p) for p in out.stdout.split()] if out.returncode == 0 else []

    def close(self) -> None:
        """Kill what runs inside, delete the namespaces (and with them the link)."""
        for ns in list(self._made):
            side = ns.rsplit('-', 1)[1]
            for pid in self.pids(side):
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        for ns in list(self._made):
            side = ns.rsplit('-', 1)[1]
            end = time.monotonic() + 10
            while self.pids(side) and time.monotonic() < end:
                time.sleep(0.05)
            _ip('netns', 'del', ns, check=False)
            self._made.remove(ns)
        # a veth that never reached a namespace is still here; one that did
        # goes with its namespace
        for dev in self.veth.values():
            if _ip('link', 'show', 'dev', dev, check=False).returncode == 0:
                _ip('link', 'del', dev, check=False)

    def leftovers(self) -> list:
        """Return the names of this object's namespaces and links that still exist."""
        names = set(_ip('netns', 'list', check=False).stdout.split())
        left = [ns for ns in self.netns.values() if ns in names]
        end = time.monotonic() + 5         # the kernel frees a namespace's veth lazily
        while True:
            links = [d for d in self.veth.values()
                     if _ip('link', 'show', 'dev', d, check=False).returncode == 0]
            if not links or time.monotonic() > end:
                return left + links
            time.sleep(0.1)
