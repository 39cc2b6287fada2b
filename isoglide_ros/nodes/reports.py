"""The /diagnostics reports of the trajectory and dynamics nodes: what their counters say,
at which level (ERROR: setpoints without force; WARN: dropped, clipped, late; else OK)."""

import time
from typing import Any

import numpy as np

from isoglide_ros.constants import NS_PER_S
from isoglide_ros.nodes.diagnostics import OK, level_of, publish_status
from isoglide_ros.reasons import DROP_REASONS, OVERLOAD_REASONS, REFUSE_REASONS, Reason


def trajectory_report(node: Any, publisher: Any, name: str) -> None:
    """Publish the trajectory node's report: ticks, skipped ticks, the achieved rate and,
    with its outputs, their counts."""
    now = node.get_clock().now().nanoseconds
    elapsed = max((now - node.window_start) / NS_PER_S, 1e-9)
    node.window_start = now
    window, total = node.counters.take_window(), node.counters.total
    planned, output, settings = node.planned, node.output, node.settings
    level, message = level_of(
        {'moves aborted': window['aborts'],
         'setpoints without force': sum(window[r] for r in REFUSE_REASONS),
         'moves not published on planned_trajectory':
             planned.failed_since_report() if planned else 0},
        {'no fresh joint_states: nothing published':
             node.status.get('state') == 'waiting_for_state',
         'ticks skipped (late)': window['skipped_ticks'],
         'efforts clipped to the force limit': window[Reason.FORCE_SATURATED]},
        node.status.get('state'))
    values = {
        'state': node.status.get('state'),
        'generator': settings.generator,
        'rate [Hz]': f'{settings.rate:g}',
        'achieved rate [Hz]': f'{window["ticks"] / elapsed:.1f}',
        'ticks': total['ticks'],
        'skipped ticks': total['skipped_ticks'],
        'skipped ticks in the period': window['skipped_ticks'],
        'aborts': total['aborts'],
        'reason': node.status.get('reason'),
        'publish_feedforward': output is not None,
        'publish_planned_trajectory': planned is not None,
    }
    if planned is not None:
        values.update(planned.diagnostics())
    if output is not None:
        values.update({'feedforward published': total['feedforward_published'],
                       **output.diagnostics(), 'last error': node.counters.last_error})
    publish_status(node, publisher, name, level, message, values)


def dynamics_report(node: Any, publisher: Any, name: str) -> None:
    """Publish the dynamics node's report: rates, processing latency, every drop and
    refusal by reason, the model in force."""
    now = time.monotonic()
    elapsed = max(now - node.window_start, 1e-9)
    node.window_start = now
    counters = node.counters
    window, total = counters.take_window(), counters.total
    latencies, node.latencies = node.latencies, []
    trajectories, output = node.trajectories, node.output
    suffix = f' in the last {elapsed:.1f} s'
    level, message = level_of(
        {'setpoints without force': sum(window[r] for r in REFUSE_REASONS + (
            Reason.INTERNAL_ERROR,)),
         'trajectories refused': trajectories.refused_since_report() if trajectories else 0},
        {'setpoints dropped': sum(window[r] for r in DROP_REASONS + OVERLOAD_REASONS),
         'efforts clipped to the force limit': window[Reason.FORCE_SATURATED]},
        ('ok' if window['received'] else 'no setpoints') if node.active else
        ('inactive' if output else 'unconfigured'))
    if level != OK:
        message += suffix
    p50, p99, top = (np.percentile(np.array(latencies) * 1e-3, (50, 99, 100))
                     if latencies else (0.0, 0.0, 0.0))
    values = {
        'input topic': node.input_topic,
        'acceleration source': node.settings.acceleration_source,
        'qos': node.qos_text,
        'input rate [Hz]': f'{window["received"] / elapsed:.1f}',
        'processing latency p50 [us]': f'{p50:.1f}',
        'processing latency p99 [us]': f'{p99:.1f}',
        'processing latency max [us]': f'{top:.1f}',
        'received': total['received'],
        'published': total['published'],
        'dropped': sum(total[r] for r in DROP_REASONS),
        **{f'dropped {r}': total[r] for r in DROP_REASONS},
        'stale (no force, the node behind)': total[Reason.STALE],
        'queue drops': total[Reason.QUEUE_DROPS],
        f'refused {Reason.INTERNAL_ERROR}': total[Reason.INTERNAL_ERROR],
        **(output.diagnostics() if output else {}),
        'stamped with receive time': total['stamp_zero'],
        'acceleration start samples': total['start_samples'],
        'last error': counters.last_error,
        'min stamp spacing [us]': f'{node.settings.min_stamp_spacing * 1e6:g}',
        **(trajectories.diagnostics() if trajectories else {}),
    }
    publish_status(node, publisher, name, level, message, values)


__all__ = ['dynamics_report', 'trajectory_report']
