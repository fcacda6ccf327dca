# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The tables the package prints and writes: aligned text and Markdown.

``text_table`` serves every table the ``eha`` commands print (metrics,
estimates, checks, rankings, the supervisor's record) and those written as
comments into the YAML files they write; ``markdown_table`` every table in a
report (``compare.md``, ``campaign.md``, ``robustness.md`` ...).  Cells are
text already: each caller formats its own numbers.
"""

from typing import Optional, Sequence


def text_table(rows: Sequence[Sequence[str]], header: Optional[Sequence[str]] = None,
               align: str = '', widths: Sequence[int] = (), gap: str = '  ',
               indent: str = '') -> str:
    """
    Return ``rows`` (and ``header`` above them) as aligned columns, one line each.

    A column is as wide as its widest cell, or ``widths[i]`` if that is wider;
    ``align[i]`` is ``'<'`` (the default) or ``'>'``.  Columns are joined by
    ``gap`` and each line starts with ``indent``; trailing spaces are dropped,
    so a last column left-aligned is not padded.
    """
    table = ([list(header)] if header is not None else []) + [list(r) for r in rows]
    if not table:
        return ''
    count = max(len(r) for r in table)
    table = [r + [''] * (count - len(r)) for r in table]
    width = [max([len(r[i]) for r in table] + [widths[i] if i < len(widths) else 0])
             for i in range(count)]
    side = align.ljust(count, '<')
    return '\n'.join(
        (indent + gap.join(cell.rjust(w) if s == '>' else cell.ljust(w)
                           for cell, w, s in zip(r, width, side))).rstrip()
        for r in table)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """Return a Markdown table: the header, its rule, one line per row (cells as given)."""
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    lines += ['| ' + ' | '.join(r) + ' |' for r in rows]
    return '\n'.join(lines)
