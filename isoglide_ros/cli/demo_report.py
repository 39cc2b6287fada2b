"""The demo's tables, plots and CSV (the acts of isoglide_ros.cli.demo record; this shows)."""

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from isoglide_ros.constants import AXES, NS_PER_S
from isoglide_ros.model.paper import DURATION, P1, P2, PAPER_LEVELS, force_levels

if TYPE_CHECKING:   # for the annotations only: the demo imports this module
    from isoglide_ros.cli.demo import Recording
    from isoglide_ros.identification.excitation import FourierExcitation
    from isoglide_ros.identification.fit import Identification
    from isoglide_ros.model.params import RobotParams

Files = list[tuple[Path, str]]   # (path, what it holds) of each file an act wrote


class MoveRun:
    """One run cut to the move window [start, end + settle], times in s from the start.

    Args:
        recording: its demo.Recording.
        start, end: the move's start and planned end [ns].
        settle: time kept after the end [s].
    """

    def __init__(self, recording: 'Recording', start: int, end: int, settle: float) -> None:
        until = end + int(settle * NS_PER_S)
        self.duration = (end - start) / NS_PER_S

        def window(topic: str) -> tuple[np.ndarray, ...]:
            t, values = recording.arrays(topic)
            keep = (t >= start) & (t <= until)
            return ((t[keep] - start) / NS_PER_S,) + tuple(v[keep] for v in values)

        self.t_sp, self.q_sp, self.qd_sp, self.qdd_sp = window('setpoints')
        self.t_ff, self.force_ff = window('feedforward')
        self.t_js, self.q_js, self.qd_js, self.force_js = window('states')
        if len(self.t_sp) < 10 or len(self.t_js) < 10 or len(self.t_ff) < 10:
            raise ValueError(f'too few messages in the move: {len(self.t_sp)} setpoints, '
                             f'{len(self.t_ff)} forces, {len(self.t_js)} joint_states')
        # all setpoints (not only the window) to interpolate the planned q at each state
        t_all, (q_all, _, _) = recording.arrays('setpoints')
        planned = np.column_stack([np.interp(self.t_js, (t_all - start) / NS_PER_S, q_all[:, k])
                                   for k in range(3)])
        self.error = self.q_js - planned                         # m
        steps = np.diff(self.t_sp)
        period = np.median(steps)
        self.missing_setpoints = int(np.sum(np.round(steps / period) - 1))

    def error_at(self, t: np.ndarray) -> np.ndarray:
        """Tracking error [m] at times t [s], (N, 3)."""
        return np.column_stack([np.interp(t, self.t_js, self.error[:, k]) for k in range(3)])


def print_header(how: str, params_file: str) -> None:
    """The demo's first lines: the chain, where its nodes came from, the parameter file."""
    print(f'\nIsoglide T3 closed loop: trajectory_node -> dynamics_node -> simulator_node, '
          f'three processes\n({how}; params {params_file})')


def print_paper_table(runs: Sequence[MoveRun]) -> None:
    """Act 1's table: peak forces beside the paper's, tracking errors with and without
    the feedforward."""
    ff, pd = runs
    print(f'move P1 {list(P1)} -> P2 {list(P2)} m, quintic {ff.duration:g} s; simulator: RK4 '
          'of the direct dynamics, PD + feedforward drive\n')
    levels = force_levels(ff.force_ff)
    paper_note = '' if abs(ff.duration - DURATION) < 1e-9 else \
        f' (the paper\'s are for {DURATION:g} s)'
    print(f'{"peak forces (joint_feedforward)":<32} {"pipeline [N]":>12} {"paper [N]":>10} '
          f'{"diff":>7}{paper_note}')
    for name, value in levels.items():
        paper = PAPER_LEVELS[name]
        print(f'{name:<32} {value:12.2f} {paper:10.1f} {100 * (value - paper) / paper:+6.1f}%')
    print()
    print_errors({'feedforward + PD': ff, 'PD alone': pd})
    ratio = np.max(np.abs(pd.error)) / max(np.max(np.abs(ff.error)), 1e-300)
    print(f'\nthe feedforward cuts the largest error {ratio:,.0f} times')
    for label, run in (('feedforward', ff), ('PD alone', pd)):
        print(f'{label}: {len(run.t_sp)} setpoints ({run.missing_setpoints} missing), '
              f'{len(run.t_ff)} forces, {len(run.t_js)} joint_states in the move window')


