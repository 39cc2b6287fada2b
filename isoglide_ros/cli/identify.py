"""`identify` / ``ros2 run isoglide_ros identify``: tune the parameter file from a recorded run.

    identify --bag RUN_DIR [--topic /joint_states] --params-file nominal.yaml \\
        --output identified.yaml
    identify --csv run.csv --params-file nominal.yaml --output identified.yaml

Reads the joint states of a run (a rosbag2 directory, MCAP or sqlite3, as ``ros2 bag
record`` or this package's ``record`` writes it; or a CSV file), identifies the base
parameters of the robot's masses, centres of mass, inertias and friction
(isoglide_ros.identification.fit), and writes a complete parameter file that every node and
RobotParams.from_yaml load, with a PNG of measured vs predicted forces. The report table
goes to the terminal. Nothing is written unless the identification succeeds.

Exit status: 0 done; 1 the nominal parameter file is invalid or a file cannot be written;
2 usage; 3 the run cannot be read or lacks the topic; 4 its data are incomplete (a joint
missing, no efforts, values not finite, states out of the workspace); 5 too few samples;
6 too little excitation.
"""

import argparse
import datetime
import os
import sys
import tempfile
from collections.abc import Sequence

from isoglide_ros.errors import IdentificationError, IsoglideError
from isoglide_ros.identification.fit import (
    CUTOFF, FILTER_ORDER, Identification, identify, write_params_file)
from isoglide_ros.identification.report import plot_forces, report_text
from isoglide_ros.model.params import RobotParams
from isoglide_ros.io.bags import DEFAULT_TOPIC
from isoglide_ros.io.csv_runs import read_csv
from isoglide_ros.io.run_files import read_run

EXIT_PARAMETERS = 1


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='identify', description='Identify the robot\'s inertial and friction '
        'parameters from a recorded run and write the tuned parameter file.',
        epilog='exit status: 0 done, 1 bad parameter file or unwritable output, 2 usage, '
        '3 unreadable run or topic missing, 4 incomplete data, 5 too few samples, '
        '6 too little excitation', formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument('--bag', metavar='RUN_DIR', help='rosbag2 directory (MCAP or sqlite3)')
    source.add_argument('--csv', metavar='FILE', help='CSV file: t, then per joint '
                        '<joint>/position, <joint>/velocity, <joint>/effort (SI units)')
    parser.add_argument('--topic', default=DEFAULT_TOPIC,
                        help=f'sensor_msgs/JointState topic of the bag (default {DEFAULT_TOPIC})')
    parser.add_argument('--params-file', required=True, metavar='NOMINAL_YAML',
                        help='the nominal parameter file (geometry, friction bands and what '
                             'the data cannot identify come from it)')
    parser.add_argument('--node', help='node section of the parameter file to overlay on /** '
                        '(default: /** alone)')
    parser.add_argument('--output', required=True, metavar='IDENTIFIED_YAML',
                        help='the parameter file to write')
    parser.add_argument('--plot', help='PNG of measured vs predicted forces (default: the '
                        'output with .png)')
    parser.add_argument('--cutoff', type=float, default=CUTOFF,
                        help=f'cut-off of the zero-phase low-pass filter [Hz] (default '
                             f'{CUTOFF:g})')
    parser.add_argument('--order', type=int, default=FILTER_ORDER,
                        help=f'Butterworth order (default {FILTER_ORDER})')
    parser.add_argument('--no-bias-check', action='store_true',
                        help='skip the refit at twice the cut-off')
    args = parser.parse_args(argv)
    if not args.cutoff > 0:
        parser.error(f'--cutoff must be > 0 Hz, got {args.cutoff}')
    if not 1 <= args.order <= 10:
        parser.error(f'--order must be in 1..10, got {args.order}')
    if args.plot is None:
        args.plot = os.path.splitext(args.output)[0] + '.png'
    return args


def run_identification(run_path: str, params_path: str, output: str,
                       topic: str = DEFAULT_TOPIC, plot: str | None = None,
                       cutoff: float = CUTOFF, order: int = FILTER_ORDER,
                       node: str | None = None, bias_check: bool = True,
                       csv: bool | None = None) -> tuple[Identification, str]:
    """Read a run, identify, write the parameter file (and the PNG): the command without its
    argument parsing and exit status, for scripts (the demo).

    Args:
        run_path: a bag directory, or a CSV file (csv True, or None and a .csv suffix).
        params_path: the nominal parameter file; node: its section to overlay on /**.
        output: the identified parameter file to write; plot: the PNG (None: none).
        topic, cutoff, order, bias_check: as the command's options.

    Returns:
        (Identification, report text).

    Raises:
        ParameterError: the nominal file is invalid.
        IdentificationError: the run cannot be identified from (its `kind` says why).
        IsoglideError: `output` or `plot` cannot be written there (checked first).
        OSError: a file cannot be written.
    """
    nominal = RobotParams.from_yaml(params_path, node)
    names = nominal.joint_names
    if csv is None:
        csv = str(run_path).lower().endswith('.csv')
    # where the files go is checked before any work; written only once both are ready
    files = []
    try:
        files.append((output, _reserve('--output', output, '.yaml')))
        if plot:
            files.append((plot, _reserve('--plot', plot, '.png')))
        run = read_csv(run_path, names) if csv else read_run(run_path, names, topic)
        result = identify(nominal, run, cutoff, order, bias_check)
        comment = (f'Identified by isoglide_ros identify on '
                   f'{datetime.datetime.now().isoformat(timespec="seconds")}\n'
                   f'from {result.source}\nnominal parameters: {params_path}\n'
                   f'{result.base.rank} base parameters, condition number '
                   f'{result.fit.condition:.1f}, filter cut-off {cutoff:g} Hz\n'
                   'RMS force residual [N] (a, b, c): nominal '
                   + ', '.join(f'{v:.3g}' for v in result.rms_nominal) + '; identified '
                   + ', '.join(f'{v:.3g}' for v in result.rms_identified)
                   + (f'\nconstraints: {result.constraints}' if result.constraints else ''))
        write_params_file(files[0][1], result.params, comment, params_path)
        if plot:
            plot_forces(files[1][1], result)
        umask = os.umask(0)
        os.umask(umask)
        for path, temporary in files:
            os.chmod(temporary, 0o666 & ~umask)     # as open() would create it, not 0600
            os.replace(temporary, path)
    finally:
        for _, temporary in files:
            if os.path.exists(temporary):
                os.unlink(temporary)
    return result, report_text(result, params_path, output + (f', {plot}' if plot else ''))


def _reserve(option: str, path: str, suffix: str) -> str:
    """A temporary file in the folder of `path`, renamed to it once written (no half file):
    made first, it shows that `path` can be written before the work starts."""
    if os.path.isdir(path):
        raise IsoglideError(f'{option} {path}: is a folder, expected a file name')
    folder = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(folder, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=folder, suffix=suffix)
    except OSError as error:
        raise IsoglideError(f'{option} {path}: cannot write there ({error.strerror})') from None
    os.close(handle)
    return temporary


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        _, report = run_identification(
            args.bag or args.csv, args.params_file, args.output, args.topic, args.plot,
            args.cutoff, args.order, args.node, not args.no_bias_check, bool(args.csv))
    except IdentificationError as error:
        print(f'identify: {error}', file=sys.stderr)
        return IdentificationError.EXIT_STATUS[error.kind]
    except (IsoglideError, OSError) as error:
        print(f'identify: {error}', file=sys.stderr)
        return EXIT_PARAMETERS
    print(report)
    return 0


if __name__ == '__main__':
    sys.exit(main())
