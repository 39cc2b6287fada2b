"""Recorded runs as CSV files: t, then position, velocity and effort of each joint (no ROS).

:func:`write_csv` writes a RunData; :func:`read_csv` reads that layout and what PlotJuggler
exports (``/joint_states/<joint>/position``). Bad input raises IdentificationError naming
the file, the line and the column, with its `kind`.
"""

import csv
import os
import re
from collections.abc import Sequence

import numpy as np

from isoglide_ros.errors import IdentificationError
from isoglide_ros.io.run_data import FIELDS, UNITS, RunData

TIME_COLUMNS = ('t', 'time', '__time')


def csv_header(joint_names: Sequence[str]) -> list[str]:
    """The column names of write_csv: 't [s]', then '<joint>/<field> [unit]'."""
    return ['t [s]'] + [f'{j}/{f} [{UNITS[f]}]' for f in FIELDS for j in joint_names]


def write_csv(path: str | os.PathLike[str], run: RunData) -> None:
    """Write RunData as CSV: t, then position, velocity and effort of each joint."""
    rows = np.column_stack([run.t, run.q, run.qd, run.effort])
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        stream.write(','.join(csv_header(run.joint_names)) + '\n')
        np.savetxt(stream, rows, delimiter=',', fmt='%.17g')


def read_csv(path: str | os.PathLike[str], joint_names: Sequence[str]) -> RunData:
    """RunData from a CSV file: a header row naming a time column ('t', 'time' or
    '__time') and, for each joint, columns ending in '<joint>/position', '/velocity' and
    '/effort' (units in brackets are ignored; PlotJuggler's '/joint_states/<joint>/position'
    works too). SI units.

    Raises:
        IdentificationError: 'input' (unreadable, no header) or 'data' (a column missing, a
            value not a finite number).
    """
    try:
        with open(path, newline='', encoding='utf-8') as stream:
            rows = list(csv.reader(stream))
    except (OSError, UnicodeDecodeError) as error:
        raise IdentificationError('input', f'{path}: cannot read the CSV file: {error}') \
            from None
    if not rows:
        raise IdentificationError('input', f'{path}: empty CSV file')
    header = [re.sub(r'\s*\[.*\]\s*$', '', h).strip() for h in rows[0]]
    time_columns = [i for i, h in enumerate(header) if h in TIME_COLUMNS]
    if not time_columns:
        raise IdentificationError('input', f'{path}: no time column (t, time or __time) in '
                                  f'the header {rows[0]}')
    columns = [time_columns[0]]
    for field in FIELDS:
        for joint in joint_names:
            matches = [i for i, h in enumerate(header)
                       if h == f'{joint}/{field}' or h.endswith(f'/{joint}/{field}')]
            if not matches:
                raise IdentificationError('data', f'{path}: no column {joint}/{field} (joint '
                                          f'{joint!r} missing or its {field} absent)')
            columns.append(matches[0])
    values = []
    for number, row in enumerate(rows[1:], start=2):   # the file's line numbers
        if not row:
            continue
        try:
            values.append([float(row[i]) for i in columns])
        except (ValueError, IndexError):
            bad = next(i for i in columns if i >= len(row) or not _is_number(row[i]))
            cell = f'{row[bad]!r} is not a number' if bad < len(row) else 'no value (short row)'
            raise IdentificationError('data', f'{path}: line {number}, column '
                                      f'{rows[0][bad]!r}: {cell}') from None
    table = np.array(values, dtype=float).reshape(-1, len(columns))
    if not np.isfinite(table).all():
        row_index = int(np.argwhere(~np.isfinite(table))[0, 0])
        raise IdentificationError('data', f'{path}: data row {row_index + 1} holds a value '
                                  f'that is not finite')
    if not len(table):
        raise IdentificationError('samples', f'{path}: no data rows')
    t = table[:, 0]
    data = table[:, 1:].reshape(-1, 3, len(joint_names))
    return RunData(t - t[0], data[:, 0], data[:, 1], data[:, 2], tuple(joint_names),
                   str(path))


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


__all__ = ['csv_header', 'read_csv', 'write_csv']
