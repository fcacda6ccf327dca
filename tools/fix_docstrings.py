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
Move multi-line docstring summaries to the second line (ament_pep257's D213).

Usage: python tools/fix_docstrings.py FILE...
"""

import re
import sys

OPEN = re.compile(r'^(\s*)"""(\S.*)$')


def fix(text: str) -> str:
    """Return text with every multi-line docstring opening on its own line."""
    out = []
    for line in text.split('\n'):
        m = OPEN.match(line)
        if m and not m.group(2).endswith('"""'):
            out.append(m.group(1) + '"""')
            out.append(m.group(1) + m.group(2))
        else:
            out.append(line)
    return '\n'.join(out)


if __name__ == '__main__':
    for name in sys.argv[1:]:
        with open(name) as f:
            text = f.read()
        new = fix(text)
        if new != text:
            with open(name, 'w') as f:
                f.write(new)
            print('fixed', name)
