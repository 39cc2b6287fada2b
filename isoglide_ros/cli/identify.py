"""`identify` / ``ros2 run isoglide_ros identify``: tune the parameter file from recorded runs.

    identify --bag RUN_DIR [--bag RUN_DIR2 ...] [--topic /joint_states] \\
        --params-file nominal.yaml --output identified.yaml [--validate RUN3 [RUN4 ...]] \\
        [--fit-gravity] [--fail-on-misfit]
    identify --csv run.csv --params-file nominal.yaml --output identified.yaml

Reads the joint states of one run or several fitted together (rosbag2 directories, MCAP or
sqlite3, as ``ros2 bag record`` or this package's ``record`` writes them, a recording cut
short by a crash included; or CSV files), identifies the base parameters of the robot's
masses, centres of mass, inertias and friction (isoglide_ros.identification.fit), on a
robot with ball screws the rotor inertias too (the efforts as k T), with --fit-gravity the
mounting's tilt too, and writes a complete parameter file that every node
and RobotParams.from_yaml load, with a PNG of measured vs predicted forces. --validate
checks both files on runs the fit did not see. The report goes to the terminal: per axis
the noise floor of the efforts and the misfit test of the residual against it
(identification.noise). Nothing is written unless the identification succeeds.

Exit status: 0 done; 1 the nominal parameter file is invalid or a file cannot be written;
2 usage; 3 a run cannot be read or lacks the topic; 4 its data are incomplete (a joint
missing, no efforts, values not finite, states out of the workspace); 5 too few samples;
6 too little excitation; 7 (with --fail-on-misfit) the model does not explain an axis of a
fitted or a held-out run (the files are written all the same, to look at).
"""

import argparse
import datetime
import os
import sys
import tempfile
from collections.abc import Callable, Sequence

from isoglide_ros.errors import IdentificationError, IsoglideError
from isoglide_ros.identification.fit import (
    CUTOFF, FILTER_ORDER, Identification, identify, write_params_file)
from isoglide_ros.identification.report import plot_forces, report_text
from isoglide_ros.model.params import RobotParams
from isoglide_ros.io.bags import DEFAULT_TOPIC
from isoglide_ros.io.csv_runs import read_csv
from isoglide_ros.io.run_data import RunData
from isoglide_ros.io.run_files import read_run

EXIT_PARAMETERS = 1
EXIT_MISFIT = 7   # --fail-on-misfit: the model does not explain an axis


