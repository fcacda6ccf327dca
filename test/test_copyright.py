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
ament_copyright: every source file carries the licence header.

ament_copyright is not on PyPI; where it is installed (a lab machine with
/opt/ros/jazzy) its own check runs, elsewhere the same rule is checked here.
"""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CHECKED = ('*.py', '*.yaml', '*.sh')
SKIP_DIRS = {'.venv', 'build', 'install', 'log', '.git', '__pycache__', 'runs'}


def _files():
    for pattern in CHECKED:
        for path in ROOT.rglob(pattern):
            if SKIP_DIRS.intersection(path.relative_to(ROOT).parts):
                continue
            if path.name == 'setup.py' and (path.parent / 'package.xml').exists():
                continue   # ament_copyright skips the package-level setup.py
            if path.stat().st_size == 0:
                continue   # and empty files
            yield path


@pytest.mark.linter
def test_copyright():
    try:
        from ament_copyright.main import main
    except ImportError:
        main = None
    if main is not None:
        assert main(argv=['.', 'test']) == 0, 'Found errors'
        return
    missing = [str(p.relative_to(ROOT)) for p in _files()
               if 'Copyright' not in p.read_text()[:600]
               or 'Apache License' not in p.read_text()[:1200]]
    assert not missing, f'files without the licence header: {missing}'
    licence = (ROOT / 'LICENSE').read_text()
    assert 'Apache License' in licence and 'Version 2.0, January 2004' in licence
    assert len(list(_files())) > 20, 'the check found suspiciously few files'
