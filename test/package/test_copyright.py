# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
ament_copyright: every file opens with its short licence header.

Python files, which ament_copyright reads: the copyright line and the Apache
2.0 notice in six lines (tools/licence_header.txt), the shortest header it
recognises (it matches the notice's words, so the SPDX line alone is no
licence to it), then the module docstring.  Every other file (YAML, shell,
XML): the copyright line and ``SPDX-License-Identifier: Apache-2.0``.
ament_copyright is not on PyPI; where it is installed (a lab machine with
/opt/ros/jazzy) its own check runs as well.
"""

from pathlib import Path
import subprocess

import pytest

ROOT = Path(__file__).resolve().parents[2]
COPYRIGHT = 'Copyright 2026 The eha_control authors'
SPDX = 'SPDX-License-Identifier: Apache-2.0'
PY_HEADER = (ROOT / 'tools' / 'licence_header.txt').read_text()
# the notice ament_copyright's apache2 template holds, as it compares it: white space folded
NOTICE = ('Licensed under the Apache License, Version 2.0 (the "License"); you may not use '
          'this file except in compliance with the License. You may obtain a copy of the '
          'License at http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable '
          'law or agreed to in writing, software distributed under the License is distributed '
          'on an "AS IS" BASIS, WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or '
          'implied. See the License for the specific language governing permissions and '
          'limitations under the License.')
SPDX_HEADER = {'.yaml': f'# {COPYRIGHT}\n# {SPDX}\n', '.sh': f'# {COPYRIGHT}\n# {SPDX}\n',
               '.xml': f'<!-- {COPYRIGHT} -->\n<!-- {SPDX} -->\n'}
SKIPPED = {'setup.py', 'package.xml'}    # ament_copyright skips them too


def _kind(path: Path) -> str:
    """Return the file's kind as its suffix (a script without one, .ci/run: '.sh')."""
    return path.suffix or ('.sh' if path.read_text().startswith('#!/usr/bin/env bash') else '')


def _checked():
    """Return the tracked files that carry a header: Python, YAML, shell, XML."""
    out = subprocess.run(['git', 'ls-files'], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip('not a git checkout')
    paths = [ROOT / p for p in out.stdout.splitlines()]
    return [p for p in paths if p.is_file() and p.name not in SKIPPED and p.stat().st_size
            and _kind(p) in ('.py', *SPDX_HEADER)]


def _opening(path: Path) -> str:
    """Return the text after a shebang or XML declaration line."""
    text = path.read_text()
    first, _, rest = text.partition('\n')
    return rest if first.startswith(('#!', '<?xml')) else text


def _headed(path: Path) -> bool:
    """Return True if ``path`` opens with its header (the docstring under it, in Python)."""
    text = _opening(path)
    if _kind(path) == '.py':
        return text.startswith(PY_HEADER + '"""')
    return text.startswith(SPDX_HEADER[_kind(path)])


def test_the_python_header_is_the_notice_ament_copyright_reads():
    lines = PY_HEADER.splitlines()
    assert lines[0] == f'# {COPYRIGHT}'
    assert all(line.startswith('# ') and len(line) <= 99 for line in lines)
    assert ' '.join(' '.join(line[2:] for line in lines[1:]).split()) == NOTICE


@pytest.mark.linter
def test_copyright():
    try:
        from ament_copyright.main import main
    except ImportError:
        main = None
    if main is not None:
        assert main(argv=['.', 'test']) == 0, 'Found errors'
    files = _checked()
    unheaded = [str(p.relative_to(ROOT)) for p in files if not _headed(p)]
    assert not unheaded, f'files without the short licence header: {unheaded}'
    assert len([p for p in files if p.suffix == '.py']) > 100, 'suspiciously few files'
    licence = (ROOT / 'LICENSE').read_text()
    assert 'Apache License' in licence and 'Version 2.0, January 2004' in licence
