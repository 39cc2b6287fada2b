"""PNG plots of motion and force profiles, in the layout of the paper's Figs. 4-7."""

import matplotlib

matplotlib.use('Agg')  # files only: no display needed
import matplotlib.pyplot as plt  # noqa: E402

JOINTS = ('a', 'b', 'c')


def plot_profiles(path, t, q, qd, qdd, forces, title, reference=None):
    """Write q, qd, qdd (one row) and F_Aa, F_Ab, F_Ac (one row) against time.

    Args:
        path: PNG file to write.
        t: times [s], shape (N,); q, qd, qdd, forces: shape (N, 3).
        reference: optional {label: value [N]} horizontal lines drawn on the force panels,
            keyed 'F_Aa ...', 'F_Ab ...', 'F_Ac ...'.
    """
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), constrained_layout=True)
    for ax, values, label in zip(axes[0], (q, qd, qdd),
                                 ('position q [m]', 'velocity q̇ [m/s]',
                                  'acceleration q̈ [m/s²]')):
        for k, joint in enumerate(JOINTS):
            ax.plot(t, values[:, k], label=f'q_{joint}')
        ax.set(xlabel='t [s]', ylabel=label)
        ax.grid(True, alpha=0.3)
        ax.legend()
    for k, (ax, joint) in enumerate(zip(axes[1], JOINTS)):
        ax.plot(t, forces[:, k], color=f'C{k}')
        for label, value in (reference or {}).items():
            if f'F_A{joint}' in label:
                ax.axhline(value, ls='--', color='gray', lw=0.8)
                ax.annotate(f'paper {label}', (t[0], value), fontsize=8, color='gray',
                            xytext=(2, 2), textcoords='offset points')
        ax.set(xlabel='t [s]', ylabel=f'F_A{joint} [N]', title=f'driving force F_A{joint}')
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
