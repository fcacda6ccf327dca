# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The options several ``eha`` commands share, read into scenario overrides.

``--set KEY=VALUE`` (``parse_sets``: simulate, demo, tune, identify,
check-driver, replay-observer) and ``--params FILE`` (``params_overrides``:
a ftdotc_node parameter file's controller values as ``controller.<name>``),
and the output directory of ``--out`` (``writable_dir``: robustness, tune),
checked before any run.  A bad item is a UsageError naming it, in one line.
"""

import os
from pathlib import Path
import re

import yaml

from eha_control.errors import UsageError


KEY = re.compile(r'[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_+-]+)*')


def parse_sets(items) -> dict:
    """
    ``KEY=VALUE`` strings -> dict, values parsed as YAML scalars.

    A key that is not a dotted name, or a value that is not YAML, is a
    UsageError naming the item (one line).
    """
    out = {}
    for item in items or ():
        if '=' not in item:
            raise UsageError(f'--set {item!r}: expected KEY=VALUE')
        key, value = item.split('=', 1)
        if not KEY.fullmatch(key.strip()):
            raise UsageError(f'--set {item!r}: the key {key!r} must be a dotted name such as '
                             'controller.gains.a1')
        try:
            parsed = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
            raise UsageError(f'--set {item!r}: the value is not valid YAML ({problem})') from None
        if isinstance(parsed, str):      # YAML 1.1 reads 1e5 as a string
            try:
                parsed = float(parsed)
            except ValueError:
                pass
        out[key.strip()] = parsed
    return out


def params_overrides(path) -> dict:
    """Turn a ftdotc_node parameter file into scenario overrides ``controller.<name>``."""
    from eha_control.control.param_files import load_params_file
    from eha_control.control.params import controller_part

    if path is None:
        return {}
    try:
        return {'controller.' + k: v
                for k, v in controller_part(load_params_file(path)).items()}
    except (OSError, ValueError) as exc:
        raise UsageError(f'--params {path}: {exc}') from None


def writable_dir(option: str, value, directory: Path) -> None:
    """Create ``directory`` for ``option value``; refuse one that cannot be written."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f'{option} {value}: cannot create {directory} '
                         f'({exc.strerror or exc}); nothing was run') from None
    if not os.access(directory, os.W_OK | os.X_OK):
        raise UsageError(f'{option} {value}: directory {directory} is not writable; '
                         'nothing was run')
