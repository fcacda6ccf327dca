# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""Locate the package's configuration files in a source tree or an install tree."""

import copy
import os
from pathlib import Path
import sys
from typing import Any, Callable, Dict, Tuple

# parsed YAML by (parser, the file's bytes): see read_yaml
_PARSED: Dict[Tuple[Callable[[bytes], Any], bytes], Any] = {}
PARSED_MAX = 64


def config_dir() -> Path:
    """
    Return the directory holding ``rigs/``, ``scenarios/`` and ``ftdotc.yaml``.

    Order: ``$EHA_CONFIG_DIR``; the source tree beside this package; the
    ``share/eha_control/config`` of the Python prefix (pip install); the ament
    index (colcon install tree or /opt/ros).
    """
    candidates = []
    if os.environ.get('EHA_CONFIG_DIR'):
        candidates.append(Path(os.environ['EHA_CONFIG_DIR']))
    candidates.append(Path(__file__).resolve().parent.parent / 'config')
    candidates.append(Path(sys.prefix) / 'share' / 'eha_control' / 'config')
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory('eha_control')) / 'config')
    except Exception:  # noqa: BLE001 - no ament index is a normal case off ROS
        pass
    for c in candidates:
        if (c / 'rigs').is_dir():
            return c
    raise FileNotFoundError(
        'eha_control config directory not found; looked in: '
        + ', '.join(str(c) for c in candidates))


def resolve_config(kind: str, name_or_path: str) -> Path:
    """Resolve a config by name (``paper``) in ``config/<kind>/`` or by file path."""
    p = Path(name_or_path)
    if p.suffix in ('.yaml', '.yml') and p.is_file():
        return p
    candidate = config_dir() / kind / (name_or_path + '.yaml')
    if candidate.is_file():
        return candidate
    available = sorted(f.stem for f in (config_dir() / kind).glob('*.yaml'))
    raise FileNotFoundError(
        f'{kind[:-1]} {name_or_path!r} not found: not a YAML file and not one of '
        f'{available}')


def read_yaml(path, parse: Callable[[bytes], Any]) -> Any:
    """
    Return ``parse(the bytes of path)``, parsed once per content in this process (a copy).

    A study's worker loads the same scenario, rig and parameter files for each
    of its hundreds of runs, and parsing them (pure-Python YAML) was a tenth of
    a 10 s run's CPU.  Keyed by the content, not the file's time stamps (a
    file rewritten within their granularity is read anew); errors are not kept.
    """
    with open(path, 'rb') as f:
        data = f.read()
    key = (parse, data)
    if key not in _PARSED:
        if len(_PARSED) >= PARSED_MAX:
            _PARSED.clear()
        _PARSED[key] = parse(data)
    return copy.deepcopy(_PARSED[key])
