"""The benches' CPU table: process CPU time per message handled, beside a baseline node's in
the same run (imported by the bench scripts; CPU read by isoglide_ros.tools.process_graph
from /proc)."""


class CpuCount:
    """CPU seconds, messages handled and wall seconds of one subject, summed over the
    windows it was measured in."""

    def __init__(self):
        self.cpu_s = 0.0
        self.messages = 0
        self.wall_s = 0.0

    def add(self, cpu_s, messages, wall_s):
        self.cpu_s += cpu_s
        self.messages += messages
        self.wall_s += wall_s

    @property
    def us_per_message(self):
        return 1e6 * self.cpu_s / self.messages if self.messages else float('nan')

    @property
    def percent(self):
        """CPU % of one core over its windows."""
        return 100.0 * self.cpu_s / self.wall_s if self.wall_s else float('nan')

    def figures(self):
        return {'cpu_s': self.cpu_s, 'messages': self.messages, 'wall_s': self.wall_s,
                'cpu_us_per_message': self.us_per_message, 'cpu_percent': self.percent}


def print_cpu_table(rows, title, unit='msg'):
    """Print rows (label, CpuCount, baseline CpuCount or None): CPU s, messages, CPU us per
    message, CPU % of one core, and the ratio of CPU per message to the baseline's."""
    width = max([24] + [len(label) + 1 for label, _, _ in rows])
    print(title)
    print(f'{"":<{width}}{"CPU s":>8}{unit + "s":>9}{"us/" + unit:>10}{"CPU %":>7}'
          f'{"x baseline":>11}')
    for label, count, baseline in rows:
        ratio = (f'{count.us_per_message / baseline.us_per_message:.2f}'
                 if baseline is not None and baseline.messages and baseline.cpu_s else '-')
        print(f'{label:<{width}}{count.cpu_s:>8.2f}{count.messages:>9}'
              f'{count.us_per_message:>10.0f}{count.percent:>7.1f}{ratio:>11}')
