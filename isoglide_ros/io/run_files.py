"""A recorded run from whichever file holds it: a rosbag2 directory (or its .mcap/.db3
storage file) or a CSV file."""

import glob
import os
from collections.abc import Sequence

from isoglide_ros.errors import IdentificationError
from isoglide_ros.io.bags import DEFAULT_TOPIC, read_joint_states
from isoglide_ros.io.csv_runs import read_csv
from isoglide_ros.io.run_data import RunData


def read_run(path: str | os.PathLike[str], joint_names: Sequence[str],
             topic: str = DEFAULT_TOPIC) -> RunData:
    """A run from a bag directory (or its .mcap/.db3 file) or a .csv file: RunData.

    A bag folder without metadata.yaml (a recording that was not closed) is read to its
    last complete chunk, with a warning in the RunData (io.bags.read_joint_states).

    Raises:
        IdentificationError: as read_joint_states and read_csv; 'input' for a path that is
            neither.
    """
    path = str(path)
    if os.path.isfile(path) and path.lower().endswith('.csv'):
        return read_csv(path, joint_names)
    if os.path.isfile(path) and path.endswith(('.mcap', '.db3')):
        path = os.path.dirname(path) or '.'
    if not os.path.isdir(path):
        raise IdentificationError('input', f'{path}: no such bag directory or CSV file')
    if not os.path.isfile(os.path.join(path, 'metadata.yaml')) and not (
            glob.glob(os.path.join(path, '*.mcap')) + glob.glob(os.path.join(path, '*.db3'))):
        raise IdentificationError('input', f'{path}: no metadata.yaml and no .mcap or .db3 '
                                  'file: not a rosbag2 directory')
    return read_joint_states(path, joint_names, topic)


__all__ = ['read_run']
