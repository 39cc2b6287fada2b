"""The paper's test move and the force levels it reports (section 5, Figs. 4-7)."""

import numpy as np

from isoglide_ros.model.types import ArrayLike, FloatArray, State

P1 = (0.7, 0.8, 0.9)        # m
P2 = (0.95, 1.05, 0.65)     # m
DURATION = 10.0             # s

# Levels read off the paper's figures and text [N].
PAPER_LEVELS = {
    'F_Aa peak': 12.0,
    '|F_Ab| peak': 22.0,
    'F_Ac min': 249.0,
    'F_Ac max': 255.0,
}


def paper_move(t: ArrayLike) -> State:
    """(q, qd, qdd) of the paper's rest-to-rest quintic P1 -> P2 at times t [s], (N, 3)."""
    s = np.clip(np.asarray(t, dtype=float) / DURATION, 0.0, 1.0)[:, None]
    stroke = np.subtract(P2, P1)
    q = P1 + stroke * (10 * s**3 - 15 * s**4 + 6 * s**5)
    qd = stroke * (30 * s**2 - 60 * s**3 + 30 * s**4) / DURATION
    qdd = stroke * (60 * s - 180 * s**2 + 120 * s**3) / DURATION**2
    return q, qd, qdd


def force_levels(forces: FloatArray) -> dict[str, float]:
    """The same levels as PAPER_LEVELS, measured on forces of shape (N, 3)."""
    return {
        'F_Aa peak': float(np.max(forces[:, 0])),
        '|F_Ab| peak': float(np.max(np.abs(forces[:, 1]))),
        'F_Ac min': float(np.min(forces[:, 2])),
        'F_Ac max': float(np.max(forces[:, 2])),
    }


__all__ = ['DURATION', 'P1', 'P2', 'PAPER_LEVELS', 'force_levels', 'paper_move']
