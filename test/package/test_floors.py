# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Imports run down the floors of docs/layout.md: none up, none sideways.

Each module is in a room (a folder of the package, or a file at its root)
on a floor; a module imports only from its own room or from rooms on lower
floors, at the top of the file or inside a function alike.  So the control
core and the data formats never import what uses them, and no two rooms
import each other.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FLOORS = {
    'eha_control/__main__.py': 8, 'eha_control/cli.py': 7,    # cli loads the commands by name
    'eha_control/commands': 6,
    'eha_control/nodes': 5, 'eha_control/studies': 5,
    'eha_sim': 4,
    'eha_control/analysis': 3, 'eha_control/identification': 3, 'eha_control/options.py': 3,
    'eha_control/control': 2, 'eha_control/bag': 2,
    'eha_control/contract.py': 1, 'eha_control/trajectory.py': 1, 'eha_control/tables.py': 1,
    'eha_control/resources.py': 1, 'eha_control/progress.py': 1, 'eha_control/errors.py': 1,
    'eha_control/__init__.py': 1,
}


def _room(path: str) -> str:
    """Return the room of a module's path (relative to the repository, with .py)."""
    rooms = [r for r in FLOORS if path == r or path.startswith(r + '/')]
    assert rooms, f'{path}: in no room of FLOORS (add it, on its floor)'
    return max(rooms, key=len)


def _module_path(name: str) -> str:
    """Return the path of module ``name`` (dotted) of this tree: a file or a package."""
    base = ROOT.joinpath(*name.split('.'))
    if (base / '__init__.py').is_file():
        return str((base / '__init__.py').relative_to(ROOT))
    return str(base.with_suffix('.py').relative_to(ROOT))


def _imports(path: Path):
    """Yield (line, module path) of every import of this tree's packages in ``path``."""
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            # from package import module: the module; from module import name: the module
            names = [f'{node.module}.{a.name}'
                     if ROOT.joinpath(*f'{node.module}.{a.name}'.split('.')).with_suffix(
                         '.py').is_file() else node.module for a in node.names]
        else:
            continue
        for name in names:
            if name.split('.')[0] in ('eha_control', 'eha_sim'):
                yield node.lineno, _module_path(name)


def _modules():
    return sorted(p for top in ('eha_control', 'eha_sim') for p in (ROOT / top).rglob('*.py')
                  if not p.name.startswith('_built'))


def _wrong(source: str, target: str) -> bool:
    """Return True if ``source`` may not import ``target``: up or sideways to another room."""
    room, other = _room(source), _room(target)
    return other != room and FLOORS[other] >= FLOORS[room]


def test_every_import_runs_down_a_floor():
    modules = _modules()
    assert len(modules) > 60
    wrong = [f'{path.relative_to(ROOT)}:{line} imports {target}' for path in modules
             for line, target in _imports(path) if _wrong(str(path.relative_to(ROOT)), target)]
    assert not wrong, 'imports that do not run down a floor:\n' + '\n'.join(wrong)


@pytest.mark.parametrize('source, target', [
    # the imports that ran up before the trajectory, the excitation and the campaign moved
    ('eha_control/bag/align.py', 'eha_control/analysis/trajectory.py'),
    ('eha_control/control/controllers.py', 'eha_control/identification/experiment.py'),
    ('eha_control/analysis/campaign.py', 'eha_control/studies/executor.py'),
    ('eha_control/control/params.py', 'eha_sim/params.py'),
])
def test_an_import_up_is_refused_and_down_is_not(source, target):
    assert _wrong(source, target)
    assert not _wrong(target, source)


def test_an_import_sideways_is_refused_both_ways():
    assert _wrong('eha_control/nodes/rt.py', 'eha_control/studies/executor.py')
    assert _wrong('eha_control/studies/executor.py', 'eha_control/nodes/rt.py')
