"""PNG plots of motion and force profiles, in the layout of the paper's Figs. 4-7."""

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib
import numpy as np

matplotlib.use('Agg')  # files only: no display needed
import matplotlib.pyplot as plt  # noqa: E402

from isoglide_ros.constants import AXES  # noqa: E402


def plot_profiles(path: str, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                  forces: np.ndarray, title: str, reference: Mapping[str, float] | None = None,
                  force_limits: Sequence[float] | None = None,
                  velocity_limits: Sequence[float] | None = None,
                  torques: np.ndarray | None = None,
                  torque_ratings: tuple[Sequence[float], Sequence[float]] | None = None
                  ) -> None:
    """Write q, qd, qdd (one row) and F_Aa, F_Ab, F_Ac (one row) against time, and with
    `torques` the motor torques (a third row).

    Args:
        path: PNG file to write.
        t: times [s], shape (N,); q, qd, qdd, forces: shape (N, 3).
        reference: optional {label: value [N]} horizontal lines drawn on the force panels,
            keyed 'F_Aa ...', 'F_Ab ...', 'F_Ac ...'.
        force_limits: optional (3,) drive force limits [N]: +-limit drawn on the force
            panels (named in a corner when far off the profile's scale).
        velocity_limits: optional (3,) [m/s]: +-limit on the velocity panel, the same way.
        torques: optional (N, 3) motor torques [N*m]; torque_ratings: (peak (3,), rated
            (3,)) [N*m], drawn as +-lines on their panels.
    """
    rows = 2 if torques is None else 3
    fig, axes = plt.subplots(rows, 3, figsize=(13, 3.5 * rows), constrained_layout=True)
    for ax, values, label in zip(axes[0], (q, qd, qdd),
                                 ('position q [m]', 'velocity q̇ [m/s]',
                                  'acceleration q̈ [m/s²]')):
        for k, joint in enumerate(AXES):
            ax.plot(t, values[:, k], label=f'q_{joint}')
        ax.set(xlabel='t [s]', ylabel=label)
        ax.grid(True, alpha=0.3)
        ax.legend()
    if velocity_limits is not None:
        for row, limit in enumerate(sorted(set(velocity_limits))):
            axis = [k for k in range(3) if velocity_limits[k] == limit]
            label = '' if len(axis) == 3 else ' (' + ', '.join(f'q_{AXES[k]}' for k in axis)
            _limit_lines(axes[0][1], qd[:, axis], limit, 'red', 'm/s' + (label and label + ')'),
                         row)
    for k, (ax, joint) in enumerate(zip(axes[1], AXES)):
        ax.plot(t, forces[:, k], color=f'C{k}')
        for label, value in (reference or {}).items():
            if f'F_A{joint}' in label:
                ax.axhline(value, ls='--', color='gray', lw=0.8)
                ax.annotate(f'paper {label}', (t[0], value), fontsize=8, color='gray',
                            xytext=(2, 2), textcoords='offset points')
        if force_limits is not None:
            _limit_lines(ax, forces[:, k:k + 1], force_limits[k], 'red', 'N', 0)
        ax.set(xlabel='t [s]', ylabel=f'F_A{joint} [N]', title=f'driving force F_A{joint}')
        ax.grid(True, alpha=0.3)
    if torques is not None:
        for k, (ax, joint) in enumerate(zip(axes[2], AXES)):
            ax.plot(t, torques[:, k], color=f'C{k}')
            if torque_ratings is not None:
                peak, rated = torque_ratings
                _limit_lines(ax, torques[:, k:k + 1], peak[k], 'red', 'N·m peak', 0)
                for value in (-rated[k], rated[k]):
                    ax.axhline(value, ls='--', color='orange', lw=1.0)
                ax.annotate(f'rated ±{rated[k]:g} N·m', (0.01, 0.01), fontsize=8,
                            xycoords='axes fraction', color='orange')
            ax.set(xlabel='t [s]', ylabel=f'T_{joint} [N·m]', title=f'motor torque T_{joint}')
            ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _limit_lines(ax: Any, values: np.ndarray, limit: float, color: str, unit: str,
                 row: int) -> None:
    """+-limit as dotted lines on ax if they are near the values' scale (within twice their
    span), else the limit named in the lower left corner (line `row` of such notes)."""
    low, high = float(values.min()), float(values.max())
    span = max(high - low, 1e-9 * max(abs(low), abs(high), 1.0))
    near = [v for v in (-limit, limit) if low - 2 * span <= v <= high + 2 * span]
    for value in near:
        ax.axhline(value, ls=':', color=color, lw=1.2)
    if near:
        ax.annotate(f'limit ±{limit:g} {unit}', (0.01, 0.99 - 0.06 * row),
                    xycoords='axes fraction', va='top', fontsize=8, color=color)
    else:
        ax.annotate(f'limit ±{limit:g} {unit} (off scale)', (0.01, 0.01 + 0.06 * row),
                    xycoords='axes fraction', fontsize=8, color=color)
