# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
ROS 2 parameter files, read as rcl reads them: sections, wildcards, scalar types.

``load_params_file`` returns the flat parameters a node gets from a file
(``ftdotc_node --params-file``, the offline simulator, the commands that take
one); ``read_params_tree`` the file's YAML tree.  rclpy's
``parameter_dict_from_yaml_file`` gives other answers (it puts ``/**`` first
whatever the file order, types scalars as PyYAML does, and refuses nothing
misdirected: test/control/test_params_files.py), and the control core stays ROS-free.
"""

import math
from pathlib import Path
import re
from typing import Any, Dict, Optional

import yaml

from eha_control.control.params import flatten
from eha_control.resources import read_yaml

_TRUE = {'y', 'Y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON'}
_FALSE = {'n', 'N', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off', 'OFF'}
_INT = re.compile(r'[+-]?(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)\Z')          # strtol, base 0
_FLOAT = re.compile(r'[+-]?((\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|inf(inity)?|nan)\Z', re.I)
_HEX_FLOAT = re.compile(r'[+-]?0[xX]([0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)'
                        r'([pP][+-]?\d+)?\Z')
_YAML_INF_NAN = re.compile(r'[+-]?\.(inf|Inf|INF)\Z|\.(nan|NaN|NAN)\Z')


def _rcl_scalar(text: str):
    """Type an unquoted scalar as rcl's parser does (``1e5`` is a double, ``~`` a string)."""
    if text in _TRUE or text in _FALSE:
        return text in _TRUE
    if _INT.match(text):
        digits = text.lstrip('+-')
        base = (16 if digits[:2] in ('0x', '0X') else
                8 if digits.startswith('0') and len(digits) > 1 else 10)
        value = int(digits, base) * (-1 if text.startswith('-') else 1)
        if -2 ** 63 <= value < 2 ** 63:
            return value          # out of int64 range strtol fails and strtod reads it
    if _YAML_INF_NAN.match(text):
        return float(text.replace('.', ''))
    if _FLOAT.match(text) or _HEX_FLOAT.match(text):
        number = float.fromhex(text) if _HEX_FLOAT.match(text) else float(text)
        if not math.isinf(number) or 'inf' in text.lower():
            return number         # an overflow (1e400) is ERANGE: rcl keeps the string
    return text


class _RclLoader(yaml.SafeLoader):
    """YAML with rcl's types: plain scalars through _rcl_scalar, keys as written."""

    yaml_implicit_resolvers: Dict[Any, Any] = {}   # every plain scalar arrives as a string

    def construct_mapping(self, node, deep=False):
        return {k.value if isinstance(k, yaml.ScalarNode) else self.construct_object(k, deep):
                self.construct_object(v, deep) for k, v in node.value}


def _construct_scalar(loader, node):
    if node.style is None and node.value == '':
        raise ValueError(f'no value at line {node.start_mark.line + 1}')
    return node.value if node.style else _rcl_scalar(node.value)


_RclLoader.add_constructor('tag:yaml.org,2002:str', _construct_scalar)


def _sections(tree: dict, namespace: str = ''):
    """Yield (node name, parameters) of a parameter file; a name may nest in namespaces."""
    for key, body in tree.items():
        name = f'{namespace}/{str(key).lstrip("/")}' if namespace else str(key)
        if not isinstance(body, dict) or not body:
            raise ValueError(f'section {name!r} holds no ros__parameters')
        if 'ros__parameters' not in body:
            yield from _sections(body, name)
        elif set(body) != {'ros__parameters'}:
            raise ValueError(f'section {name!r}: ros__parameters must be its only key')
        elif not isinstance(body['ros__parameters'] or {}, dict):
            raise ValueError(f'section {name!r}: ros__parameters must be a mapping of names '
                             f"to values, not {body['ros__parameters']!r}")
        else:
            yield name, body['ros__parameters'] or {}


def _section_matches(section: str, fqn: str) -> bool:
    """Match a section name as rcl does: ``/**`` any number of tokens, ``/*`` one."""
    tokens = (section if section.startswith('/') else '/' + section).split('/')[1:]
    pattern = ''.join('(/[^/]+)*' if t == '**' else '/[^/]+' if t == '*' else '/' + re.escape(t)
                      for t in tokens)
    return re.fullmatch(pattern, fqn) is not None


def _check_sequences(path, flat_params: Dict[str, object]) -> None:
    for name, value in flat_params.items():
        if isinstance(value, list):
            kinds = {type(v) for v in value}
            if not value or len(kinds) > 1 or not kinds <= {bool, int, float, str}:
                raise ValueError(f'{path}: {name}: a parameter list needs elements of one '
                                 f'type (rcl refuses {value!r})')


NODE_FQN = '/eha/ftdotc_node'    # where ftdotc_node runs unless -r __ns:= moves it


def _misdirected(section: str, fqn: str) -> Optional[str]:
    """Return why rcl would skip ``section`` although it names the node, else None."""
    # only the bare node name: a section for another fully qualified name is
    # another rig's in a shared file
    name = fqn.rsplit('/', 1)[-1]
    if section.strip('/') != name or _section_matches(section, fqn):
        return None
    return (f'section {section!r} is for /{name}, not this node {fqn}: rcl would ignore it '
            f'(write "/**/{name}:" or "{fqn}:")')


def _load_rcl(data: bytes):
    return yaml.load(data, Loader=_RclLoader)


def read_params_tree(path) -> dict:
    """Return a parameter file's YAML tree; ValueError naming the file if it is not one."""
    try:
        tree = read_yaml(Path(path), _load_rcl) or {}
    except OSError as exc:
        raise ValueError(f'{path}: cannot be read ({exc.strerror or exc})') from None
    except (yaml.YAMLError, ValueError) as exc:
        raise ValueError(f'{path}: not a YAML parameter file ({str(exc).splitlines()[0]})') \
            from None
    if not isinstance(tree, dict):
        raise ValueError(f'{path}: a parameter file is a mapping of node names')
    return tree


def load_params_file(path, node: str = NODE_FQN) -> Dict[str, object]:
    """
    Read a ROS 2 parameter file: the flat parameters the node ``node`` gets from it.

    As rcl: every section whose name matches the node's fully qualified name
    (``/eha/ftdotc_node``, ``/**``, ``/**/ftdotc_node``, ``/*/ftdotc_node``)
    applies, in file order, a later one overriding an earlier one; scalars are
    typed as rcl types them.  A file that sets nothing for the node is refused,
    and so is a section that names the node in another namespace (bare
    ``ftdotc_node:`` is ``/ftdotc_node``), which rcl would silently skip.
    """
    fqn = node if node.startswith('/') else '/' + node
    tree = read_params_tree(path)
    try:
        out: Dict[str, object] = {}
        matched = False
        for section, parameters in _sections(tree):
            if _section_matches(section, fqn):
                matched = True
                out.update(flatten(parameters))
            elif _misdirected(section, fqn):
                raise ValueError(_misdirected(section, fqn))
    except (yaml.YAMLError, ValueError) as exc:
        raise ValueError(f'{path}: {str(exc).splitlines()[0]}') from None
    if not matched:
        raise ValueError(f'{path}: no section for {fqn} (such as "/**/{fqn.rsplit("/", 1)[-1]}:" '
                         'or "/**:" with ros__parameters)')
    _check_sequences(path, out)
    return out
