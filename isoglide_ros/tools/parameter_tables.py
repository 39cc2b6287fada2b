"""doc/nodes.md's parameter tables, generated from the schemas (settings.py, model/params.py).

    python -m isoglide_ros.tools.parameter_tables            # rewrite the tables in place
    python -m isoglide_ros.tools.parameter_tables --check    # exit 1 if a table is stale

Each table stands between ``<!-- BEGIN parameters NAME ... -->`` and ``<!-- END parameters
NAME -->``, NAME one of the nodes of settings.NODE_SETTINGS or ``robot``. A default is
written once, in the schema: a test checks that the file is what this writes.
"""

import argparse
import re
import sys
from pathlib import Path
from typing import Any

from isoglide_ros.model.params import RobotParams
from isoglide_ros.schema import ParameterSpec, parameter_specs
from isoglide_ros.settings import NODE_SETTINGS

DOC = Path(__file__).resolve().parents[2] / 'doc' / 'nodes.md'
GENERATOR = 'python -m isoglide_ros.tools.parameter_tables'
BLOCK = re.compile(r'(<!-- BEGIN parameters (\w+)[^\n]*-->\n)(.*?)(<!-- END parameters \2 -->)',
                   re.S)


def schemas() -> dict:
    """Table name -> its schema class."""
    return {**NODE_SETTINGS, 'robot': RobotParams}


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:g}'
    if isinstance(value, list):
        return '[' + ', '.join(_value(v) for v in value) + ']' if value else '[]'
    return str(value)


def table(cls: type) -> str:
    """The Markdown table of a schema's parameters, in the schema's order."""
    rows = ['| parameter | default | allowed | at runtime | what it is |',
            '| --- | --- | --- | --- | --- |']
    for spec in parameter_specs(cls):
        rows.append(_row(spec))
    return '\n'.join(rows) + '\n'


def _row(spec: ParameterSpec) -> str:
    unit = '' if spec.unit == '-' else f' [{spec.unit}]'
    runtime = 'no (read-only)' if spec.read_only else 'yes'
    description = spec.description.replace('|', '\\|')
    return (f'| `{spec.name}`{unit} | {_value(spec.default)} | {spec.constraint} | '
            f'{runtime} | {description} |')


def render(text: str) -> str:
    """`text` with every parameter table regenerated.

    Raises:
        KeyError: a block names no schema.
    """
    known = schemas()

    def replace(match: re.Match) -> str:
        return match.group(1) + table(known[match.group(2)]) + match.group(4)

    return BLOCK.sub(replace, text)


def blocks(text: str) -> list:
    """The names of the parameter tables in `text`, in order."""
    return [match.group(2) for match in BLOCK.finditer(text)]


def main(argv: Any = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('path', nargs='?', default=str(DOC), help='the Markdown file')
    parser.add_argument('--check', action='store_true',
                        help='only check: exit 1 (and say which) if a table is stale')
    args = parser.parse_args(argv)
    path = Path(args.path)
    text = path.read_text(encoding='utf-8')
    new = render(text)
    if args.check:
        if new != text:
            print(f'{path}: parameter tables are stale; run {GENERATOR}', file=sys.stderr)
            return 1
        return 0
    path.write_text(new, encoding='utf-8')
    print(f'{path}: {len(blocks(new))} tables ({", ".join(blocks(new))})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