def write_paper_outputs(runs: Sequence[MoveRun], output: str | os.PathLike[str]) -> Files:
    """Act 1's PNGs and CSV; returns their (path, what) pairs."""
    from isoglide_ros.cli.plots import plot_profiles

    ff, pd = runs
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    profiles = out / 'demo_profiles.png'
    force = np.column_stack([np.interp(ff.t_sp, ff.t_ff, ff.force_ff[:, k]) for k in range(3)])
    plot_profiles(str(profiles), ff.t_sp, ff.q_sp, ff.qd_sp, ff.qdd_sp, force,
                  'Isoglide T3 pipeline: setpoints (Fig. 4) and joint_feedforward forces '
                  '(Figs. 5-7)', reference=PAPER_LEVELS)
    tracking = out / 'demo_tracking.png'
    plot_tracking(str(tracking), {'PD alone': pd, 'feedforward + PD': ff},
                  'Isoglide T3 pipeline: tracking error with and without feedforward')
    csv = out / 'demo.csv'
    columns = [ff.t_sp, ff.q_sp, ff.qd_sp, ff.qdd_sp, force,
               np.column_stack([np.interp(ff.t_sp, ff.t_js, ff.force_js[:, k])
                                for k in range(3)]),
               ff.error_at(ff.t_sp), pd.error_at(ff.t_sp)]
    header = (['t [s]'] + [f'q_{j} [m]' for j in AXES] + [f'qd_{j} [m/s]' for j in AXES]
              + [f'qdd_{j} [m/s^2]' for j in AXES] + [f'F_A{j} feedforward [N]' for j in AXES]
              + [f'F_A{j} applied [N]' for j in AXES]
              + [f'error_{j} with feedforward [m]' for j in AXES]
              + [f'error_{j} PD alone [m]' for j in AXES])
    np.savetxt(csv, np.column_stack(columns), delimiter=',', header=','.join(header),
               comments='', fmt='%.9g')
    return [(profiles, 'q, qd, qdd (Fig. 4); F_Aa, F_Ab, F_Ac (Figs. 5-7)'),
            (tracking, 'tracking error with and without feedforward'),
            (csv, 'all of it, sampled at the setpoints')]


