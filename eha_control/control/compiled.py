# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The closed loop's hot path, compiled by mypyc from its one Python source.

The modules in HOT_PATH are ordinary typed Python: the controller's (the step
is 7x faster compiled), the supervisor and the loop around them, and the
simulated rig with the offline adapter (a 10 s study run about 20x faster:
docs/benchmarks.md).  setup.py compiles them with mypyc when it can, in one
group so that they call each other natively, and the same sources run
interpreted when it cannot
(``EHA_COMPILE=0``, no mypy at build time).  Either way there is one
implementation.  A compiled module shadows its source, so an edit after the
build would silently not run: ``check()``, called when the control package is
imported, refuses that with the command that rebuilds.  This module imports
only the standard library: setup.py loads it by path.
"""

import hashlib
import importlib
import importlib.machinery
from pathlib import Path
from typing import Dict, List

HOT_PATH = tuple(f'eha_control.control.{name}' for name in (
    'jets', 'law', 'observer', 'filters', 'model', 'signals', 'transformation',
    'controllers', 'reference', 'supervisor', 'loop')) + ('eha_sim.rig', 'eha_sim.loop')
HERE = Path(__file__).resolve().parent
TOP = HERE.parents[1]           # the directory that holds eha_control and eha_sim
DIGESTS_MODULE = '_built'       # written by setup.py: the sources it compiled


def source(name: str, root: Path = TOP) -> Path:
    """Return the source file of the hot-path module ``name`` (dotted) under ``root``."""
    return root.joinpath(*name.split('.')).with_suffix('.py')


def sources(root: Path = TOP) -> List[Path]:
    """Return the source files of the hot path under ``root`` (the packages' parent)."""
    return [source(name, root) for name in HOT_PATH]


def digest(path: Path) -> str:
    """Return the SHA-256 of a source file."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def extensions(root: Path = TOP) -> Dict[str, Path]:
    """Return the compiled extension of each hot-path module present under ``root``."""
    found = {}
    for name in HOT_PATH:
        base = source(name, root).with_suffix('')
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            if base.with_name(base.name + suffix).exists():
                found[name] = base.with_name(base.name + suffix)
                break
    return found


def built_digests() -> Dict[str, str]:
    """Return the digests setup.py recorded for the modules it compiled ({} if none)."""
    try:
        built = importlib.import_module(f'eha_control.control.{DIGESTS_MODULE}')
    except ImportError:
        return {}
    return dict(built.DIGESTS)


def stale() -> List[str]:
    """Return the hot-path modules whose compiled extension is not of their current source."""
    recorded = built_digests()
    return [name for name in extensions() if recorded.get(name) != digest(source(name))]


def status() -> str:
    """Say how the hot path runs: compiled (which modules) or interpreted."""
    found = extensions()
    if not found:
        return 'interpreted (not compiled: EHA_COMPILE=0 or no mypyc at build time)'
    names = (name.replace('eha_control.control.', '') for name in found)
    return f'compiled by mypyc: {", ".join(names)}'


def check() -> None:
    """Refuse to run compiled modules older than their sources (an edit after the build)."""
    old = stale()
    if old:
        raise ImportError(
            f'eha_control: the compiled {", ".join(old)} no longer match their sources '
            '(edited after the build), so the edits would not run. '
            'Rebuild: bash scripts/setup.sh (pip install -e . / colcon build); or build '
            'interpreted: EHA_COMPILE=0 bash scripts/setup.sh')
