"""Recorded runs and serialized messages, read and written without ROS.

- :mod:`~isoglide_ros.io.cdr`: sensor_msgs/JointState (and the setpoint's JointTrajectory)
  as DDS carries them, the package's one JointState decoder;
- :mod:`~isoglide_ros.io.bags`: rosbag2 directories (MCAP, sqlite3), written and read;
- :mod:`~isoglide_ros.io.csv_runs`: runs as CSV files;
- :mod:`~isoglide_ros.io.run_data`: a run's joint states (RunData), whatever the file;
- :mod:`~isoglide_ros.io.run_files`: read_run, from a bag or a CSV file;
- :mod:`~isoglide_ros.io.recovery`: bags a crash cut short, read to their last complete
  chunk and rewritten complete (``record --recover``).

rosbags is imported when a bag is opened; rclpy only to read a JointState of another
encoding than little-endian CDR.
"""

from isoglide_ros.io.bags import (
    DEFAULT_TOPIC, JOINT_STATE, STORAGES, BagWriter, bag_messages, message_definition,
    read_joint_states)
from isoglide_ros.io.cdr import (
    JointStateFields, JointStateReader, JointStateWriter, SetpointTrajectoryWriter,
    read_joint_state, read_stamp)
from isoglide_ros.io.csv_runs import csv_header, read_csv, write_csv
from isoglide_ros.io.run_data import FIELDS, UNITS, RunData
from isoglide_ros.io.recovery import recover_bag, scan_bag
from isoglide_ros.io.run_files import read_run

__all__ = [
    'DEFAULT_TOPIC', 'FIELDS', 'JOINT_STATE', 'STORAGES', 'UNITS', 'BagWriter',
    'JointStateFields', 'JointStateReader', 'JointStateWriter', 'RunData',
    'SetpointTrajectoryWriter', 'bag_messages', 'csv_header', 'message_definition',
    'read_csv', 'read_joint_state', 'read_joint_states', 'read_run', 'read_stamp',
    'recover_bag', 'scan_bag', 'write_csv',
]