def plot_tracking(path: str, runs: Mapping[str, MoveRun], title: str) -> None:
    """|tracking error| per axis, log scale, of each labelled run ({label: MoveRun})."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    for k, (ax, joint) in enumerate(zip(axes, AXES)):
        for (label, run), color in zip(runs.items(), ('C3', 'C0', 'C2', 'C1')):
            ax.semilogy(run.t_js, np.abs(run.error[:, k]) * 1e3, color=color, label=label)
        ax.set(xlabel='t [s]', ylabel=f'|q_{joint} - setpoint| [mm]',
               title=f'tracking error, axis {joint}')
        ax.grid(True, which='both', alpha=0.3)
        ax.legend()
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def print_errors(runs: Mapping[str, MoveRun]) -> None:
    """The tracking-error table (max and rms per axis [mm]) of {label: MoveRun}."""
    print(f'{"tracking error |q - q_setpoint| [mm]":<36} {"q_a":>9} {"q_b":>9} {"q_c":>9}')
    for label, run in runs.items():
        for stat, values in (('max', np.max(np.abs(run.error), axis=0)),
                             ('rms', np.sqrt(np.mean(run.error ** 2, axis=0)))):
            name = label if stat == 'max' else ''
            print(f'{name:<26} {stat:>9} ' + ' '.join(f'{1e3 * v:9.4f}' for v in values))


# --- act 2: the time-optimal move ------------------------------------------------------------


def print_time_optimal_table(run: MoveRun, quintic: Any, params: 'RobotParams',
                             params_file: str = '') -> None:
    """Act 2's table: the time-optimal move's duration, peak slider forces and, with a
    transmission, peak motor torques beside the shortest quintic within the same ratings,
    and its tracking errors."""
    drives = params.transmissions
    limits = params.force_limits
    motors = '' if drives is None else (f', motors of {drives[0].peak:g} N*m peak, '
                                        f'{drives[0].rated:g} N*m rated')
    print(f'\ntime-optimal move P1 -> P2 within drives of {limits[0]:g} N and '
          f'{params.velocity_limits[0]:g} m/s{motors} (generator time_optimal; the '
          f'trajectory node publishes the feedforward itself; {params_file or "params"})\n')
    slider = slider_forces(params, run)
    peaks = np.max(np.abs(slider), axis=0)
    t = np.append(np.arange(0.0, quintic.duration, 1e-3), quintic.duration)
    state = quintic.at(t)
    quintic_force = model_forces(params, 'full', *state)
    quintic_peak = np.max(np.abs(quintic_force), axis=0)
    print(f'{"":<34} {"duration [s]":>12} {"peak |F_Aa|, |F_Ab|, |F_Ac| [N]":>34}'
          + ('' if drives is None else f' {"peak |T_a|, |T_b|, |T_c| [N*m]":>30}'))
    rows: list[tuple[str, float, np.ndarray, np.ndarray | None]] = [
        ('time_optimal (joint_feedforward)', run.duration, peaks, None),
        ('shortest quintic at these limits', quintic.duration, quintic_peak, None)]
    if drives is not None:
        from isoglide_ros.model.transmission import motor_torques
        k = np.array([d.k for d in drives])
        rows[0] = rows[0][:3] + (np.max(np.abs(run.force_ff), axis=0) / k,)
        rows[1] = rows[1][:3] + (np.max(np.abs(motor_torques(
            params, state[1], state[2], quintic_force)), axis=0),)
    for name, duration, force, torque in rows:
        print(f'{name:<34} {duration:12.4f} ' + ' '.join(f'{v:11.2f}' for v in force)
              + ('' if torque is None else '    ' + ' '.join(f'{v:9.3f}' for v in torque)))
    torque = rows[0][3]
    share = (100 * max(torque / np.array([d.peak for d in drives]))
             if drives is not None and torque is not None else 100 * max(peaks / limits))
    what = 'motor torque' if drives is not None else 'force'
    print(f'the time-optimal move is {100 * (1 - run.duration / quintic.duration):.0f} % '
          f'shorter; its largest {what} is {share:.2f} % of the limit')
    print_errors({'feedforward + PD': run})


def model_forces(params: 'RobotParams', terms: str, q: np.ndarray, qd: np.ndarray,
                 qdd: np.ndarray) -> np.ndarray:
    """planning.feedforward.model_forces (imported when an act needs it)."""
    from isoglide_ros.planning.feedforward import model_forces as forces
    return forces(params, terms, q, qd, qdd)


def slider_forces(params: 'RobotParams', run: MoveRun) -> np.ndarray:
    """The slider forces F [N] of the run's setpoints: with a transmission the model's
    (joint_feedforward carries k T), else joint_feedforward's at the setpoints' stamps."""
    if params.transmissions is not None:
        return model_forces(params, 'full', run.q_sp, run.qd_sp, run.qdd_sp)
    return np.column_stack([np.interp(run.t_sp, run.t_ff, run.force_ff[:, k])
                            for k in range(3)])


def write_time_optimal_outputs(run: MoveRun, params: 'RobotParams',
                               output: str | os.PathLike[str]) -> Files:
    """Act 2's PNG; returns its (path, what) pair."""
    from isoglide_ros.cli.plots import plot_profiles

    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    path = out / 'demo_time_optimal.png'
    drives = params.transmissions
    torques = ratings = None
    robot = f'{params.force_limits[0]:g} N drives'
    if drives is not None:
        torques = np.column_stack([np.interp(run.t_sp, run.t_ff, run.force_ff[:, k] / d.k)
                                   for k, d in enumerate(drives)])
        ratings = ([d.peak for d in drives], [d.rated for d in drives])
        robot = (f'{2 * np.pi / drives[0].k * 1e3:g} mm per motor turn, '
                 f'{drives[0].peak:g} N·m motors')
    plot_profiles(str(path), run.t_sp, run.q_sp, run.qd_sp, run.qdd_sp,
                  slider_forces(params, run),
                  f'Isoglide T3: time-optimal P1 -> P2, {robot} (setpoints, slider '
                  f'forces, motor torques)',
                  force_limits=params.force_limits, velocity_limits=params.velocity_limits,
                  torques=torques, torque_ratings=ratings)
    return [(path, 'the time-optimal move: q, qd, qdd, slider forces, motor torques and the '
             'limits')]


