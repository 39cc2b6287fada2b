"""The identification's report: a terminal table and a PNG of measured vs predicted forces,
on the fitted runs and on the held-out ones."""

import math
import os
from collections.abc import Iterable

import numpy as np

from isoglide_ros.constants import AXES
from isoglide_ros.identification.fit import WARN_BIAS_SIGMA, Identification, relative_std
from isoglide_ros.identification.noise import MISFIT_LEVEL
from isoglide_ros.identification.regressor import PARAMETER_NAMES, unit
from isoglide_ros.identification.transmission import REFITS

PLOT_POINTS = 3000   # samples per curve at most (the figure stays light)


def report_text(result: Identification, nominal_path: str | os.PathLike[str] = '',
                output: str | os.PathLike[str] = '') -> str:
    """The report of an Identification as text (lines joined by newlines)."""
    s = result.samples
    fit = result.fit
    base = result.base
    lines = _runs_lines(result)
    if nominal_path:
        lines.append(f'nominal parameters: {nominal_path}')
    lines += [
        f'filter: Butterworth low-pass of order {s.order}, cut-off {s.cutoff:g} Hz, zero phase '
        f'(run forwards and backwards: -6 dB at the cut-off),',
        '        on both sides of the model: F = d/dt(M(q) qd) - dT/dq + G(q) + friction; the '
        'accelerations are the',
        '        derivative (4th-order central differences) of the filtered momentum M(q) qd; '
        f'{s.trim:.3g} s trimmed at each end',
    ]
    if not math.isnan(result.bias_shift):
        verdict = ('no bias seen' if result.bias_shift <= WARN_BIAS_SIGMA
                   else 'BIAS: see warnings')
        lines.append(f'filter bias check: refit at {result.bias_cutoff:g} Hz moves the base '
                     f'parameters by at most {result.bias_shift:.2f} std ({verdict})')
        lines.append('        (std, or a millionth of the value if larger)')
    free = len(PARAMETER_NAMES) - base.rank
    lines += [
        f'regressor: {len(PARAMETER_NAMES)} parameters (per body mass, first moment m*c, inertia '
        f'about the joint; friction per axis, velocity bands from the nominal file),',
        f'           {base.rank} base parameters identifiable from these data ({free} '
        f'combinations act on no force: nominal, minimum change)'
        + (', and the 2 tilt angles of gravity' if result.gravity is not None else '')
        + f', condition number {fit.condition:.1f}',
        '',
        f'{"#":>3} {"nominal":>12} {"identified":>12} {"std":>10} {"rel std":>8}  '
        f'{"unit":<7} base parameter',
    ]
    rel = relative_std(fit, base, result.theta_nominal)
    for i, name in enumerate(base.names):
        lines.append(f'{i + 1:>3} {result.theta_nominal[i]:12.5g} {result.theta[i]:12.5g} '
                     f'{fit.std[i]:10.3g} {rel[i]:8.2g}  '
                     f'{unit(PARAMETER_NAMES[base.independent[i]]):<7} {name}')
    if result.rotor is not None:
        lines += ['', *_rotor_lines(result)]
    if result.gravity is not None:
        lines += ['', f'gravity tilt (--fit-gravity): {result.gravity.describe()}']
    lines += ['', *_residual_lines(result), *_validation_lines(result), '',
        'constraints: ' + (result.constraints or 'none active (the minimum change from the '
                           'nominal file obeys every rule of the schema)'),
        f'the identified file reproduces the fit: largest force difference '
        f'{result.reproduction:.2g} N',
    ]
    lines.append('warnings:' if result.warnings else 'warnings: none')
    lines += [f'  - {w}' for w in result.warnings]
    if output:
        lines.append(f'wrote {output}')
    return '\n'.join(lines)


def _row(label: str, values: Iterable[float], width: int = 30, digits: str = '10.4g') -> str:
    return f'{label:<{width}}' + ''.join(f'{v:{digits}}' for v in values)


