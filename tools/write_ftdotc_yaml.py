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
Regenerate config/ftdotc.yaml from eha_control.control.params.DEFAULT_PARAMS.

The file is the node's parameter file and documents the defaults; a test
checks that the two agree, so change DEFAULT_PARAMS and run this script.
"""

from pathlib import Path

import yaml

from eha_control.control.params import DEFAULT_PARAMS, nest

HEADER = """\
# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (see setup.py for the full text).
#
# Parameters of ftdotc_node:
#   ros2 run eha_control ftdotc_node --ros-args --params-file config/ftdotc.yaml
# The offline simulator reads the same file.  Generated from
# eha_control/control/params.py by tools/write_ftdotc_yaml.py; docs/derivation.md
# explains every gain and docs/parameters.md the model values.
"""


if __name__ == '__main__':
    out = Path(__file__).resolve().parent.parent / 'config' / 'ftdotc.yaml'
    body = yaml.safe_dump({'ftdotc_node': {'ros__parameters': nest(DEFAULT_PARAMS)}},
                          sort_keys=False)
    out.write_text(HEADER + body)
    print(f'wrote {out}')
