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
Former names that still work for one release, each saying which name replaced it.

Issue 10 gave every concept one word (``loop`` for lockstep/realtime, ``speed``
for replay pacing); users' scripts keep the old spelling until the next release.
"""

import argparse
import sys


def message(old: str, new: str) -> str:
    """Return the one-line notice for a former name."""
    return f'{old} is deprecated, use {new} (the old name goes in the next release)'


class DeprecatedOption(argparse.Action):
    """A former option name: stores into the new option's ``dest`` and warns on stderr."""

    def __init__(self, option_strings, dest, new: str, **kwargs):
        kwargs.setdefault('help', argparse.SUPPRESS)
        kwargs.setdefault('default', argparse.SUPPRESS)
        super().__init__(option_strings, dest, **kwargs)
        self.new = new

    def __call__(self, parser, namespace, values, option_string=None):
        print(f'{parser.prog}: warning: {message(option_string, self.new)}', file=sys.stderr,
              flush=True)
        setattr(namespace, self.dest, values)