def _rotor_lines(result: Identification) -> list[str]:
    """The rotor inertias of a transmission robot beside the file's, and what they do to
    the slider-mass base parameters."""
    rotor = result.rotor
    assert rotor is not None
    file_mass, mass, mass_std = rotor.masses
    lines = ['transmission: the efforts are k T = J k^2 qdd + e F (doc/drives.md), e the '
             "screw's loss factor from the file's efficiencies, its sign from the model's force",
             f'  (the nominal file\'s, then {REFITS} refits; the last changed it on '
             f'{rotor.sign_changes} samples x axes)',
             f'{"rotor inertia":<13}{"J [kg*m^2, at the motor]":^32}  '
             f'{"J k^2 [kg, as slider mass]":^30}'.rstrip(),
             f'{"":13}{"file":>10}{"identified":>12}{"std":>10}  {"file":>8}{"identified":>12}'
             f'{"std":>10}']
    for j, axis in enumerate(AXES):
        head = f'  axis {axis}     {rotor.nominal[j]:10.4g}'
        if rotor.separable[j]:
            lines.append(f'{head}{rotor.inertia[j]:12.4g}{rotor.std[j]:10.2g}  '
                         f'{file_mass[j]:8.4g}{mass[j]:12.4g}{mass_std[j]:10.2g}')
        else:
            lines.append(f'{head}{"not separable":>22}  {file_mass[j]:8.4g}'
                         "     (the file's J kept)")
    lines.append("  J k^2 adds to the qdd column of the axis' slider-mass base parameter "
                 '(A0j, the one with arm_j.slider_mass):')
    lines.append('  with e constant (a perfect screw) the two are one base parameter, whose value '
                 'then holds any error of the file\'s J k^2;')
    lines.append('  J separates from it through e changing between driving (1/efficiency) and '
                 'braking (back_efficiency), or through gravity on its axis')
    return lines


def _runs_lines(result: Identification) -> list[str]:
    """The fitted runs, with how many samples each gave."""
    s = result.samples
    run = s.run if s.run is not None else np.zeros(len(s.t), dtype=int)
    sources = result.sources or (result.source,)
    lines = ['fitted run' + ('s:' if len(sources) > 1 else ':')]
    for k, source in enumerate(sources):
        t = s.t[run == k]
        lines.append(f'  [{k + 1}] {source}: {len(t)} samples, {t[-1] - t[0]:.1f} s'
                     if len(t) else f'  [{k + 1}] {source}: no samples')
    lines.append(f'     at {s.rate:.5g} Hz in {s.segments} segment(s)'
                 + (', interpolated onto a uniform grid' if s.resampled else ''))
    return lines


def _residual_lines(result: Identification) -> list[str]:
    """The fit's residual per axis beside the noise floor, and the misfit test."""
    lines = [_row('RMS force residual [N]', [], digits='')
             + ''.join(f'{"axis " + a:>10}' for a in AXES),
             _row('nominal file', result.rms_nominal),
             _row('identified file', result.rms_identified)]
    if result.misfit:
        lines += [_row('noise floor in the band', [m.floor for m in result.misfit]),
                  _row('misfit test: F', [m.statistic for m in result.misfit]),
                  _row('             p', [m.p_value for m in result.misfit], digits='10.2g')]
    lines.append('(after the filter: residual and noise in the fitted band, 0 to '
                 f'{result.samples.cutoff:g} Hz)')
    if result.noise is not None:
        lines.append(_row('effort noise per sample [N]', result.noise.sigma))
    if result.velocity_noise is not None:
        lines.append(_row('velocity noise [m/s]', result.velocity_noise.sigma, digits='10.3g'))
    lines += [_row('fit residual as noise [N]', result.fit.sigma),
              '(effort and velocity noise: from differences of neighbouring samples of the '
              'raw efforts and velocities, apart from the fit; the noise floor in the band '
              'holds both, the velocity noise as the friction law turns it into force; fit '
              "residual as noise: the fit's weights, which a misfit inflates. An axis fails "
              "the misfit test when F, the residual's mean square over the noise's, is beyond "
              f'chance at the {MISFIT_LEVEL:g} level: p < {MISFIT_LEVEL:g})']
    return lines


def _validation_lines(result: Identification) -> list[str]:
    """Per held-out run, the force errors of the nominal and the identified file."""
    lines: list[str] = []
    for k, v in enumerate(result.validations):
        duration = v.t[-1] - v.t[0] if len(v.t) else 0.0
        lines += ['', f'held-out run [H{k + 1}] {v.source} (not fitted: {len(v.t)} samples, '
                  f'{duration:.1f} s): force error in the fitted band [N]',
                  _row('  nominal file        RMS', v.rms_nominal),
                  _row('                    worst', v.worst_nominal),
                  _row('  identified file     RMS', v.rms_identified),
                  _row('                    worst', v.worst_identified),
                  _row('  noise floor in the band', [m.floor for m in v.misfit]),
                  _row('  misfit test p', [m.p_value for m in v.misfit], digits='10.2g')]
    return lines


