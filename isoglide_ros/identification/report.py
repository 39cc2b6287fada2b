"""The identification's report: a terminal table and a PNG of measured vs predicted forces."""

import math
import os

import numpy as np

from isoglide_ros.constants import AXES
from isoglide_ros.identification.fit import WARN_BIAS_SIGMA, Identification, relative_std
from isoglide_ros.identification.regressor import PARAMETER_NAMES, unit

PLOT_POINTS = 3000   # samples per curve at most (the figure stays light)


def report_text(result: Identification, nominal_path: str | os.PathLike[str] = '',
                output: str | os.PathLike[str] = '') -> str:
    """The report of an Identification as text (lines joined by newlines)."""
    s = result.samples
    fit = result.fit
    base = result.base
    duration = s.t[-1] - s.t[0] if len(s.t) else 0.0
    lines = [
        f'run: {result.source}',
        f'     {len(s.t)} samples used, {duration:.1f} s at {s.rate:.5g} Hz in '
        f'{s.segments} segment(s){", interpolated onto a uniform grid" if s.resampled else ""}',
    ]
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
        f'combinations act on no force: nominal, minimum change), condition number '
        f'{fit.condition:.1f}',
        '',
        f'{"#":>3} {"nominal":>12} {"identified":>12} {"std":>10} {"rel std":>8}  '
        f'{"unit":<7} base parameter',
    ]
    rel = relative_std(fit, base, result.theta_nominal)
    for i, name in enumerate(base.names):
        lines.append(f'{i + 1:>3} {result.theta_nominal[i]:12.5g} {result.theta[i]:12.5g} '
                     f'{fit.std[i]:10.3g} {rel[i]:8.2g}  '
                     f'{unit(PARAMETER_NAMES[base.independent[i]]):<7} {name}')
    lines += [
        '',
        f'{"RMS force residual [N]":<28}' + ''.join(f'{"axis " + a:>10}' for a in AXES),
        f'{"nominal file":<28}' + ''.join(f'{v:10.4g}' for v in result.rms_nominal),
        f'{"identified file":<28}' + ''.join(f'{v:10.4g}' for v in result.rms_identified),
        f'{"effort noise (weights) [N]":<28}' + ''.join(f'{v:10.4g}' for v in fit.sigma),
        '(residuals of the filtered efforts: the noise above the cut-off is filtered out)',
        '',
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


def plot_forces(path: str | os.PathLike[str], result: Identification, title: str = '') -> None:
    """PNG: per axis, the measured (filtered) effort and the forces the nominal and the
    identified files predict along the run, and their residuals."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    s = result.samples
    rows = np.unique(np.linspace(0, len(s.t) - 1, min(PLOT_POINTS, len(s.t))).astype(int))
    t = s.t[rows]
    fig, axes = plt.subplots(3, 2, figsize=(14, 9), sharex=True, constrained_layout=True,
                             gridspec_kw={'width_ratios': [2, 1]})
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
        ax.set(ylabel=f'F_A{axis} [N]')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc='upper right')
        ax = axes[k, 1]
        ax.plot(t, measured - nominal, color='C3', lw=0.8, label='measured - nominal')
        ax.plot(t, measured - identified, color='C0', lw=0.8, label='measured - identified')
        ax.set(ylabel='residual [N]')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc='upper right')
    axes[-1, 0].set(xlabel='t [s]')
    axes[-1, 1].set(xlabel='t [s]')
    fig.suptitle(title or f'identification: {result.source}, cut-off {s.cutoff:g} Hz, '
                 f'condition number {result.fit.condition:.1f}')
    fig.savefig(path, dpi=80)
    plt.close(fig)


__all__ = ['plot_forces', 'report_text']
