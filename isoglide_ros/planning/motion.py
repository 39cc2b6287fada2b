"""What a setpoint stream follows: a move on planned time, or a position held at rest."""

import collections
from typing import Any

import numpy as np

from isoglide_ros.constants import NS_PER_S, q_text
from isoglide_ros.model.types import State
from isoglide_ros.planning.trajectory import Remainder, holding

HISTORY = 8   # segments kept for planned_at: a measured state is a few ms old at most


class Motion:
    """The state of a stream at any planned time: on the running move, or at rest at the
    held position (where the last move ended, or where the stream started).

    Args:
        hold: the position held at start (3,) [m].

    Attributes:
        hold: the position held when no move runs.
        move: the move being followed (``at(t)``, ``duration``, ``goal``), or None.
        start: its planned start [ns, on the stream's clock].
    """

    def __init__(self, hold: Any) -> None:
        self.hold = np.array(hold, dtype=float)
        self.move: Any = None
        self.start = 0
        # (planned start [ns], move or None, held q) of what the stream followed lately
        self._segments: collections.deque = collections.deque(maxlen=HISTORY)
        self._segments.append((-1, None, self.hold))

    @property
    def end(self) -> int | None:
        """The running move's planned end [ns], or None while holding."""
        if self.move is None:
            return None
        return self.start + round(self.move.duration * NS_PER_S)

    def state_at(self, t: int) -> State:
        """(q, qd, qdd) planned for time t [ns]: on the move, or at rest where it holds; a
        time before the running move's start (a stop planned for the next tick, a measured
        state stamped before a replan) is on what ran then."""
        for start, move, hold in reversed(self._segments):
            if start <= t:
                break
        if move is None:
            return hold, np.zeros(3), np.zeros(3)
        return move.at((t - start) / NS_PER_S)

    planned_at = state_at   # what a measured state stamped t is compared with

    def follow(self, move: Any, start: int) -> None:
        """Follow `move` from planned time `start` [ns] (it replaces the running one)."""
        self.move, self.start = move, start
        self._segments.append((start, move, self.hold))

    def hold_at(self, q: Any, t: int) -> None:
        """Hold `q` at rest from planned time `t` [ns] (a start from a measured state)."""
        self.move, self.hold = None, np.array(q, dtype=float)
        self._segments.append((t, None, self.hold))

    def arrive_by(self, t: int) -> int | None:
        """If the move is over by planned time t [ns], hold its goal and return its end
        [ns]; else None."""
        end = self.end
        if end is None or t < end:
            return None
        self.hold = np.array(self.move.goal, dtype=float)
        self.move = None
        self._segments.append((end, None, self.hold))
        return end

    def shift(self, ns: int) -> None:
        """Move the planned times by `ns` (the stream's clock was re-anchored)."""
        self.start += ns
        self._segments = collections.deque(
            ((start + ns, move, hold) for start, move, hold in self._segments),
            maxlen=HISTORY)

    def rest(self, t: int | None) -> tuple[str, Any]:
        """(what, a move) of what is left from planned time `t` [ns] on, for the checks of a
        retune: the held position, or the rest of the running move."""
        if self.move is None:
            return f'the held position q={q_text(self.hold)}', holding(self.hold)
        now = 0.0 if t is None else (t - self.start) / NS_PER_S
        return (f'the rest of the current move (from t={now:.4f} s)',
                Remainder(self.move, now))


__all__ = ['Motion']
