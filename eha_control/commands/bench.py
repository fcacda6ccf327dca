# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""``eha bench``: controller step times, simulator speed, batch throughput, ROS loop."""

import json
import sys


def register(sub) -> None:
    """Add the ``bench`` sub-command."""
    p = sub.add_parser('bench', help='measure the software: step times, simulator, batch, ROS')
    p.add_argument('--json', action='store_true', help='print one JSON object on stdout')
    p.add_argument('--quick', action='store_true', help='shorter measurements (smoke test)')
    p.add_argument('--no-ros', action='store_true', help='skip the eha demo measurement')
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the benchmark and print it (Markdown, or JSON)."""
    from eha_control.studies.benchmark import bench, format_report

    def say(text: str) -> None:
        print(f'eha bench: {text} ...', file=sys.stderr, flush=True)

    doc = bench(quick=args.quick, ros=not args.no_ros, progress=say)
    if args.json:
        print(json.dumps(doc))
    else:
        print(format_report(doc))
    return 0
