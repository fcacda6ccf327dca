# Copyright 2026 The eha_control authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The controller's hot path, compiled by mypyc from its one Python source.

The modules in HOT_PATH are ordinary typed Python; setup.py compiles them with
mypyc when it can (the step is 7x faster: docs/benchmarks.md) and the same
source runs interpreted when it cannot (``EHA_COMPILE=0``, no mypy at build
time).  Either way there is one implementation.  A compiled module shadows its
source, so an edit after the build would silently not run: ``check()``, called
when the control package is imported, refuses that with the command that
rebuilds.  This module imports only the standard library: setup.py loads it
by path.
"""

import hashlib
import importlib
import importlib.machinery
from pathlib import Path
from typing import Dict, List

HOT_PATH = ('jets', 'law', 'observer', 'filters', 'model', 'signals', 'transformation',
            'controllers', 'reference')
HERE = Path(__file__).resolve().parent
DIGESTS_MODULE = '_built'       # written by setup.py: the sources it compiled


def sources(root: Path = HERE) -> List[Path]:
    """Return the source files of the hot path under the package directory ``root``."""
    return [root / f'{name}.py' for name in HOT_PATH]


def digest(path: Path) -> str:
    """Return the SHA-256 of a source file."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def extensions(root: Path = HERE) -> Dict[str, Path]:
    """Return the compiled extension of each hot-path module present under ``root``."""
    found = {}
    for name in HOT_PATH:
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            if (root / f'{name}{suffix}').exists():
                found[name] = root / f'{name}{suffix}'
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
    return [name for name in extensions()
            if recorded.get(name) != digest(HERE / f'{name}.py')]


def status() -> str:
    """Say how the hot path runs: compiled (which modules) or interpreted."""
    found = extensions()
    if not found:
        return 'interpreted (not compiled: EHA_COMPILE=0 or no mypyc at build time)'
    return f'compiled by mypyc: {", ".join(found)}'


def check() -> None:
    """Refuse to run compiled modules older than their sources (an edit after the build)."""
    old = stale()
    if old:
        raise ImportError(
            f'eha_control: the compiled {", ".join(old)} of eha_control/control no longer '
            'match their sources (edited after the build), so the edits would not run. '
            'Rebuild: bash scripts/setup.sh (pip install -e . / colcon build); or build '
            'interpreted: EHA_COMPILE=0 bash scripts/setup.sh')