def plot_forces(path: str | os.PathLike[str], result: Identification, title: str = '') -> None:
    """PNG: per axis, the measured (filtered) effort and the forces the nominal and the
    identified files predict along the fitted runs (one after the other, each marked [k]),
    their residuals, and per held-out run [Hk] the identified file's force error beside
    +-2 noise floors of that run."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    s = result.samples
    rows = np.unique(np.linspace(0, len(s.t) - 1, min(PLOT_POINTS, len(s.t))).astype(int))
    t, starts = _fitted_time(result)
    t = t[rows]
    held = result.validations
    fig, axes = plt.subplots(3, 2 + len(held), figsize=(14 + 4 * len(held), 9),
                             sharex='col', constrained_layout=True, squeeze=False,
                             gridspec_kw={'width_ratios': [2, 1] + [1] * len(held)})
    # with a transmission joint_states carries k T (SimpleTransmission), not F
    screw = result.nominal.transmissions is not None
    for k, axis in enumerate(AXES):
        measured = s.effort[rows, k]
        nominal = result.predicted_nominal[rows, k]
        identified = result.predicted_identified[rows, k]
        ax = axes[k, 0]
        ax.plot(t, measured, color='black', lw=1.2, label='measured (filtered)')
        ax.plot(t, nominal, color='C3', lw=0.9, ls='--',
                label=f'nominal file (RMS error {result.rms_nominal[k]:.3g} N)')
        ax.plot(t, identified, color='C0', lw=0.9,
                label=f'identified file (RMS error {result.rms_identified[k]:.3g} N)')
        ax.set(ylabel=f'k T on axis {axis} [N]' if screw else f'F_A{axis} [N]')
        ax.legend(fontsize=8, loc='upper right')
        ax = axes[k, 1]
        ax.plot(t, measured - nominal, color='C3', lw=0.8, label='measured - nominal')
        ax.plot(t, measured - identified, color='C0', lw=0.8, label='measured - identified')
        ax.set(ylabel='residual [N]')
        ax.legend(fontsize=8, loc='upper right')
        for ax in axes[k, :2]:
            ax.grid(True, alpha=0.3)
            if len(starts) > 1:
                for run, start in enumerate(starts):
                    ax.axvline(start, color='grey', lw=0.8, ls=':')
                    ax.annotate(f'[{run + 1}]', (start, 1.0), xycoords=('data', 'axes fraction'),
                                fontsize=8, va='top', color='grey')
        for column, v in enumerate(held, start=2):
            ax = axes[k, column]
            floor = 2.0 * v.misfit[k].floor
            ax.axhspan(-floor, floor, color='grey', alpha=0.25, lw=0,
                       label=f'+-2 noise floors ({v.misfit[k].floor:.3g} N)')
            ax.plot(v.t, v.effort[:, k] - v.predicted_identified[:, k], color='C0', lw=0.8,
                    label=f'measured - identified (RMS {v.rms_identified[k]:.3g} N; nominal '
                    f'file {v.rms_nominal[k]:.3g} N)')
            ax.set(ylabel='force error [N]')
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8, loc='upper right')
            if k == 0:
                ax.set_title(f'held out [H{column - 1}]: {_short(v.source)}', fontsize=9)
            if k == 2:
                ax.set(xlabel='t [s]')
    axes[0, 0].set_title('fitted: ' + ', '.join(
        f'[{k + 1}] {_short(src)}' for k, src in enumerate(result.sources or (result.source,))),
        fontsize=9)
    axes[-1, 0].set(xlabel='t [s]' + (' (the fitted runs one after the other)'
                                      if len(starts) > 1 else ''))
    axes[-1, 1].set(xlabel='t [s]')
    fig.suptitle(title or f'identification: cut-off {s.cutoff:g} Hz, condition number '
                 f'{result.fit.condition:.1f}'
                 + (f', {len(held)} held-out run(s)' if held else ''))
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _fitted_time(result: Identification) -> tuple[np.ndarray, list[float]]:
    """The fitted samples' times with each run placed after the one before (a 1 % gap),
    and each run's start on that axis."""
    s = result.samples
    if s.run is None or s.run.max(initial=0) == 0:
        return s.t, [float(s.t[0])] if len(s.t) else []
    t = np.array(s.t, dtype=float)
    starts, offset = [], 0.0
    span = float(np.ptp(s.t)) if len(s.t) else 0.0
    for k in range(int(s.run.max()) + 1):
        rows = s.run == k
        if not rows.any():
            continue
        t[rows] = s.t[rows] - s.t[rows][0] + offset
        starts.append(offset)
        offset = float(t[rows][-1]) + 0.01 * max(span, 1.0)
    return t, starts


def _short(source: str, size: int = 60) -> str:
    """A source for a title: its end, if long."""
    return source if len(source) <= size else '...' + source[-(size - 3):]


__all__ = ['plot_forces', 'report_text']