# --- act 3: tuning from a recorded run ---------------------------------------------------------


class TuningSummary:
    """What act 3 did besides its check moves: the excitation, the bags (the fitted run and
    the held-out one), the identification."""

    def __init__(self, excitation: 'FourierExcitation', condition: float, bag: Path,
                 result: 'Identification', identify_s: float, held_out: Path) -> None:
        self.excitation, self.condition, self.bag = excitation, condition, bag
        self.result, self.identify_s, self.held_out = result, identify_s, held_out


def print_tuning_table(summary: TuningSummary, runs: Mapping[str, MoveRun], report: str) -> None:
    """Act 3's tables: the identification report (with the held-out check), the tracking
    errors with each file."""
    result = summary.result
    print(f'\ntuning: the simulator plays a real robot off the nominal file (payload, masses, '
          f'friction, drives measuring with noise)\nexcitation: Fourier series, '
          f'{summary.excitation.harmonics} harmonics, {summary.excitation.duration:g} s, '
          f'condition number {summary.condition:.1f}; recorded by record in {summary.bag}; '
          f'held out: the paper\'s path with the nominal file, recorded in '
          f'{summary.held_out}; identified and validated in {summary.identify_s:.1f} s\n')
    print(report)
    for v in result.validations:
        print(f'\nheld-out move (not fitted), RMS force error: nominal file '
              f'{", ".join(f"{x:.2f}" for x in v.rms_nominal)} N -> identified file '
              f'{", ".join(f"{x:.2f}" for x in v.rms_identified)} N (noise floor '
              f'{", ".join(f"{m.floor:.2f}" for m in v.misfit)} N)')
    print(f'\nthe paper\'s path P1 -> P2 in {next(iter(runs.values())).duration:g} s on the '
          'real robot, with each parameter file:')
    print_errors({f'{label} file + PD' if label != 'PD alone' else 'PD alone, real robot': run
                  for label, run in runs.items()})
    nominal, identified = (np.max(np.abs(runs[k].error)) for k in ('nominal', 'identified'))
    print(f'the identified file cuts the largest error {nominal / max(identified, 1e-300):,.1f} '
          f'times (RMS force residual {", ".join(f"{v:.2f}" for v in result.rms_nominal)} N '
          f'-> {", ".join(f"{v:.2f}" for v in result.rms_identified)} N)')


def write_tuning_outputs(runs: Mapping[str, MoveRun], output: str | os.PathLike[str]) -> Files:
    """Act 3's PNG; returns its (path, what) pair."""
    out = Path(output)
    path = out / 'demo_tuning.png'
    plot_tracking(str(path), {('nominal file' if k == 'nominal' else
                               'identified file' if k == 'identified' else k): r
                              for k, r in runs.items()},
                  'Isoglide T3: tracking error on the "real robot" with the nominal and the '
                  'identified parameter file')
    return [(path, 'tracking error: nominal file, identified file, PD alone')]
