"""Wall-clock timing of repeated calls, for the benches (imported from bench/, the scripts'
folder): each call timed alone with time.perf_counter, the garbage collector left on, as
the nodes and commands run."""

import time
from collections.abc import Callable
from typing import TypeVar

import numpy as np

Result = TypeVar('Result')


def call_times(function: Callable[[], Result], repeats: int) -> tuple[np.ndarray, Result]:
    """(the time of each of `repeats` calls of function() [s], (repeats,); the last call's
    result)."""
    if repeats < 1:
        raise ValueError(f'repeats must be >= 1, got {repeats}')
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return np.array(times), result


def median_time(function: Callable[[], object], repeats: int) -> float:
    """The median time of `repeats` calls of function() [s]."""
    return float(np.median(call_times(function, repeats)[0]))


def percentiles_ms(function: Callable[[], object], repeats: int,
                   percentiles: tuple[float, ...] = (50, 99)) -> tuple[float, ...]:
    """Those percentiles of the time of `repeats` calls of function() [ms]."""
    times = call_times(function, repeats)[0]
    return tuple(1e3 * float(v) for v in np.percentile(times, percentiles))