class _Runs(argparse.Action):
    """--bag and --csv append (path, is_csv) to one list: the runs in command-line order."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        runs = list(getattr(namespace, 'runs', None) or [])
        runs.append((str(values), option_string == '--csv'))
        namespace.runs = runs


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='identify', description='Identify the robot\'s inertial and friction '
        'parameters from recorded runs and write the tuned parameter file.',
        epilog='exit status: 0 done, 1 bad parameter file or unwritable output, 2 usage, '
        '3 unreadable run or topic missing, 4 incomplete data, 5 too few samples, '
        '6 too little excitation, 7 a misfit (with --fail-on-misfit)',
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--bag', metavar='RUN_DIR', action=_Runs, dest='runs',
                        help='rosbag2 directory (MCAP or sqlite3; a recording cut short is '
                        'read to its last complete chunk); repeat it to fit several runs '
                        'together')
    parser.add_argument('--csv', metavar='FILE', action=_Runs, dest='runs',
                        help='CSV file: t, then per joint <joint>/position, <joint>/velocity, '
                        '<joint>/effort (SI units); may be repeated, and mixed with --bag')
    parser.add_argument('--validate', nargs='+', action='extend', default=[],
                        metavar='RUN', help='held-out runs (bag directories or .csv files) '
                        'to check the nominal and the identified file on: per axis the RMS '
                        'and the largest force error')
    parser.add_argument('--fit-gravity', action='store_true',
                        help='fit the gravity direction too (a base that is not level): '
                        'two small angles, the rotated gravity vector goes into the file '
                        '(not with a transmission in the file)')
    parser.add_argument('--fail-on-misfit', action='store_true',
                        help=f'exit with status {EXIT_MISFIT} when the model does not explain '
                        'an axis of a fitted or held-out run (an F test of the residual in the '
                        'fitted band against the noise floor from neighbouring-sample '
                        'differences of the raw efforts, 0.1 %% level per axis; the files are '
                        'still written)')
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
    if not args.runs:
        parser.error('one of the arguments --bag --csv is required')
    if not args.cutoff > 0:
        parser.error(f'--cutoff must be > 0 Hz, got {args.cutoff}')
    if not 1 <= args.order <= 10:
        parser.error(f'--order must be in 1..10, got {args.order}')
    if args.plot is None:
        args.plot = os.path.splitext(args.output)[0] + '.png'
    return args


def run_identification(run_path: str | Sequence[str], params_path: str, output: str,
                       topic: str = DEFAULT_TOPIC, plot: str | None = None,
                       cutoff: float = CUTOFF, order: int = FILTER_ORDER,
                       node: str | None = None, bias_check: bool = True,
                       csv: bool | None = None, validate: Sequence[str] = (),
                       fit_gravity: bool = False,
                       notify: Callable[[str], None] | None = None
                       ) -> tuple[Identification, str]:
    """Read the runs, identify, write the parameter file (and the PNG): the command without
    its argument parsing and exit status, for scripts (the demo).

    Args:
        run_path: a bag directory or a CSV file (csv True, or None and a .csv suffix), or
            several, fitted together.
        params_path: the nominal parameter file; node: its section to overlay on /**.
        output: the identified parameter file to write; plot: the PNG (None: none).
        topic, cutoff, order, bias_check: as the command's options.
        validate: held-out runs (bag directories, .csv files) to check both files on.
        fit_gravity: fit the gravity direction too.
        notify: called with what reading a run found (a recording cut short), as it is read.

    Returns:
        (Identification, report text).

    Raises:
        ParameterError: the nominal file is invalid.
        IdentificationError: the run cannot be identified from (its `kind` says why).
        IsoglideError: `output` or `plot` cannot be written there (checked first).
        OSError: a file cannot be written.
    """
    nominal = RobotParams.from_yaml(params_path, node)
    paths = [str(run_path)] if isinstance(run_path, (str, os.PathLike)) else \
        [str(p) for p in run_path]
    # where the files go is checked before any work; written only once both are ready
    files = []
    try:
        files.append((output, _reserve('--output', output, '.yaml')))
        if plot:
            files.append((plot, _reserve('--plot', plot, '.png')))

        def read(path: str, as_csv: bool | None) -> RunData:
            run = (read_csv(path, nominal.joint_names) if as_csv else
                   read_run(path, nominal.joint_names, topic))
            for note in run.warnings:
                if notify:
                    notify(note)
            return run

        runs = [read(p, csv) for p in paths]
        held_out = [read(p, None) for p in validate]
        result = identify(nominal, runs, cutoff, order, bias_check, fit_gravity, held_out)
        write_params_file(files[0][1], result.params, _comment(result, params_path, cutoff),
                          params_path)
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


def _comment(result: Identification, params_path: str, cutoff: float) -> str:
    """The identified file's header: where it came from and how well it fits."""
    runs = '\n'.join(f'from {source}' for source in result.sources)
    text = (f'Identified by isoglide_ros identify on '
            f'{datetime.datetime.now().isoformat(timespec="seconds")}\n'
            f'{runs}\nnominal parameters: {params_path}\n'
            f'{result.base.rank} base parameters, condition number '
            f'{result.fit.condition:.1f}, filter cut-off {cutoff:g} Hz\n'
            'RMS force residual [N] (a, b, c): nominal '
            + ', '.join(f'{v:.3g}' for v in result.rms_nominal) + '; identified '
            + ', '.join(f'{v:.3g}' for v in result.rms_identified))
    if result.gravity is not None:
        text += f'\ngravity tilt {result.gravity.describe()}'
    if result.rotor is not None:
        text += '\nrotor inertia [kg*m^2] (a, b, c): ' + ', '.join(
            f'{j:.4g} +- {s:.2g}' if separable else f'{j:.4g} (the nominal file\'s: not '
            'separable)' for j, s, separable in zip(result.rotor.inertia, result.rotor.std,
                                                    result.rotor.separable))
    for v in result.validations:
        text += (f'\nheld out {v.source}: RMS force error [N] nominal '
                 + ', '.join(f'{x:.3g}' for x in v.rms_nominal) + '; identified '
                 + ', '.join(f'{x:.3g}' for x in v.rms_identified))
    if result.misfits:
        text += f'\n{len(result.misfits)} misfit warning(s): see the report'
    if result.constraints:
        text += f'\nconstraints: {result.constraints}'
    return text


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
        csv = {is_csv for _, is_csv in args.runs}
        result, report = run_identification(
            [path for path, _ in args.runs], args.params_file, args.output, args.topic,
            args.plot, args.cutoff, args.order, args.node, not args.no_bias_check,
            csv.pop() if len(csv) == 1 else None, args.validate, args.fit_gravity,
            lambda note: print(f'identify: warning: {note}', file=sys.stderr))
    except IdentificationError as error:
        print(f'identify: {error}', file=sys.stderr)
        return IdentificationError.EXIT_STATUS[error.kind]
    except (IsoglideError, OSError) as error:
        print(f'identify: {error}', file=sys.stderr)
        return EXIT_PARAMETERS
    print(report)
    if args.fail_on_misfit and result.misfits:
        print(f'identify: {len(result.misfits)} misfit warning(s) (--fail-on-misfit)',
              file=sys.stderr)
        return EXIT_MISFIT
    return 0


if __name__ == '__main__':
    sys.exit(main())
