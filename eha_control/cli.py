# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The ``eha`` command line: one sub-command per module in ``eha_control.commands``.

Each command module defines ``register(subparsers)``, which adds its parser and
sets ``func`` (a callable taking the parsed args and returning an exit code).
Modules import heavy dependencies (rclpy, matplotlib) inside ``func`` so that
``eha --help`` and the ROS-free commands start fast.

Every user error is one line on stderr, ``eha <command>: error: ...`` naming
the argument, the value and the rule, and exit code 2: the UsageError and
ValueError of a command, and argparse's own errors (a bad choice, a value of
the wrong type, an unknown argument), which argparse would print after a
usage block.
"""

import argparse
import importlib
import sys
from typing import Optional

from eha_control import __version__
from eha_control.errors import UsageError

COMMAND_MODULES = (
    'scenarios', 'simulate', 'demo', 'check_driver',
    'analyze', 'compare', 'replay_observer',
    'compare_controllers', 'tune', 'bench', 'robustness', 'identify',
)


class Parser(argparse.ArgumentParser):
    """argparse with the project's rule for usage errors: one line, exit 2."""

    def error(self, message: str):
        """Print ``<prog>: error: <message>`` (no usage block) and exit 2."""
        self.exit(2, f'{self.prog}: error: {message} (see {self.prog} --help)\n')


def build_parser(command: Optional[str] = None) -> argparse.ArgumentParser:
    """
    Return the parser of every sub-command, or of ``command``'s alone.

    A run imports its own command's module only: each module imports its
    dependencies (rosbags, scipy, ...) at the top, and importing all of them
    cost a short ``eha simulate`` more than its simulation (docs/benchmarks.md).
    An unknown ``command`` gets them all, for the error and the help.
    """
    names = COMMAND_MODULES
    if command is not None and command.replace('-', '_') in COMMAND_MODULES:
        names = (command.replace('-', '_'),)
    parser = Parser(
        prog='eha', description='FT-DOTC control of an electro-hydraulic actuator.')
    parser.add_argument('--version', action='version', version=__version__)
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    for name in names:
        try:
            module = importlib.import_module('eha_control.commands.' + name)
        except ModuleNotFoundError as exc:
            if exc.name == 'eha_control.commands.' + name:
                continue  # command not part of this build
            raise
        module.register(sub)
    return parser


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(next((a for a in argv if not a.startswith('-')), None))
    args, extra = parser.parse_known_args(argv)
    if extra:     # blame the sub-command they were given to
        commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        where = commands.choices.get(args.command, parser) if args.command else parser
        where.error(f'unrecognized arguments: {" ".join(extra)}')
    if not getattr(args, 'func', None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (UsageError, ValueError) as exc:
        print(f'eha {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:   # a file or directory given on the command line
        where = f': {exc.filename}' if exc.filename else ''
        print(f'eha {args.command}: error{where}: {exc.strerror or exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'eha {args.command}: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
